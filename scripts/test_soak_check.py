"""The soak checker's own tests: a clean history passes, and each planted
violation — a lost sample, a duplicated one, a trial left running, a robot
driven by two servers at once, and the others the checker promises — is
caught, naming it. Run: `python3 -m unittest scripts/test_soak_check.py`.
"""

import copy
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import soak_check  # noqa: E402

PERIOD = 0.001


def times(n):
    # As the driver counts them: repeated sums, not k * period.
    out, t = [], 0.0
    for _ in range(n):
        out.append(t)
        t += PERIOD
    return out


def driver_log(trials):
    """A driver's log of `trials`: (number, wall start, t_s list, completed)."""
    lines = ["connect 1000.0"]
    for n, wall, ts, completed in trials:
        lines.append(f"start {n} {wall}")
        lines += [f"state {n} {k + 1} {t!r}" for k, t in enumerate(ts)]
        if completed is not None:
            lines.append(f"end {n} {1 if completed else 0} {wall + len(ts) * PERIOD}")
    lines.append("close 2000.0 ok")
    return "\n".join(lines) + "\n"


def clean():
    bridge1, bridge2 = times(500), times(400)
    return {
        "driver_logs": {
            "cell-a/bridge-1": driver_log([(1, 1000.0, bridge1, True), (2, 1001.0, bridge2, False)])
        },
        "trials": [
            {"session": 1, "number": 1, "robot": "cell-a/bridge-1", "status": "completed", "abort_reason": None,
             "samples": 500, "started": 1000.0, "ended": 1000.5, "t_s": bridge1, "period_s": None},
            # Interrupted: the first 300 of the 400 sent were committed.
            {"session": 1, "number": 2, "robot": "cell-a/bridge-1", "status": "interrupted",
             "abort_reason": "the server driving the robot stopped while the trial ran",
             "samples": 300, "started": 1001.0, "ended": 1003.0, "t_s": bridge2[:300], "period_s": None},
            {"session": 2, "number": 1, "robot": "cell-a/sim", "status": "completed", "abort_reason": None,
             "samples": 600, "started": 1000.0, "ended": 1000.7, "t_s": times(600), "period_s": PERIOD},
            {"session": 2, "number": 2, "robot": "cell-a/sim", "status": "aborted",
             "abort_reason": "storage unavailable: …", "samples": 100, "started": 1001.0, "ended": 1001.2,
             "t_s": times(100), "period_s": PERIOD},
        ],
        "acks": [{"what": "session 1 created on cell-a", "found": True}],
        "responses": [{"server": "cell-a", "method": "POST", "path": "/sessions/1/trials", "status": 503, "body": ""}],
        "live_ends": [{"session": 1, "number": 1, "status": "completed"}],
        "exports": [{"id": 1, "status": 200}],
        "memory_bound_kib": 1024 * 1024,
        "memory_peak_kib": {"cell-a": 90 * 1024},
    }


