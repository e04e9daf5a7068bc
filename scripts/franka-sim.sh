#!/usr/bin/env bash
# The simulated Franka FR3 (FCI v10) for testing the Franka adapter: franka-sim 1.1.7 (PyPI,
# Apache-2.0, MuJoCo) with a mesh-free FR3 model, so that it runs offline.
#
#   scripts/franka-sim.sh setup                 venv + model, nothing else
#   scripts/franka-sim.sh serve PORT [OPTS...]  the sim on 127.0.0.1:PORT, in the foreground:
#                                               drivers/franka/push_server.py (franka-sim's own
#                                               server, in-process, publishing O_F_ext_hat_K);
#                                               OPTS go to it: --push-script FILE,
#                                               --control-port N, --reflex-force-n F,
#                                               --collision-behavior, --enforce-*
#   scripts/franka-sim.sh serve-plain PORT      franka-sim's own run-franka-sim-server, unmodified
#   scripts/franka-sim.sh check PORT [TIMEOUT]  waits (default 30 s) until PORT serves the FCI
#   scripts/franka-sim.sh probe PORT [ARGS...]  drivers/franka/fci_probe.py, a tiny FCI client
#   scripts/franka-sim.sh python [ARGS...]      the venv's python
#   scripts/franka-sim.sh selftest              push_server on a free port: check, a scripted
#                                               push read back as O_F_ext_hat_K, a reflex and
#                                               its recovery; a malformed teacher refused, a
#                                               teacher's pull; prints PASS/FAIL (about 6 s)
#
# Setup is idempotent: it makes the venv target/franka-venv (franka-sim==1.1.7, which pins
# numpy 1.26.4 and mujoco <3.3) when it is missing and the model target/franka-model/
# fr3_nomesh.xml (drivers/franka/make_model.py) when it is missing or older than the script.
# When franka-sim cannot be installed it prints a line starting "SKIP franka-sim:" and exits
# 77, the conventional "skipped" status; other failures exit 1 (usage errors 2).
set -euo pipefail
cd "$(dirname "$0")/.."

export PYTHONDONTWRITEBYTECODE=1  # no __pycache__ in drivers/franka
VENV=${SILC_FRANKA_VENV:-target/franka-venv}
MODEL_DIR=${SILC_FRANKA_MODEL_DIR:-target/franka-model}
MODEL=$MODEL_DIR/fr3_nomesh.xml
PY=$VENV/bin/python
FRANKA_SIM_VERSION=1.1.7

usage() {
  sed -n '2,21p' "$0" | sed 's/^# \{0,1\}//' >&2
  exit 2
}

skip() {
  echo "SKIP franka-sim: $*"
  exit 77
}

have_sim() {
  "$PY" -c 'import franka_sim, mujoco, numpy, sys; from importlib.metadata import version; sys.exit(version("franka-sim") != "'"$FRANKA_SIM_VERSION"'")' 2>/dev/null
}

setup_venv() {
  have_sim && return 0
  local python=${PYTHON:-python3}
  command -v "$python" >/dev/null 2>&1 || skip "no $python here"
  "$python" -c 'import sys; sys.exit(sys.version_info < (3, 9))' 2>/dev/null \
    || skip "$python is older than 3.9 (franka-sim needs 3.9+)"
  echo "franka-sim: installing franka-sim==$FRANKA_SIM_VERSION into $VENV" >&2
  local t0=$SECONDS
  if ! { [ -x "$PY" ] || "$python" -m venv "$VENV"; } >&2; then
    skip "cannot create the venv $VENV ($python -m venv failed)"
  fi
  if ! "$PY" -m pip install -q --disable-pip-version-check "franka-sim==$FRANKA_SIM_VERSION" >&2 || ! have_sim; then
    skip "franka-sim==$FRANKA_SIM_VERSION cannot be installed from PyPI here"
  fi
  echo "franka-sim: installed in $((SECONDS - t0)) s" >&2
}

setup_model() {
  if [ -s "$MODEL" ] && [ "$MODEL" -nt drivers/franka/make_model.py ]; then
    return 0
  fi
  "$PY" drivers/franka/make_model.py --out "$MODEL" >&2 || { echo "franka-sim: the model could not be made" >&2; exit 1; }
}

setup() {
  setup_venv
  setup_model
  export FR3_MJCF=$PWD/$MODEL
}

port_arg() {
  case "${1:-}" in
    ''|*[!0-9]*) echo "franka-sim: PORT must be a number, got '${1:-}'" >&2; exit 2 ;;
  esac
}

