#!/usr/bin/env bash
# Fuzzes the HTTP API against its own OpenAPI document with Schemathesis
# (property-based, from the served /api/v1/openapi.json): fails on any 5xx,
# any status or content type the document does not list, any response that
# does not match its schema, any request the document allows that is refused
# (but where only the data can tell: see the configuration below). Bounded: SILC_FUZZ_EXAMPLES cases per operation
# (default 25), and SILC_FUZZ_SECONDS per pass (default 90).
#
#   scripts/fuzz-api.sh            (after a debug build: target/debug/silc)
set -euo pipefail
cd "$(dirname "$0")/.."

bin=${SILC_BIN:-target/debug/silc}
venv="$PWD/target/fuzz-venv"
if [ ! -x "$venv/bin/schemathesis" ]; then
  echo "installing schemathesis into $venv" >&2
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q "schemathesis==4.32.5"
fi

dir=$(mktemp -d)
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
"$bin" serve --addr "127.0.0.1:$port" --db "$dir/silc.db" --sim-time-scale max --robot sim,arm 2>"$dir/serve.log" &
server=$!
# On the way out, what the server logged as errors (a 500's details).
trap 'kill $server 2>/dev/null; grep -E "ERROR|panicked" "$dir/serve.log" >&2 || true; rm -rf "$dir"' EXIT
api="http://127.0.0.1:$port/api/v1"
for _ in $(seq 100); do curl -sf "$api/openapi.json" >/dev/null && break; sleep 0.1; done

# Something to find: sessions, a finished trial, an accepted path.
json=(-H 'Content-Type: application/json')
for n in 1 2 3; do
  curl -sf "${json[@]}" -d "{\"name\": \"fuzz $n\", \"robot_id\": 1, \"preset\": \"teach-one-obstacle\"}" "$api/sessions" >/dev/null
done
curl -sf -X POST "$api/sessions/1/trials" >/dev/null
until curl -sf "$api/sessions/1/trials/1" | grep -qv '"status":"running"'; do sleep 0.2; done
curl -sf "${json[@]}" -d '{}' "$api/sessions/1/accept" >/dev/null

cat >"$dir/schemathesis.toml" <<TOML
[parameters]
"path.id" = 1
"path.n" = 1
"path.pid" = 1
"path.oid" = 1
"path.sid" = 1
"path.name" = "ur5"

# What is checked (the rest of what Schemathesis can check is off).
[checks]
not_a_server_error.enabled = true
status_code_conformance.enabled = true
content_type_conformance.enabled = true
response_schema_conformance.enabled = true
positive_data_acceptance.enabled = true
negative_data_rejection.enabled = false
missing_required_header.enabled = false
unsupported_method.enabled = false
use_after_free.enabled = false
ensure_resource_availability.enabled = false
ignored_auth.enabled = false
response_headers_conformance.enabled = false

# A request the document allows is taken (positive data acceptance) on every
# operation but these, whose bodies are checked against what only the data
# can tell: a scenario or a change of one (a path that folds back, a grid
# finer than the path allows, a teacher that cannot pass an obstacle, limits
# looser than the robot's kind), an export (a point out of the arm's reach,
# a URDF that does not parse, a plan too long), a bridge address that cannot
# be bound, a sweep of more ticks than the lab runs; and the edits that
# carry the session's version (If-Match: any other tag is refused, 412);
# an arm's reach of a path (its name and the path are the data's).
[[operations]]
include-path-regex = '^/api/v1/sessions(/\\{id\\})?$'
include-method = ["POST", "PATCH"]
checks.positive_data_acceptance.enabled = false

[[operations]]
include-path-regex = '/obstacles|/export$|^/api/v1/robots$|/sweeps$|/undo$|/reset$|/discard$|/reach$'
checks.positive_data_acceptance.enabled = false
TOML

run() {
  local seconds=$1
  shift
  # From the temporary folder: Schemathesis keeps its cache where it runs.
  (cd "$dir" && "$venv/bin/schemathesis" --config-file "$dir/schemathesis.toml" run "$api/openapi.json" \
    --max-examples "${SILC_FUZZ_EXAMPLES:-25}" --max-time "$seconds" \
    --exclude-path-regex '.*/live$' --seed 1 --no-color "$@")
}
# Everything but deletions first (a deleted session would leave the rest 404),
# then the deletions.
run "${SILC_FUZZ_SECONDS:-90}" --exclude-method DELETE
run 20 --include-method DELETE
if grep -q "panicked" "$dir/serve.log"; then
  echo "the server panicked:" >&2
  grep -A5 panicked "$dir/serve.log" >&2
  exit 1
fi
echo "fuzz: ok"
