#!/usr/bin/env bash
# The MuJoCo twin over the bridge: `silc serve` with a bridge robot, the Panda of
# drivers/python/mujoco_driver.py as its driver (lockstep), a surface session
# learning a 5 N contact force for 5 trials (the mean |f − fd| must fall by at
# least 80 %), then a trial the operator stops (HOLD, the driver holds and runs
# on), a driver killed mid-trial (aborted, "link lost") and a driver that sends
# a NaN force (the server refuses it: aborted).
#
# Needs target/debug/silc (cargo build). Makes the venv target/mujoco-venv with
# mujoco, numpy and example-robot-data from PyPI when it is missing; prints SKIP
# and exits 0 only when mujoco cannot be installed.
set -euo pipefail
cd "$(dirname "$0")/.."

SILC=${SILC:-target/debug/silc}
export PYTHONDONTWRITEBYTECODE=1  # no __pycache__ in drivers/python
VENV=${SILC_MUJOCO_VENV:-target/mujoco-venv}
PY=$VENV/bin/python

if [ ! -x "$SILC" ]; then
  echo "test-mujoco: $SILC is missing (cargo build first)" >&2
  exit 1
fi
have() { "$PY" -c 'import sys; sys.path.insert(0, "drivers/python"); import mujoco_driver; mujoco_driver.panda_urdf()' 2>/dev/null; }
if ! have; then
  echo "test-mujoco: installing mujoco, numpy, example-robot-data into $VENV" >&2
  if ! { python3 -m venv "$VENV" && "$PY" -m pip install -q "mujoco==4.1.0" "numpy==2.4.6" "example-robot-data==6.0.0"; } >&2 \
     || ! have; then
    echo "SKIP test-mujoco: mujoco cannot be installed here"
    exit 0
  fi
fi

exec timeout 230 "$PY" - "$SILC" <<'PYTHON'
import json, math, os, re, signal, subprocess, sys, tempfile, time, urllib.request, urllib.error

SILC = sys.argv[1]
DRIVER = "drivers/python/mujoco_driver.py"
tmp = tempfile.mkdtemp(prefix="silc-mujoco-")
procs = []


def fail(msg):
    print("FAIL test-mujoco: " + msg)
    if os.environ.get("SILC_TEST_DUMP") and "sid" in globals():
        for n in range(1, 9):
            s, b = http("GET", API + "/sessions/%d/trials/%d/samples" % (sid, n))
            if s == 200:
                json.dump(b, open(os.path.join(tmp, "samples%d.json" % n), "w"))
        print("samples in " + tmp)
    for name in ("server.log", "driver1.log", "driver2.log"):
        p = os.path.join(tmp, name)
        if os.path.exists(p):
            print("--- %s (tail)" % name)
            print("".join(open(p, errors="replace").readlines()[-15:]))
    cleanup()
    sys.exit(1)


def cleanup():
    for p in procs:
        if p.poll() is None:
            p.kill()
            p.wait()


