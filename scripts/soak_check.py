"""The chaos soak's checker (`scripts/soak.sh`): reads the history a soak
run wrote — the trials and samples every server stored, the drivers' own
logs, the writes the servers acknowledged and what became of them, every
answer's status, what the live clients saw, each server's memory — and
lists every violation of what silc promises under faults:

- every sample a driver sent for a stored trial is stored exactly once, in
  order: all of them for a completed trial, else a prefix of them (what was
  committed before the fault) and the trial ended otherwise with a reason;
- a simulated robot's samples one period apart from the first, none lost
  or twice;
- no trial left `running`;
- no robot driven by two servers at once: no two trials of one robot
  overlap in time (a trial lasts from its start to the later of its end and
  its last sample), and no driver given a trial while its last one ran;
- every acknowledged write (2xx) is there after the run;
- no 5xx other than 503 (storage unavailable);
- what a live client saw end is what is stored;
- every accepted path exports (as JSON);
- no process crashed (a panic, a signal not the soak's);
- every server's memory within its bound.

Pure functions of the history (a dict, as `soak.py` writes it as JSON):
`scripts/test_soak_check.py` plants each kind of violation and sees it
caught. Run alone: `python3 scripts/soak_check.py HISTORY.json`.
"""

import json
import sys

# How far two trials of one robot may seem to overlap (s): a trial's start
# is stamped before its first tick, its end after its last commit.
OVERLAP_TOLERANCE_S = 0.25

# How far apart a simulated robot's samples may be from one period (s).
PERIOD_TOLERANCE_S = 1e-6


def parse_driver_log(text):
    """A driver's log (`silc robot-sim --log`) as its trials: for each
    trial number (a session's: several sessions reuse them), each time it
    was started, the times (`t_s`) of the states it sent, in order, the
    wall clock at its start and how it ended; and the driver's violations
    of its own (a trial given while another ran)."""
    trials = {}
    problems = []
    current = None
    for line in text.splitlines():
        parts = line.split()
        if not parts:
            continue
        kind = parts[0]
        if kind == "connect":
            current = None
        elif kind == "start" and len(parts) >= 3:
            n = int(parts[1])
            if current is not None:
                problems.append(
                    f"the driver was given trial {n} while trial {current['number']} ran on it"
                )
            current = {"number": n, "t_s": [], "started": float(parts[2]), "ended": None}
            trials.setdefault(n, []).append(current)
        elif kind == "state" and len(parts) >= 4 and current is not None:
            current["t_s"].append(float(parts[3]))
        elif kind == "end" and len(parts) >= 3:
            if current is not None:
                current["ended"] = parts[2] == "1"
            current = None
        elif kind == "close":
            current = None
    return trials, problems


def driver_trial(drivers_trials, number, started):
    """The driver's record of the stored trial `number` started at wall
    clock `started`: the start of that number nearest it (within 5 s)."""
    near = [
        d for d in drivers_trials.get(number, []) if started is None or abs(d["started"] - started) < 5.0
    ]
    if not near:
        return None
    return min(near, key=lambda d: abs(d["started"] - (started or d["started"])))


def check_samples(trial, sent, period_s):
    """The violations of one stored trial's samples: against what its
    driver sent (`sent`, a bridge robot), or one period apart (`period_s`,
    a simulated robot)."""
    name = f"trial {trial['session']}/{trial['number']} ({trial['robot']})"
    t = trial["t_s"]
    out = []
    for i in range(1, len(t)):
        if t[i] == t[i - 1]:
            out.append(f"{name}: sample at t = {t[i]} s stored twice (index {i})")
            break
        if t[i] < t[i - 1]:
            out.append(f"{name}: samples out of order at index {i} ({t[i - 1]} then {t[i]} s)")
            break
    if trial.get("samples") is not None and trial["samples"] != len(t):
        out.append(f"{name}: says {trial['samples']} samples, {len(t)} stored")
    completed = trial["status"] == "completed"
    if sent is not None:
        if completed and t != sent:
            missing = [x for x in sent if x not in set(t)]
            extra = [x for x in t if x not in set(sent)]
            out.append(
                f"{name}: completed with {len(t)} samples stored of the {len(sent)} its driver sent"
                + (f"; lost from t = {missing[0]} s ({len(missing)} in all)" if missing else "")
                + (f"; {len(extra)} never sent, the first at t = {extra[0]} s" if extra else "")
            )
        elif not completed and t != sent[: len(t)]:
            k = next((i for i, (a, b) in enumerate(zip(t, sent)) if a != b), min(len(t), len(sent)))
            out.append(
                f"{name}: {trial['status']} with {len(t)} samples that are not the first {len(t)} its driver sent"
                f" (they differ at index {k})"
            )
    elif period_s and len(t) > 1:
        if t[0] > period_s + PERIOD_TOLERANCE_S:
            out.append(f"{name}: its first sample at t = {t[0]} s, after the first period")
        for i in range(1, len(t)):
            dt = t[i] - t[i - 1]
            if abs(dt - period_s) > PERIOD_TOLERANCE_S and dt > 0:
                out.append(f"{name}: a gap of {dt:.6f} s at t = {t[i - 1]} s (samples lost)")
                break
    return out


