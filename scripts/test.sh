#!/usr/bin/env bash
# Runs every test of the project: formatting, lints, and the Rust tests of
# every crate (unit, property, scenario and bridge tests). Installs what it
# needs when missing (python3 for the example driver); later parts
# (frontend, browser tests) add their steps here.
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

cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo test --workspace --locked
