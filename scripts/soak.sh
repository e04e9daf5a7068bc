#!/usr/bin/env bash
# The chaos soak: a fleet of three cells (and a second server of cell a,
# and a SQLite station) on a throwaway PostgreSQL, trials back to back on
# every robot, a seeded schedule of faults, and a checker of what was
# stored afterwards (scripts/soak.py, scripts/soak_check.py).
#
#   scripts/soak.sh [--minutes M] [--seed N] [--bin target/debug/silc]
#
# Prints the fault schedule, what was injected and stored, and the
# checker's verdict; exits non-zero on any violation, saying the seed to
# replay it with. Everything stays on this machine (loopback) and stops by
# itself; what it wrote is under target/soak/seed-N/.
set -euo pipefail
cd "$(dirname "$0")/.."

bin=target/debug/silc
args=("$@")
for ((i = 0; i < ${#args[@]}; i++)); do
  [ "${args[$i]}" = "--bin" ] && bin="${args[$((i + 1))]:-}"
done
if [ ! -x "$bin" ]; then
  echo "soak.sh: no $bin (cargo build first)" >&2
  exit 2
fi

# shellcheck source=scripts/pg.sh
source scripts/pg.sh
pg_start
trap 'pg_stop' EXIT
# A signal to this script reaches the soak, which stops what it started.
python3 scripts/soak.py "$@" &
soak=$!
trap 'kill -TERM "$soak" 2>/dev/null; wait "$soak"; exit 143' TERM INT HUP
wait "$soak"
