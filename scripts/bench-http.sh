#!/usr/bin/env bash
# wrk against GET /api/v1/sessions/{id} of a fresh server with one session and
# three trials (installs wrk from Debian when missing).
set -euo pipefail
cd "$(dirname "$0")/.."
command -v wrk >/dev/null 2>&1 || { apt-get update -qq && apt-get install -y -qq wrk; }
cargo build --release --locked -q
dir=$(mktemp -d)
./target/release/silc serve --addr 127.0.0.1:8181 --db "$dir/bench.db" --sim-time-scale max &
server=$!
trap 'kill $server; rm -rf "$dir"' EXIT
sleep 1
S=http://127.0.0.1:8181/api/v1
curl -s -X POST $S/sessions -H 'Content-Type: application/json' \
     -d '{"name": "bench", "robot_id": 1, "preset": "teach-one-obstacle"}' >/dev/null
for _ in 1 2 3; do curl -s -X POST $S/sessions/1/trials >/dev/null; sleep 0.5; done
wrk -t2 -c50 -d10s --latency $S/sessions/1
