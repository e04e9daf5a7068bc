#!/usr/bin/env bash
# Runs every test of the project: formatting, lints, and the Rust tests of
# every crate (unit, property and scenario tests). Installs nothing it does
# not need; later parts (frontend, browser tests) add their steps here.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v cargo >/dev/null 2>&1; then
  echo "cargo is needed (Rust stable 1.95 or newer)" >&2
  exit 1
fi

cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo test --workspace --locked
