"""Reads silc's recordings with other implementations: the MCAP files with
the `mcap` reader from PyPI and its Protobuf decoder (what Foxglove's and
rerun's users script with), the rosbag2 bags with PyPI's `rosbags` (its
rosbag2 `Reader` and CDR deserialiser, what ROS 2 users script with, no ROS
installed). Starts `silc serve` on a fresh database, runs two trials,
downloads a trial's and the session's recordings in both formats and checks
that every sample of the samples route is in them, value for value, on
channels with the documented schemas and ROS types; `silc export --format
rosbag2 --out DIR` writes the same bag as a folder.

    target/mcap-venv/bin/python scripts/check-mcap.py target/debug/silc
"""

import io
import json
import os
import tarfile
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
            sid, columns = check(base, tmp)
            for name, url, trials in [
                ("trial", f"{base}/sessions/{sid}/trials/1/export?format=rosbag2", (1,)),
                ("session", f"{base}/sessions/{sid}/export?format=rosbag2", (1, 2)),
            ]:
                raw = call(url)
                folder = os.path.join(tmp, f"bag-{name}")
                with tarfile.open(fileobj=io.BytesIO(raw)) as t:
                    names = t.getnames()
                    t.extractall(folder, filter="data")
                (top,) = {n.split("/")[0] for n in names}
                check_bag(os.path.join(folder, top), columns, trials, name)
            # The command line writes the same bag as a folder.
            folder = os.path.join(tmp, "bag-cli")
            subprocess.run([binary, "export", "--db", os.path.join(tmp, "silc.db"),
                            "--session", str(sid), "--format", "rosbag2", "--out", folder],
                           check=True)
            check_bag(folder, columns, (1, 2), "silc export")
        finally:
            server.terminate()
            server.wait()
    print("mcap read back with the Python reader, rosbag2 with rosbags: ok")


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
    return sid, columns


BAG_TYPES = {"/silc/force": "geometry_msgs/msg/WrenchStamped",
             "/silc/pose": "geometry_msgs/msg/PoseStamped",
             "/silc/state": "std_msgs/msg/Float64MultiArray",
             "/silc/learned_path": "nav_msgs/msg/Path"}


def check_bag(folder, columns, trials, name):
    """The bag opens with rosbags as a rosbag2 folder; every sample is in
    its force, pose and state topics value for value, each trial's learned
    path after it."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    state = {n: [] for n in trials}
    forces, poses, paths = [], [], []
    with Reader(folder) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types == BAG_TYPES, types
        assert reader.message_count == sum(c.msgcount for c in reader.connections)
        for c, stamp, raw in reader.messages():
            msg = store.deserialize_cdr(raw, c.msgtype)
            if c.topic == "/silc/state":
                labels = msg.layout.dim[0].label.split(",")
                row = dict(zip(labels, msg.data))
                state[int(row["trial"])].append(row)
            elif c.topic == "/silc/force":
                forces.append((msg.wrench.force.x, msg.wrench.force.y))
                assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == stamp
            elif c.topic == "/silc/pose":
                poses.append(msg.pose.position)
            else:
                paths.append(len(msg.poses))
    i = 0
    for n in trials:
        want = columns[n]
        assert len(state[n]) == want["count"], (name, n, len(state[n]), want["count"])
        for k, row in enumerate(state[n]):
            for field in STATE_FIELDS:
                assert row[field] == want[field][k], (name, n, k, field, row[field])
            assert forces[i] == (want["f_n"][k], want["f2_n"][k]), (name, n, k)
            i += 1
    assert len(forces) == len(poses) == i, (len(forces), len(poses), i)
    assert len(paths) == len(trials) and all(p > 1 for p in paths), paths
    print(f"rosbag2 {name}: {i} samples on {sorted(types)}, every one as stored; "
          f"{len(paths)} learned paths")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "target/debug/silc")