cmd=${1:-}
[ -n "$cmd" ] || usage
shift
case "$cmd" in
  setup)
    setup
    echo "franka-sim: ready ($VENV, FR3_MJCF=$FR3_MJCF)"
    ;;
  serve)
    port_arg "${1:-}"
    port=$1
    shift
    setup
    exec "$PY" drivers/franka/push_server.py --port "$port" "$@"
    ;;
  serve-plain)
    port_arg "${1:-}"
    setup
    exec "$VENV/bin/run-franka-sim-server" --port "$1" --no-gripper
    ;;
  check)
    port_arg "${1:-}"
    setup_venv
    exec "$VENV/bin/franka-sim-check" --host 127.0.0.1 --port "$1" --timeout "${2:-30}"
    ;;
  probe)
    port_arg "${1:-}"
    port=$1
    shift
    setup_venv
    exec "$PY" drivers/franka/fci_probe.py --port "$port" "$@"
    ;;
  python)
    setup
    exec "$PY" "$@"
    ;;
  selftest)
    setup
    tmp=$(mktemp -d "${TMPDIR:-/tmp}/franka-sim-selftest.XXXXXX")
    # Motion 1: 20 N along +y for 0.3 s (read back as O_F_ext_hat_K[1] = -20).
    # Motion 2: 25 N down at 0.2 s with a scripted cartesian_reflex.
    cat > "$tmp/pushes.json" <<'JSON'
[{"t_s": 0.3, "duration_s": 0.3, "force_n": [0, 20, 0], "motions": [1]},
 {"t_s": 0.2, "duration_s": 0.4, "force_n": [0, 0, -25], "motions": [2], "reflex": "cartesian_reflex"}]
JSON
    # The teacher server's script: a teacher that must load (it never acts: motion 9), and a
    # malformed one (one point) that must be refused at load, naming the field.
    cat > "$tmp/teacher.json" <<'JSON'
[{"teacher": {"path_m": [[0.4, 0, 0.6], [0.7, 0, 0.6]], "stiffness_n_m": 30.0, "motions": [9]}}]
JSON
    cat > "$tmp/bad-teacher.json" <<'JSON'
[{"t_s": 0.3, "duration_s": 0.3, "force_n": [0, 20, 0]}, {"teacher": {"path_m": [[0.4, 0, 0.6]]}}]
JSON
    read -r port port2 control2 < <("$PY" -c 'import socket
ss = [socket.socket() for _ in range(3)]
for s in ss: s.bind(("127.0.0.1", 0))
print(*[s.getsockname()[1] for s in ss])')
    t0=$SECONDS
    server='' server2=''
    stop_servers() {
      local pid
      for pid in $server $server2; do kill "$pid" 2>/dev/null; wait "$pid" 2>/dev/null; done
      server='' server2=''
    }
    trap 'stop_servers; rm -rf "$tmp"' EXIT
    "$PY" drivers/franka/push_server.py --port "$port" --push-script "$tmp/pushes.json" --quiet > "$tmp/server.log" 2>&1 &
    server=$!
    result=FAIL
    if "$VENV/bin/franka-sim-check" --host 127.0.0.1 --port "$port" --timeout 30 \
       && timeout 60 "$PY" drivers/franka/fci_probe.py --port "$port" --torque 1.0 --motions 2 --every 0 \
            --expect-push-n 19.9 --expect-reflex cartesian_reflex --recover; then
      result=PASS
    else
      echo "--- server log (tail)"; tail -20 "$tmp/server.log"
    fi
    stop_servers
    # The teacher: a malformed script is refused (exit 2, the field named); then, on a fresh
    # server (the arm at its start pose), a teacher posted on the control port 5 cm beside
    # the flange pulls the floating arm toward its path (fci_probe.py --teacher-beside-m).
    if [ "$result" = PASS ]; then
      result=FAIL
      bad_rc=0
      "$PY" drivers/franka/push_server.py --port "$port2" --push-script "$tmp/bad-teacher.json" > "$tmp/bad.log" 2>&1 || bad_rc=$?
      if [ "$bad_rc" = 2 ] && grep -q 'entry 2: teacher.path_m' "$tmp/bad.log"; then
        echo "ok: a malformed teacher is refused at load: $(cat "$tmp/bad.log")"
        "$PY" drivers/franka/push_server.py --port "$port2" --control-port "$control2" \
          --push-script "$tmp/teacher.json" --quiet > "$tmp/server2.log" 2>&1 &
        server2=$!
        if "$VENV/bin/franka-sim-check" --host 127.0.0.1 --port "$port2" --timeout 30 \
           && timeout 60 "$PY" drivers/franka/fci_probe.py --port "$port2" --control-port "$control2" \
                --teacher-beside-m 0.05 --torque 0.8 --every 0; then
          result=PASS
        else
          echo "--- teacher server log (tail)"; tail -20 "$tmp/server2.log"
        fi
      else
        echo "FAIL: the malformed teacher script: exit $bad_rc, not 2 naming entry 2's teacher.path_m:"
        cat "$tmp/bad.log"
      fi
    fi
    echo "$result franka-sim selftest ($((SECONDS - t0)) s, port $port, teacher port $port2)"
    [ "$result" = PASS ]
    ;;
  -h|--help|help)
    usage
    ;;
  *)
    echo "franka-sim: unknown command '$cmd'" >&2
    usage
    ;;
esac
