#!/usr/bin/env bash
# Runs every test of the project: formatting, lints, and the Rust tests of
# every crate (unit, property, scenario and bridge tests). Installs what it
# needs when missing: python3 (the example driver), chromium and the npm
# packages (the frontend and its browser tests).
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v cargo >/dev/null 2>&1; then
  echo "cargo is needed (Rust stable 1.95 or newer)" >&2
  exit 1
fi

# The bridge tests run the Python example driver (standard library only).
if ! command -v python3 >/dev/null 2>&1; then
  echo "installing python3 for the example-driver test" >&2
  if [ "$(id -u)" -eq 0 ]; then apt-get update -qq && apt-get install -y -qq python3; else sudo apt-get update -qq && sudo apt-get install -y -qq python3; fi
fi

# The browser tests run Debian's chromium through playwright-core.
if ! command -v chromium >/dev/null 2>&1; then
  echo "installing chromium for the browser tests" >&2
  if [ "$(id -u)" -eq 0 ]; then apt-get update -qq && apt-get install -y -qq chromium; else sudo apt-get update -qq && sudo apt-get install -y -qq chromium; fi
fi
if ! command -v npm >/dev/null 2>&1; then
  echo "npm is needed (Node 20) for the frontend" >&2
  exit 1
fi
[ -d frontend/node_modules ] || npm --prefix frontend ci --no-audit --no-fund

# The frontend: type check, unit tests, build (the server serves the build).
npm --prefix frontend test
npm --prefix frontend run build

cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo test --workspace --locked

# The operator's UI in a browser, against the server the tests just built.
node frontend/e2e/ui.e2e.mjs
