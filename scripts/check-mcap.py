"""Reads silc's MCAP recordings with another implementation: the `mcap`
reader from PyPI with its Protobuf decoder (what Foxglove's and rerun's
users script with). Starts `silc serve` on a fresh database, runs two
trials, downloads a trial's and the session's recordings and checks that
every sample of the samples route is in them, value for value, on channels
with the documented schemas.

    target/mcap-venv/bin/python scripts/check-mcap.py target/debug/silc
"""

import json
import os
import subprocess
import sys
import tempfile
import time
import urllib.request

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

STATE_FIELDS = ["t_s", "s_m", "speed_m_s", "x_m", "x2_m", "v_m_s", "v2_m_s",
                "f_n", "f2_n", "reference_m", "reference2_m", "ef_n", "ef2_n"]
SCHEMAS = {"/silc/state": "SilcState", "/silc/robot": "foxglove.PoseInFrame",
           "/silc/profile": "SilcProfile", "/silc/scene": "foxglove.SceneUpdate",
           "/silc/events": "foxglove.Log"}


def main(binary):
    with tempfile.TemporaryDirectory() as tmp:
        server = subprocess.Popen(
            [binary, "serve", "--addr", "127.0.0.1:0", "--db", os.path.join(tmp, "silc.db"),
             "--sim-time-scale", "max"],
            stderr=subprocess.PIPE, text=True)
        try:
            base = None
            for line in server.stderr:
                if "silc listening on " in line:
                    base = line.split("silc listening on ")[1].split()[0] + "/api/v1"
                    break
            if base is None:
                sys.exit("the server did not start")
            check(base, tmp)
        finally:
            server.terminate()
            server.wait()
    print("mcap read back with the Python reader: ok")


def call(url, body=None):
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req) as r:
        raw = r.read()
        return raw if r.headers.get_content_type() != "application/json" else json.loads(raw)


def check(base, tmp):
    s = call(f"{base}/sessions", {"name": "mcap", "robot_id": 1, "preset": "teach-one-obstacle"})
    sid = s["id"]
    for n in (1, 2):
        call(f"{base}/sessions/{sid}/trials", {})
        until = time.time() + 60
        while call(f"{base}/sessions/{sid}/trials/{n}")["status"] == "running":
            if time.time() > until:
                sys.exit(f"trial {n} did not end")
            time.sleep(0.1)
    columns = {n: call(f"{base}/sessions/{sid}/trials/{n}/samples") for n in (1, 2)}
    for name, url, trials in [
        ("trial", f"{base}/sessions/{sid}/trials/1/export?format=mcap", (1,)),
        ("session", f"{base}/sessions/{sid}/export?format=mcap", (1, 2)),
    ]:
        path = os.path.join(tmp, f"{name}.mcap")
        with open(path, "wb") as f:
            f.write(call(url))
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
            for topic, schema in SCHEMAS.items():
                assert topics.get(topic, "").endswith(schema), (topic, topics)
            got = {n: [] for n in trials}
            for _, channel, _, msg in reader.iter_decoded_messages(topics=["/silc/state"]):
                got[msg.trial].append(msg)
        for n in trials:
            want = columns[n]
            assert len(got[n]) == want["count"], (name, n, len(got[n]), want["count"])
            for i, m in enumerate(got[n]):
                for field in STATE_FIELDS:
                    assert getattr(m, field) == want[field][i], (name, n, i, field)
        print(f"{name}: {sum(len(v) for v in got.values())} samples, every one as stored; "
              f"channels {sorted(topics)}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "target/debug/silc")
