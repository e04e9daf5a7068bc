"""A scripting user's check of the OpenAPI document: a Python client
generated from it alone (openapi-python-client) creates a session, runs a
trial to its end, reads its samples, the session's changes, the tuner's
report and a tuning-lab sweep's result (parsed into the document's types: a
field the document requires and the server leaves out fails here).

    python scripts/openapi-client.py API_URL   (the generated client importable)
"""

import sys
import time

from silc_client import Client
from silc_client.api.robots import list_robots
from silc_client.api.sessions import create_session, get_session, get_tuning
from silc_client.api.tuning_lab import create_sweep, get_sweep
from silc_client.api.trials import create_trial, get_trial, trial_samples
from silc_client.models import ErrorBody, SessionIn, SweepIn, TrialIn

base = sys.argv[1]
client = Client(base_url=base, raise_on_unexpected_status=True)

robots = list_robots.sync(client=client)
sim = next(r for r in robots if r.simulated)
session = create_session.sync(
    client=client,
    body=SessionIn(name="from python", robot_id=sim.id, preset="teach-realistic"),
)
assert not isinstance(session, ErrorBody), session
assert session.name == "from python" and session.version >= 1, session

# A bad one is refused, naming the field, in the document's error shape.
refused = create_session.sync(
    client=client,
    body=SessionIn(name="bad", robot_id=sim.id, preset="no-such-preset"),
)
assert isinstance(refused, ErrorBody) and refused.error.field == "preset", refused

trial = create_trial.sync(id=session.id, client=client, body=TrialIn())
assert not isinstance(trial, ErrorBody), trial
deadline = time.monotonic() + 120
while True:
    t = get_trial.sync(id=session.id, n=trial.number, client=client)
    if t.status != "running":
        break
    assert time.monotonic() < deadline, "the trial never ended"
    time.sleep(0.2)
assert t.status == "completed", t
columns = trial_samples.sync(id=session.id, n=trial.number, client=client)
assert columns.count == t.samples and columns.count > 100, (columns.count, t.samples)
assert len(columns.t_s) == columns.count and len(columns.f_n) == columns.count
again = get_session.sync(id=session.id, client=client)
assert again.id == session.id

# The session advises (a preset not of the paper's): after its first trial
# the tuner reports the robot it identified and what it recommends.
deadline = time.monotonic() + 300
while True:
    tuning = get_tuning.sync(id=session.id, client=client)
    if not isinstance(tuning, ErrorBody) and tuning.status != "running":
        break
    assert time.monotonic() < deadline, "the tuner never settled"
    time.sleep(0.5)
assert tuning.status == "ready", (tuning.status, tuning.reason)
report = tuning.report
response = report.identified.response
assert report.trial == t.number and 0.0 <= response.delay_s < 0.1, report
assert len(report.trace.t_s) == len(report.trace.measured_m) == len(report.trace.modelled_m) > 0
assert report.recommended is not None and report.recommended.safe, report.recommended
assert all(c.field for c in report.changes), report.changes
assert report.identified.impedance.status == "identified", report.identified.impedance

# A small sweep of the tuning lab, on the CPU: its heat map and where its
# environment came from (one trial: the scenario's, and why).
sweep = create_sweep.sync(
    id=session.id,
    client=client,
    body=SweepIn(variants=40, learning_rate_steps=5, speed_change_steps=4, trials=4, backend="cpu"),
)
assert not isinstance(sweep, ErrorBody), sweep
deadline = time.monotonic() + 300
while sweep.status == "running":
    assert time.monotonic() < deadline, "the sweep never ended"
    time.sleep(0.5)
    sweep = get_sweep.sync(id=session.id, sid=sweep.id, client=client)
assert sweep.status == "completed", (sweep.status, sweep.error)
heat = sweep.result.report
assert len(heat.cells) == len(heat.learning_rates_m_n) * len(heat.speed_changes_m_s) == 20, heat
assert heat.nominal.outcome.status in ("converged", "slow", "oscillating", "unstable"), heat.nominal
assert sweep.result.environment.source == "scenario" and sweep.result.environment.reason, sweep.result.environment
print(
    f"openapi client: ok (session {session.id}, trial {t.number}: {columns.count} samples, "
    f"mean |ef| {t.mean_abs_force_error_n:.4f} N; tuned: {response.delay_s * 1e3:.0f} ms late, "
    f"{len(report.changes)} parameters recommended; a sweep of {len(heat.cells)} cells)"
)
