#!/usr/bin/env bash
# Starts the app: builds the operator UI when it is missing or older than its
# sources (npm packages installed when missing), then `silc serve` with one
# simulated robot, ./silc.db, on http://127.0.0.1:8080. Arguments go to
# `silc serve` (see `silc serve --help`).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -f frontend/dist/index.html ] || [ -n "$(find frontend/src frontend/index.html frontend/package.json frontend/openapi.json -newer frontend/dist/index.html -print -quit)" ]; then
  command -v npm >/dev/null 2>&1 || { echo "npm is needed to build the UI (Node 20)" >&2; exit 1; }
  if [ ! -d frontend/node_modules ] || [ frontend/package-lock.json -nt frontend/node_modules/.package-lock.json ]; then
    npm --prefix frontend ci --no-audit --no-fund
  fi
  npm --prefix frontend run build
fi
exec cargo run --release --locked -- serve "$@"