class Checker(unittest.TestCase):
    def violations(self, history):
        return soak_check.check(history)

    def caught(self, history, *words):
        v = self.violations(history)
        self.assertTrue(v, "the planted violation was not caught")
        self.assertTrue(any(all(w in x for w in words) for x in v), f"{words} not in {v}")

    def test_a_clean_history_passes(self):
        self.assertEqual(self.violations(clean()), [])

    def test_a_lost_sample_is_caught(self):
        h = clean()
        del h["trials"][0]["t_s"][250]
        h["trials"][0]["samples"] = 499
        self.caught(h, "trial 1/1", "499 samples stored of the 500", "lost from t = ")
        # A simulated robot's: a gap.
        h = clean()
        del h["trials"][2]["t_s"][10]
        h["trials"][2]["samples"] = 599
        self.caught(h, "trial 2/1", "gap")
        # In the middle of an interrupted trial: not the first ones sent.
        h = clean()
        del h["trials"][1]["t_s"][5]
        h["trials"][1]["samples"] = 299
        self.caught(h, "trial 1/2", "not the first 299", "index 5")

    def test_a_duplicated_sample_is_caught(self):
        h = clean()
        t = h["trials"][0]["t_s"]
        t.insert(100, t[100])
        h["trials"][0]["samples"] = len(t)
        self.caught(h, "trial 1/1", "stored twice")
        h = clean()
        t = h["trials"][2]["t_s"]
        t.insert(7, t[7])
        h["trials"][2]["samples"] = len(t)
        self.caught(h, "trial 2/1", "stored twice")

    def test_samples_out_of_order_are_caught(self):
        h = clean()
        t = h["trials"][2]["t_s"]
        t[3], t[4] = t[4], t[3]
        self.caught(h, "trial 2/1", "out of order")

    def test_a_trial_left_running_is_caught(self):
        h = clean()
        h["trials"][3]["status"] = "running"
        self.caught(h, "trial 2/2", "left running")

    def test_a_robot_driven_twice_at_once_is_caught(self):
        # A second server started a trial on the robot while the first one's
        # still ran (its last sample later than the other's start).
        h = clean()
        h["trials"].append(
            {"session": 3, "number": 1, "robot": "cell-a/sim", "status": "completed", "abort_reason": None,
             "samples": 600, "started": 1000.3, "ended": 1001.0, "t_s": times(600), "period_s": PERIOD,
             "server": "cell-a-2"}
        )
        self.caught(h, "robot cell-a/sim driven twice at once", "trial 3/1")
        # By its samples even where its end was stamped early (the taker's).
        h = clean()
        h["trials"][3]["ended"] = 1001.01
        h["trials"][3]["t_s"] = times(900)
        h["trials"][3]["samples"] = 900
        h["trials"].append(
            {"session": 3, "number": 1, "robot": "cell-a/sim", "status": "completed", "abort_reason": None,
             "samples": 10, "started": 1001.5, "ended": 1001.6, "t_s": times(10), "period_s": PERIOD}
        )
        self.caught(h, "robot cell-a/sim driven twice at once")
        # And a driver given a trial while its last one ran.
        h = clean()
        h["driver_logs"]["cell-a/bridge-1"] = (
            "connect 1.0\nstart 1 1000.0\nstate 1 1 0.0\nstart 2 1000.5\nstate 2 1 0.0\nclose 2.0 ok\n"
        )
        self.caught(h, "driver of cell-a/bridge-1", "given trial 2 while trial 1 ran")

    def test_samples_the_driver_never_sent_are_caught(self):
        h = clean()
        h["trials"][0]["t_s"] = h["trials"][0]["t_s"] + [0.5]
        h["trials"][0]["samples"] = 501
        self.caught(h, "trial 1/1", "1 never sent")
        h = clean()
        h["trials"].append(
            {"session": 1, "number": 3, "robot": "cell-a/bridge-1", "status": "aborted", "abort_reason": "x",
             "samples": 2, "started": 1005.0, "ended": 1005.1, "t_s": [0.0, 0.001], "period_s": None}
        )
        self.caught(h, "trial 1/3", "its driver never started it")

    def test_an_end_without_a_reason_is_caught(self):
        h = clean()
        h["trials"][3]["abort_reason"] = ""
        self.caught(h, "trial 2/2", "without a reason")

    def test_a_lost_acknowledged_write_is_caught(self):
        h = clean()
        h["acks"].append({"what": "accepted path 4 of session 1 on cell-b", "found": False, "why": "GET answered 404"})
        self.caught(h, "acknowledged write lost", "accepted path 4", "404")

    def test_a_5xx_other_than_503_is_caught(self):
        h = clean()
        h["responses"].append({"server": "cell-b", "method": "GET", "path": "/sessions", "status": 500, "body": "oops"})
        self.caught(h, "GET /sessions on cell-b answered 500")

    def test_what_a_live_client_saw_is_what_is_stored(self):
        h = clean()
        h["live_ends"].append({"session": 1, "number": 2, "status": "completed"})
        self.caught(h, "saw trial 1/2 end completed", "stored interrupted")
        h = clean()
        h["live_ends"].append({"session": 9, "number": 1, "status": "completed"})
        self.caught(h, "saw trial 9/1 end", "not stored")

    def test_an_accepted_path_that_does_not_export_is_caught(self):
        h = clean()
        h["exports"].append({"id": 2, "status": 422, "body": "frame"})
        self.caught(h, "accepted path 2 does not export")

    def test_memory_past_its_bound_is_caught(self):
        h = clean()
        h["memory_peak_kib"]["cell-b"] = 2 * 1024 * 1024
        self.caught(h, "cell-b: memory peaked at 2048 MiB")

    def test_a_crash_is_caught(self):
        h = clean()
        h["crashes"] = [{"process": "cell-b", "code": 101, "at": 1000.0}]
        self.caught(h, "cell-b crashed (exit 101)")

    def test_the_history_is_not_changed(self):
        h = clean()
        before = copy.deepcopy(h)
        self.violations(h)
        self.assertEqual(h, before)


if __name__ == "__main__":
    unittest.main()
