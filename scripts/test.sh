#!/usr/bin/env bash
# Runs every test of the project: the book (docs/, built with mdBook, its
# links and tables checked with the README's), formatting, lints, and the
# Rust tests of every crate (unit, property, scenario and bridge tests), the
# storage and server tests again on a throwaway PostgreSQL with the fleet
# test. Installs what it needs when missing: python3 (the example driver and
# the docs check), mdBook in target/mdbook (the book), chromium and the npm
# packages (the frontend and its browser tests), Mesa's software Vulkan
# (the tuning lab's GPU tests, where the machine has no GPU), and
# Schemathesis, openapi-spec-validator with openapi-python-client, the MCAP
# and rosbag2 readers and franka-sim in venvs (the API fuzzer, the OpenAPI document's
# check and a client generated from it, the recordings' read-back, the
# simulated Franka arm).
set -euo pipefail
cd "$(dirname "$0")/.."

# One build of the tests, without incremental caches: on a fresh clone they
# gain nothing and about double what the debug build takes on disk (a set
# CARGO_INCREMENTAL is kept). What the build needs is said before it starts,
# and what it took after the Rust tests.
export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"
disk_free_gb() { df -Pk . | awk 'NR == 2 { print int($4 / 1048576) }'; }
if [ "$(disk_free_gb)" -lt 6 ]; then
  echo "test.sh: $(disk_free_gb) GB free here; a clean build of the tests takes about 4 GB (target/), the venvs and the soak 1.5 GB more" >&2
fi

if ! command -v cargo >/dev/null 2>&1; then
  echo "cargo is needed (Rust stable 1.95 or newer)" >&2
  exit 1
fi

apt_install() {
  if [ "$(id -u)" -eq 0 ]; then apt-get update -qq && apt-get install -y -qq "$@"; else sudo apt-get update -qq && sudo apt-get install -y -qq "$@"; fi
}

# The bridge tests run the Python example driver (standard library only).
if ! command -v python3 >/dev/null 2>&1; then
  echo "installing python3 for the example-driver test" >&2
  apt_install python3
fi

# The API fuzzer runs Schemathesis in a venv (Debian ships venv apart) and
# seeds its server with curl.
if ! python3 -c 'import ensurepip' >/dev/null 2>&1; then
  echo "installing python3-venv for the API fuzzer" >&2
  apt_install python3-venv
fi
if ! command -v curl >/dev/null 2>&1; then
  apt_install curl
fi

# The browser tests run Debian's chromium through playwright-core.
if ! command -v chromium >/dev/null 2>&1; then
  echo "installing chromium for the browser tests" >&2
  apt_install chromium
fi

# The tuning lab's shaders run on a GPU where there is one, else on Mesa's
# software Vulkan (lavapipe), which the GPU-against-CPU test needs.
if ! ls /usr/share/vulkan/icd.d/*.json >/dev/null 2>&1; then
  echo "installing mesa-vulkan-drivers (lavapipe) for the tuning lab's GPU tests" >&2
  apt_install mesa-vulkan-drivers
fi
# The storage and server tests run again against PostgreSQL: a throwaway
# server of Debian's binaries (scripts/pg.sh), no system service.
if ! ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1; then
  echo "installing postgresql (its binaries) for the storage and fleet tests" >&2
  apt_install postgresql
fi
if ! command -v npm >/dev/null 2>&1; then
  echo "npm is needed (Node 20) for the frontend" >&2
  exit 1
fi
# (again when the lock file changed since the last install)
if [ ! -d frontend/node_modules ] || [ frontend/package-lock.json -nt frontend/node_modules/.package-lock.json ]; then
  npm --prefix frontend ci --no-audit --no-fund
fi

# The frontend: type check, unit tests, build (the server serves the build).
npm --prefix frontend test
npm --prefix frontend run build

# The book (docs/, what the README points to): built with mdBook into
# target/book, then its links, anchors, chapters and tables checked with the
# README's (scripts/check-docs.py), so that a renamed heading or a moved page
# breaks no link. mdBook is installed into target/mdbook the first time (a
# few minutes to compile).
if [ ! -x target/mdbook/bin/mdbook ]; then
  cargo install mdbook --version 0.5.4 --locked --root target/mdbook
fi
target/mdbook/bin/mdbook build docs
python3 scripts/check-docs.py

cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
# The Franka adapter's tests (backend/franka/tests, tests/franka.rs) run
# against franka-sim, a MuJoCo FR3 serving FCI v10, in a venv under target/
# (about 25 s to install the first time); where it cannot be installed the
# setup says SKIP (status 77) and so do those tests.
bash scripts/franka-sim.sh setup || [ $? -eq 77 ]
cargo test --workspace --locked
echo "test.sh: target/ holds $(du -sh target 2>/dev/null | cut -f1), $(disk_free_gb) GB free" >&2

# Every storage and server test again on PostgreSQL, and the fleet test
# (three servers on one database, one of them killed, the database stopped
# for 3 s): the same binaries, a throwaway server.
# shellcheck source=scripts/pg.sh
source scripts/pg.sh
pg_start
trap pg_stop EXIT
SILC_TEST_POSTGRES="$SILC_PG_URL" cargo test --workspace --locked --lib --test server --test fleet --test robots --test version --test reach
pg_stop
trap - EXIT

# The chaos soak, short: two minutes of seeded faults on a fleet of three
# cells and a SQLite station (its own throwaway PostgreSQL), the checker
# after it; and the checker's own tests (it catches each planted
# violation). The long run is in the README.
python3 -m unittest scripts/test_soak_check.py
bash scripts/soak.sh --minutes 2 --seed 7

# The operator's UI in a browser, against the server the tests just built:
# @playwright/test on Debian's chromium, each step a named test (ui: the
# whole story of a session; operator: the page at the robot's side; login;
# follow: the live view that follows the robot, Stop from another session's
# view, the learner's figure, a held push, two tabs, Back, a reload;
# library: the library and audit pages on two cells of a fleet, on a
# throwaway PostgreSQL of their own (scripts/pg.sh gives SILC_PG_URL);
# people: logins by name and password, what each role is shown.
bash scripts/pg.sh frontend/node_modules/.bin/playwright test --config frontend/playwright.config.mjs

# The recordings read by other implementations: the MCAP files by PyPI's
# `mcap` reader and its Protobuf decoder, the rosbag2 bags by PyPI's
# `rosbags` (rosbag2 Reader, CDR), in a venv under target/.
mcap_venv=target/mcap-venv
if [ ! -x "$mcap_venv/bin/python" ] || ! "$mcap_venv/bin/python" -c 'import mcap_protobuf, rosbags' 2>/dev/null; then
  python3 -m venv "$mcap_venv"
  "$mcap_venv/bin/pip" install -q "mcap==1.6.0" "mcap-protobuf-support==0.6.0" "rosbags==0.11.9"
fi
"$mcap_venv/bin/python" scripts/check-mcap.py target/debug/silc

# The MuJoCo twin over the bridge (drivers/python/mujoco_driver.py, the
# Panda learning a contact force; the fault cases): venv under target/,
# SKIP where mujoco cannot be installed.
bash scripts/test-mujoco.sh

# The OpenAPI document as a scripting user meets it: valid
# (openapi-spec-validator), and a Python client generated from it alone
# (openapi-python-client) creates a session, runs a trial, reads its samples.
bash scripts/openapi-client.sh

# The HTTP API against its own OpenAPI document: a property-based fuzzer
# (Schemathesis, in a venv under target/), about two minutes.
bash scripts/fuzz-api.sh