def http(method, url, body=None):
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, method=method, headers={"content-type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, json.loads(r.read() or b"null")
    except urllib.error.HTTPError as e:
        return e.code, e.read().decode(errors="replace")


def wait(cond, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = cond()
        if v:
            return v
        time.sleep(0.05)
    fail("timed out waiting for " + what)


t_start = time.monotonic()
# The server, on free ports; its listening line on stderr gives the API's address.
log = open(os.path.join(tmp, "server.log"), "w")
server = subprocess.Popen(
    [SILC, "serve", "--addr", "127.0.0.1:0", "--db", os.path.join(tmp, "silc.db"), "--robot", "bridge:127.0.0.1:0",
     "--ui", os.path.join(tmp, "no-ui")],
    stdout=log, stderr=subprocess.STDOUT)
procs.append(server)


def api_address():
    if server.poll() is not None:
        fail("the server exited (%s) before it listened" % server.returncode)
    m = re.search(r"listening on (http://127\.0\.0\.1:\d+)", open(os.path.join(tmp, "server.log")).read())
    return m and m.group(1)


API = wait(api_address, 20, "the server's listening line") + "/api/v1"
status, robots = http("GET", API + "/robots")
bridge = [r for r in robots if r["kind"] == "bridge"][0]
print("server %s, bridge robot %d at %s" % (API, bridge["id"], bridge["address"]))


def driver(logname, *extra):
    p = subprocess.Popen(
        [sys.executable, DRIVER, "--model", os.environ.get("SILC_TEST_MODEL", "panda"), "--connect", bridge["address"], "--lockstep", *extra],
        stdout=open(os.path.join(tmp, logname), "w"), stderr=subprocess.STDOUT)
    procs.append(p)
    return p


def connected():
    return [r for r in http("GET", API + "/robots")[1] if r["id"] == bridge["id"]][0]["connected"]


d1 = driver("driver1.log", "--log-every", "100", "--reconnect", *os.environ.get("SILC_TEST_DRIVER_ARGS", "").split())
wait(connected, 30, "the driver to connect")

# A session from the surface preset, unmodified but for `tuning: auto`. On a bridge robot its world (the
# simulated surface) is dropped: the surface is the twin's (a plate on a 100 N/m spring mount, tilted so that
# its rest offset rises 4 mm over the path). The preset learns between trials, its λ of 4 mm/N about 1/(the
# series stiffness of its impedance and its own 2 kN/m surface); against this twin's mount the series stiffness
# is 75 N/m, and unmodified it learns 0.3 of the error per trial (72 % by trial 5). In auto the tuner
# identifies the robot after trial 2 (trial 1's reference stands still; the world is estimated from two
# trials), finds it giving way to the measured force (the bridge's law), and raises λ from trial 3 on.
status, sess = http("POST", API + "/sessions",
                    {"name": "mujoco panda", "robot_id": bridge["id"], "preset": "surface-realistic", "overrides": {"tuning": "auto"}})
if status not in (200, 201):
    fail("creating the session: %s %s" % (status, sess))
sid = sess["id"]


def trial(n, expect_running=True):
    status, body = http("POST", API + "/sessions/%d/trials" % sid, {})
    # In auto a trial starts once the tuner has done with the last one's data.
    deadline = time.monotonic() + 120
    while status == 409 and "tuning_running" in body and time.monotonic() < deadline:
        time.sleep(0.3)
        status, body = http("POST", API + "/sessions/%d/trials" % sid, {})
    if status != 202:
        fail("starting trial %d: %s %s" % (n, status, body))
    return body["number"]


def finished(num, timeout=60):
    def done():
        s, b = http("GET", API + "/sessions/%d/trials/%d" % (sid, num))
        return b if s == 200 and b["status"] != "running" else None
    return wait(done, timeout, "trial %d to finish" % num)


errors = []
reruns = 0
n = 1
while n <= 5:
    t0 = time.monotonic()
    num = trial(n)
    b = finished(num)
    starved = re.findall(r"states at most (\d+) ms apart before", open(os.path.join(tmp, "driver1.log")).read())
    if (b["status"] == "aborted" and str(b.get("abort_reason")).startswith("link lost: no state") and starved
            and int(starved[-1]) >= 100 and reruns < 2):
        # The driver was starved of the CPU (this machine is shared): not what is tested. A discarded trial
        # restores the learned profile of before it exactly; the driver reconnects (--reconnect).
        reruns += 1
        print("NOTE: trial %d lost its link, the driver starved (states %s ms apart): discarded, run again" % (
            num, starved[-1]))
        status, body = http("POST", API + "/sessions/%d/trials/%d/discard" % (sid, num))
        if status >= 300:
            fail("discarding trial %d: %s %s" % (num, status, body))
        wait(connected, 30, "the driver to reconnect")
        continue
    if b["status"] != "completed":
        fail("trial %d ended %s: %s" % (num, b["status"], b.get("abort_reason")))
    errors.append(b["mean_abs_force_error_n"])
    print("learning trial %d (trial %d): %s, mean |f - fd| %.3f N (as measured %.3f N), rms %.3f N, max %.3f N, %d samples, "
          "%d deadline misses (%.1f s)" % (n, num, b["status"], b["mean_abs_force_error_n"], b["measured_mean_abs_force_error_n"], b["rms_force_error_n"], b["max_abs_force_error_n"], b["samples"],
        b["deadline_misses"], time.monotonic() - t0))
    n += 1
status, changes = http("GET", API + "/sessions/%d/changes" % sid)
tuned = [c for c in changes if "tuner" in c["what"].get("by", {})] if status == 200 else []
if not tuned:
    fail("the tuner changed nothing in 5 trials: %s" % (http("GET", API + "/sessions/%d/tuning" % sid),))
tuning = wait(lambda: (lambda r: r[1] if r[0] == 200 and r[1]["status"] != "running" else None)(
    http("GET", API + "/sessions/%d/tuning" % sid)), 120, "the tuner's re-check")
found = (tuning["report"] or {}).get("identified") or {"response": {"delay_s": float("nan"), "explained": float("nan")}}
print("the tuner, from trial %d: %.0f ms late, explains %.2f %% of the motion, law %s; applied: %s" % (
    tuned[0]["what"]["by"]["tuner"]["trial"], 1e3 * found["response"]["delay_s"], 100 * found["response"]["explained"],
    found.get("law"), json.dumps(tuned[0]["what"].get("changes", tuned[0]["what"]))[:300]))
drop = 1.0 - errors[-1] / errors[0]
print("mean |f - fd| from learning trial 1 to 5: %.3f N -> %.3f N (%.0f %% less)" % (errors[0], errors[-1], 100 * drop))
if not drop >= 0.8:
    fail("the force error fell by only %.0f %% (at least 80 %% expected)" % (100 * drop))

# The operator stops a trial: HOLD, then TRIAL_END (completed 0); the driver holds and runs on.
# (The driver prints a line every 100 ticks: the test acts at its 300th tick of a trial, 0.6 s in.)
def at_tick_300(seen):
    wait(lambda: "  tick 300 " in open(os.path.join(tmp, "driver1.log")).read()[seen:], 30, "300 ticks of the trial")


seen = len(open(os.path.join(tmp, "driver1.log")).read())
num = trial(6)
at_tick_300(seen)
status, body = http("POST", API + "/sessions/%d/trials/%d/stop" % (sid, num))
if status >= 300:
    fail("stopping trial %d: %s %s" % (num, status, body))
b = finished(num)
wait(lambda: "ended (completed 0)" in open(os.path.join(tmp, "driver1.log")).read()[seen:], 10, "the driver to hold")
print("trial %d, stopped: %s, %r, %d samples kept; the driver: held, TRIAL_END completed 0" % (
    num, b["status"], b.get("abort_reason"), b["samples"] or 0))
if b["status"] == "completed":
    fail("a stopped trial ended completed")

# A driver killed mid-trial: the trial ends aborted, "link lost".
seen = len(open(os.path.join(tmp, "driver1.log")).read())
num = trial(7)
at_tick_300(seen)
s, b = http("GET", API + "/sessions/%d/trials/%d" % (sid, num))
if b["status"] != "running":
    fail("trial %d is %s before the driver is killed" % (num, b["status"]))
d1.send_signal(signal.SIGKILL)
d1.wait()
b = finished(num)
print("trial %d, driver killed: %s, %r, %d samples kept" % (num, b["status"], b.get("abort_reason"), b["samples"] or 0))
if b["status"] != "aborted" or not str(b.get("abort_reason")).startswith("link lost"):
    fail("a killed driver: expected aborted with 'link lost', got %s %r" % (b["status"], b.get("abort_reason")))

# A driver that sends a NaN force (fault injection, its first trial, tick 300): refused, the trial aborted.
wait(lambda: not connected(), 10, "the dead driver to be dropped")
d2 = driver("driver2.log", "--inject-nan-force", "1:300")
wait(connected, 30, "the second driver to connect")
num = trial(8)
b = finished(num)
print("trial %d, NaN force: %s, %r, %d samples kept" % (num, b["status"], b.get("abort_reason"), b["samples"] or 0))
if b["status"] != "aborted":
    fail("a NaN force: expected the trial aborted, got %s" % b["status"])
try:
    d2.wait(timeout=5)
except subprocess.TimeoutExpired:
    fail("the driver did not exit after the server refused its frame")
dlog = open(os.path.join(tmp, "driver2.log")).read()
print("driver after the refusal: exit %d, %s" % (d2.returncode, dlog.strip().splitlines()[-1]))

cleanup()
print("PASS test-mujoco (%.0f s)" % (time.monotonic() - t_start))
PYTHON