def check_overlaps(trials):
    """Trials of one robot that overlap in time: the robot driven twice."""
    out = []
    by_robot = {}
    for tr in trials:
        if tr.get("started") is None:
            continue
        last = tr["started"] + (tr["t_s"][-1] if tr["t_s"] else 0.0)
        end = max(x for x in (tr.get("ended"), last) if x is not None)
        by_robot.setdefault(tr["robot"], []).append((tr["started"], end, tr))
    for robot, spans in by_robot.items():
        spans.sort(key=lambda s: s[0])
        for (s0, e0, a), (s1, _e1, b) in zip(spans, spans[1:]):
            if s1 < e0 - OVERLAP_TOLERANCE_S:
                out.append(
                    f"robot {robot} driven twice at once: trial {a['session']}/{a['number']}"
                    f" ({a.get('server', '?')}) ran until {e0:.3f}, trial {b['session']}/{b['number']}"
                    f" ({b.get('server', '?')}) started at {s1:.3f} ({e0 - s1:.3f} s of overlap)"
                )
    return out


def check(history):
    """Every violation in `history`, as sentences."""
    out = []
    drivers = {}
    for robot, text in history.get("driver_logs", {}).items():
        trials, problems = parse_driver_log(text)
        drivers[robot] = trials
        out += [f"driver of {robot}: {p}" for p in problems]
    for tr in history.get("trials", []):
        name = f"trial {tr['session']}/{tr['number']} ({tr['robot']})"
        if tr["status"] == "running":
            out.append(f"{name} left running after the run")
            continue
        if tr["status"] != "completed" and not tr.get("abort_reason"):
            out.append(f"{name} is {tr['status']} without a reason")
        sent = None
        if tr["robot"] in drivers:
            d = driver_trial(drivers[tr["robot"]], tr["number"], tr.get("started"))
            if d is None:
                if tr["t_s"]:
                    out.append(f"{name}: {len(tr['t_s'])} samples stored, its driver never started it")
                continue
            sent = d["t_s"]
        out += check_samples(tr, sent, tr.get("period_s"))
    out += check_overlaps(history.get("trials", []))
    for ack in history.get("acks", []):
        if not ack.get("found"):
            out.append(f"acknowledged write lost: {ack['what']} ({ack.get('why', 'not there after the run')})")
    for c in history.get("crashes", []):
        out.append(f"{c['process']} crashed (exit {c['code']}) outside any fault")
    for r in history.get("responses", []):
        if r["status"] >= 500 and r["status"] != 503:
            out.append(f"{r['method']} {r['path']} on {r['server']} answered {r['status']}: {r.get('body', '')[:200]}")
    stored = {(t["session"], t["number"]): t for t in history.get("trials", [])}
    for seen in history.get("live_ends", []):
        t = stored.get((seen["session"], seen["number"]))
        if t is None:
            out.append(f"a live client saw trial {seen['session']}/{seen['number']} end; it is not stored")
        elif t["status"] != seen["status"]:
            out.append(
                f"a live client saw trial {seen['session']}/{seen['number']} end {seen['status']}; it is stored {t['status']}"
            )
    for e in history.get("exports", []):
        if e["status"] != 200:
            out.append(f"accepted path {e['id']} does not export: {e['status']} {e.get('body', '')[:200]}")
    bound = history.get("memory_bound_kib")
    for server, peak in history.get("memory_peak_kib", {}).items():
        if bound and peak > bound:
            out.append(f"{server}: memory peaked at {peak // 1024} MiB, over its bound of {bound // 1024} MiB")
    return out


def main(argv):
    with open(argv[1], encoding="utf-8") as f:
        history = json.load(f)
    violations = check(history)
    for v in violations:
        print(f"VIOLATION {v}")
    print(f"checker: {len(violations)} violation(s)")
    return 1 if violations else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
