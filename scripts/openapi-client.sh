#!/usr/bin/env bash
# The OpenAPI document as a scripting user meets it: checked by
# openapi-spec-validator, then a Python client generated from it alone by
# openapi-python-client, which creates a session, runs a trial and reads
# its samples against a server (scripts/openapi-client.py). Both tools in a
# venv under target/.
#
#   scripts/openapi-client.sh      (after a debug build: target/debug/silc)
set -euo pipefail
cd "$(dirname "$0")/.."

bin=${SILC_BIN:-target/debug/silc}
venv="$PWD/target/openapi-venv"
if [ ! -x "$venv/bin/openapi-python-client" ] || [ ! -x "$venv/bin/openapi-spec-validator" ]; then
  echo "installing openapi-spec-validator and openapi-python-client into $venv" >&2
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q "openapi-spec-validator==0.9.0" "openapi-python-client==0.29.1"
fi

dir=$(mktemp -d)
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
"$bin" serve --addr "127.0.0.1:$port" --db "$dir/silc.db" --sim-time-scale max 2>"$dir/serve.log" &
server=$!
trap 'kill $server 2>/dev/null; grep -E "ERROR|panicked" "$dir/serve.log" >&2 || true; rm -rf "$dir"' EXIT
api="http://127.0.0.1:$port"
for _ in $(seq 100); do curl -sf "$api/api/v1/openapi.json" -o "$dir/openapi.json" && break; sleep 0.1; done

# The document the server serves (the one `silc openapi` prints).
"$venv/bin/openapi-spec-validator" "$dir/openapi.json"
"$venv/bin/openapi-python-client" generate --path "$dir/openapi.json" \
  --output-path "$dir/client" --overwrite >"$dir/generate.log" 2>&1 || {
  cat "$dir/generate.log" >&2
  exit 1
}
# Every schema of the document made it into the client (binary downloads,
# MCAP, are the generator's to leave out: it reads JSON bodies only).
if grep -E "Unable to (parse|process)" "$dir/generate.log" >&2; then
  echo "openapi-python-client left parts of the document out:" >&2
  cat "$dir/generate.log" >&2
  exit 1
fi
PYTHONPATH="$dir/client" "$venv/bin/python" scripts/openapi-client.py "$api"
