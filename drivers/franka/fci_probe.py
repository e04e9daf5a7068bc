#!/usr/bin/env python3
"""A tiny FCI v10 client for checking franka-sim / push_server.py without libfranka.

Connects (protocol 10), optionally sends SetCollisionBehavior, reads the state, and with
``--torque SECONDS`` runs (``--motions N`` times) a torque-control motion (Move: external controller, no motion
generator) that answers every state with zero torques (the sim compensates gravity, so the
arm floats and a push moves it). Prints one JSON line per ``--every`` states and a summary:
the flange's displacement, the largest |O_F_ext_hat_K|, the Move's terminal status, the
robot mode and error names; ``--recover`` then sends AutomaticErrorRecovery.

Exit status 0 when everything the options asked for happened; ``--expect-reflex NAME``
makes it a failure when no motion was aborted by that reflex (any other abort always is), and
``--expect-push-n F`` one whose largest |force| in O_F_ext_hat_K stayed below F N.

``--teacher-beside-m D`` (needs push_server's ``--control-port``): checks that POST /push
refuses a malformed teacher with 400 naming the field, then adds a teacher (defaults: 30 N/m,
1 N*s/m, 0.1 s lag, motion clock from t_s = 0) whose wanted path is a line along base x,
D m beside the flange in +y, and checks in the first motion that O_F_ext_hat_K points away
from the path (-y: the robot's reaction to a pull toward +y) in the first 0.3 s, that GET
/status lists the teacher active, and that the floating flange moved toward the path (its
closest approach under half the start distance, reached by moving +y at least D / 2; the
zero-torque arm is underdamped on the teacher's spring and overshoots the path).

Usage: fci_probe.py [--host 127.0.0.1] [--port 1337] [--torque 1.0] [--motions 1] [--every 100]
                    [--collision-behavior F_UPPER] [--expect-reflex cartesian_reflex]
                    [--expect-push-n 10] [--recover]
                    [--control-port N --teacher-beside-m 0.05]
"""

import argparse
import json
import math
import select
import socket
import struct
import sys
import time
import urllib.error
import urllib.request

HEADER = struct.Struct("<III")  # command, command_id, size
K_CONNECT, K_MOVE, K_STOP_MOVE, K_SET_COLLISION, K_RECOVERY = 0, 1, 2, 3, 10
MOVE_STATUS = ["kSuccess", "kMotionStarted", "kPreempted", "kPreemptedDueToActivatedSafetyFunctions",
               "kCommandRejectedDueToActivatedSafetyFunctions", "kCommandNotPossibleRejected",
               "kStartAtSingularPoseRejected", "kInvalidArgumentRejected", "kReflexAborted",
               "kEmergencyAborted", "kInputErrorAborted", "kAborted"]
ROBOT_MODES = ["kOther", "kIdle", "kMove", "kGuiding", "kReflex", "kUserStopped", "kAutomaticErrorRecovery"]

#: v10 RobotState (rbk_types.h, packed, float32), in wire order: (name, count).
STATE_FIELDS = [
    ("message_id", 1), ("O_T_EE", 16), ("O_T_EE_d", 16), ("F_T_EE", 16), ("EE_T_K", 16),
    ("F_T_NE", 16), ("NE_T_EE", 16), ("m_ee", 1), ("I_ee", 9), ("F_x_Cee", 3), ("m_load", 1),
    ("I_load", 9), ("F_x_Cload", 3), ("elbow", 2), ("elbow_d", 2), ("tau_J", 7), ("tau_J_d", 7),
    ("dtau_J", 7), ("q", 7), ("q_d", 7), ("dq", 7), ("dq_d", 7), ("ddq_d", 7), ("joint_contact", 7),
    ("cartesian_contact", 6), ("joint_collision", 7), ("cartesian_collision", 6),
    ("tau_ext_hat_filtered", 7), ("O_F_ext_hat_K", 6), ("K_F_ext_hat_K", 6), ("O_dP_EE_d", 6),
    ("O_ddP_O", 3), ("elbow_c", 2), ("delbow_c", 2), ("ddelbow_c", 2), ("O_T_EE_c", 16),
    ("O_dP_EE_c", 6), ("O_ddP_EE_c", 6), ("theta", 7), ("dtheta", 7), ("accelerometer_top", 18),
    ("accelerometer_bottom", 18), ("motion_generator_mode", 1), ("controller_mode", 1),
    ("errors", 41), ("reflex_reason", 41), ("robot_mode", 1), ("control_command_success_rate", 1),
]
STATE = struct.Struct("<Q" + "".join(
    ("%dB" % n if name in ("motion_generator_mode", "controller_mode", "errors", "reflex_reason", "robot_mode")
     else "%df" % n) for name, n in STATE_FIELDS[1:]))
assert STATE.size == 1377, STATE.size
ERROR_NAMES = None  # filled lazily from push_server (same list as libfranka)

#: RobotCommand: message_id, MotionGeneratorCommand, ControllerCommand (packed).
COMMAND = struct.Struct("<Q7d7d16d6d2d??7d?")


def parse_state(data):
    values = STATE.unpack(data)
    out, i = {}, 0
    for name, n in STATE_FIELDS:
        out[name] = values[i] if n == 1 else list(values[i:i + n])
        i += n
    return out


def error_names(flags):
    global ERROR_NAMES
    if ERROR_NAMES is None:
        sys.path.insert(0, __file__.rsplit("/", 1)[0])
        from push_server import ERROR_NAMES as names
        ERROR_NAMES = names
    return [ERROR_NAMES[i] for i, f in enumerate(flags) if f]


class Probe:
    def __init__(self, host, port, timeout=5.0):
        self.tcp = socket.create_connection((host, port), timeout=timeout)
        self.tcp.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.udp.bind(("127.0.0.1" if host in ("127.0.0.1", "localhost") else "", 0))
        self.udp.settimeout(timeout)
        self.next_id = 1
        self.server_addr = None
        self.responses = []  # (command, id, payload)
        reply = self.command(K_CONNECT, struct.pack("<HH", 10, self.udp.getsockname()[1]))
        status, version = struct.unpack("<BH", reply[:3])
        if status != 0:
            raise SystemExit("Connect refused: status %d, server version %d" % (status, version))
        self.version = version

    def send(self, command, payload):
        ident = self.next_id
        self.next_id += 1
        self.tcp.sendall(HEADER.pack(command, ident, HEADER.size + len(payload)) + payload)
        return ident

    def read_response(self, timeout):
        """One TCP response (command, id, payload) or None."""
        r, _, _ = select.select([self.tcp], [], [], timeout)
        if not r:
            return None
        head = self._exact(HEADER.size)
        command, ident, size = HEADER.unpack(head)
        return command, ident, self._exact(size - HEADER.size)

    def _exact(self, n):
        buf = b""
        while len(buf) < n:
            chunk = self.tcp.recv(n - len(buf))
            if not chunk:
                raise SystemExit("the server closed the TCP connection")
            buf += chunk
        return buf

    def wait_for(self, ident, timeout=5.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for k, (command, rid, payload) in enumerate(self.responses):
                if rid == ident:
                    del self.responses[k]
                    return payload
            resp = self.read_response(max(0.0, deadline - time.monotonic()))
            if resp is not None:
                self.responses.append(resp)
        raise SystemExit("no response to command id %d within %.1f s" % (ident, timeout))

    def command(self, command, payload, timeout=5.0):
        return self.wait_for(self.send(command, payload), timeout)

    def state(self):
        data, addr = self.udp.recvfrom(4096)
        self.server_addr = addr
        return parse_state(data)

    def latest_state(self):
        """The newest state: one fresh datagram, after dropping everything queued."""
        self.udp.setblocking(False)
        try:
            while True:
                self.udp.recvfrom(4096)
        except BlockingIOError:
            pass
        finally:
            self.udp.settimeout(5.0)
        return self.state()

    def send_torques(self, message_id, tau, finished=False):
        q0 = [0.0] * 7
        pose = [1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0]
        packet = COMMAND.pack(message_id, *q0, *q0, *pose, *([0.0] * 6), 0.0, 0.0, False, False,
                              *tau, finished)
        self.udp.sendto(packet, self.server_addr)


def summary_line(state):
    f = state["O_F_ext_hat_K"]
    return {"time_s": state["message_id"] / 1000.0, "robot_mode": ROBOT_MODES[state["robot_mode"]],
            "flange": [round(v, 4) for v in state["O_T_EE"][12:15]],
            "O_F_ext_hat_K": [round(v, 3) for v in f],
            "K_F_ext_hat_K": [round(v, 3) for v in state["K_F_ext_hat_K"]],
            "tau_ext_hat_filtered": [round(v, 3) for v in state["tau_ext_hat_filtered"]]}


def control(port, method, path, body=None):
    """(HTTP status, JSON reply) from push_server's control port."""
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request("http://127.0.0.1:%d%s" % (port, path), data=data, method=method,
                                 headers={"content-type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=5) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read() or b"{}")


def add_teacher(args, state):
    """POST a malformed teacher (expect 400) and the real one; returns (ok, info)."""
    x, y, z = state["O_T_EE"][12:15]
    line_y = y + args.teacher_beside_m
    bad_code, bad = control(args.control_port, "POST", "/push", {"teacher": {"path_m": [[x, line_y, z]]}})
    bad_ok = bad_code == 400 and "path_m" in bad.get("error", "")
    print(json.dumps({"malformed_teacher": bad_code, "error": bad.get("error")}))
    teacher = {"path_m": [[x - 0.3, line_y, z], [x + 0.3, line_y, z]], "clock": "motion", "t_s": 0.0}
    code, reply = control(args.control_port, "POST", "/push", {"teacher": teacher})
    print(json.dumps({"teacher_added": code, "id": reply.get("id")}))
    return bad_ok and code == 200, {"id": reply.get("id"), "line_y": line_y, "line_z": z}


def check_teacher(teacher, seen, listed, args):
    """The teacher's pull as the client reads it: O_F_ext_hat_K away from the path, the flange
    toward it."""
    def distance(flange):
        return math.hypot(flange[1] - teacher["line_y"], flange[2] - teacher["line_z"])

    def at(t):
        return min(seen, key=lambda s: abs(s[0] - t))

    d0, d1 = distance(seen[0][2]), distance(seen[-1][2])
    # The floating arm on a 30 N/m, 1 N*s/m spring is underdamped: it overshoots the path
    # (about 4 cm after 1 s from 5 cm off), so the test is its closest approach.
    closest = min(seen, key=lambda s: distance(s[2]))
    d_min = distance(closest[2])
    early = [s for s in seen if s[0] <= 0.3]
    # Early on (before the floating arm can reach the path) the pull is +y, so the robot's
    # reaction O_F_ext_hat_K[1] is negative, and the off-axis components are small.
    fy_min = min(s[1][1] for s in early)
    wrong_way = sum(1 for s in early if s[1][1] > 1e-6)
    off_axis = max(max(abs(s[1][0]), abs(s[1][2])) for s in early)
    active = bool(listed) and teacher["id"] in (listed.get("active_pushes") or [])
    status = next((t for t in (listed or {}).get("teachers", []) if t.get("id") == teacher["id"]), None)
    dy = closest[2][1] - seen[0][2][1]
    info = {"teacher": teacher["id"], "distance_m": {"start": round(d0, 4), "closest": round(d_min, 4),
                                                      "closest_at_s": round(closest[0], 3), "end": round(d1, 4)},
            "flange_dy_to_closest_m": round(dy, 4),
            "O_F_ext_hat_K_y": {("%.2f s" % t): round(at(t)[1][1], 3) for t in (0.0, 0.05, 0.1, 0.2, 0.3)},
            "min_O_F_ext_hat_K_y": round(fy_min, 3), "wrong_way_states": wrong_way,
            "max_off_axis_n": round(off_axis, 3), "status_active": active, "status": status}
    good = (fy_min < -0.5 and wrong_way == 0 and active and d_min < 0.5 * d0
            and dy > args.teacher_beside_m / 2)
    info["ok"] = good
    print(json.dumps(info))
    return good


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=1337)
    ap.add_argument("--torque", type=float, default=0.0, help="seconds of zero-torque control")
    ap.add_argument("--motions", type=int, default=1, help="torque motions in a row (stops at a reflex)")
    ap.add_argument("--every", type=int, default=100)
    ap.add_argument("--collision-behavior", type=float, default=None, metavar="F_UPPER",
                    help="send SetCollisionBehavior: upper force thresholds F_UPPER N, torques 3*F_UPPER Nm")
    ap.add_argument("--expect-reflex", default=None)
    ap.add_argument("--expect-push-n", type=float, default=None)
    ap.add_argument("--recover", action="store_true")
    ap.add_argument("--control-port", type=int, default=None, help="push_server's --control-port")
    ap.add_argument("--teacher-beside-m", type=float, default=None, metavar="D",
                    help="add a teacher D m beside the flange (+y) and check its pull (motion 1)")
    args = ap.parse_args()
    if args.teacher_beside_m is not None and (args.control_port is None or args.torque <= 0):
        ap.error("--teacher-beside-m needs --control-port and --torque")

    probe = Probe(args.host, args.port)
    first = probe.state()
    print(json.dumps({"connected": True, "server_version": probe.version, **summary_line(first)}))
    ok = True
    reflexed = False
    if args.collision_behavior is not None:
        f = args.collision_behavior
        payload = struct.pack("<28d24d", *([3 * f] * 28), *([f] * 24))
        status = probe.command(K_SET_COLLISION, payload)[0]
        print(json.dumps({"set_collision_behavior": status}))
    teacher = None
    if args.teacher_beside_m is not None:
        added, teacher = add_teacher(args, first)
        ok &= added
    for motion in range(args.motions if args.torque > 0 else 0):
        if motion:
            time.sleep(0.05)
        move = probe.send(K_MOVE, struct.pack("<II6d", 2, 4, 0, 0, 0, 0, 0, 0))
        started = probe.wait_for(move)[0]
        if started != 1:
            print(json.dumps({"motion": motion + 1, "move": MOVE_STATUS[started]}))
            ok = False
            break
        start = None
        peak = 0.0
        terminal = None
        n = 0
        last = None
        t_end = None
        seen = []  # teacher check: (motion time, O_F_ext_hat_K, flange) per state
        listed = None
        state = probe.latest_state()
        deadline = time.monotonic() + 2.0
        while state["robot_mode"] != 2 and time.monotonic() < deadline:
            state = probe.state()  # like libfranka: wait until the robot reports the motion
        while True:
            last = state
            if start is None:
                start = state
                t_end = state["message_id"] / 1000.0 + args.torque
            peak = max(peak, math.sqrt(sum(v * v for v in state["O_F_ext_hat_K"][:3])))
            if teacher and motion == 0:
                t_m = state["message_id"] / 1000.0 - (t_end - args.torque)
                seen.append((t_m, state["O_F_ext_hat_K"][:3], state["O_T_EE"][12:15]))
                if listed is None and t_m >= min(0.3, args.torque / 2):
                    listed = control(args.control_port, "GET", "/status")[1]
            n += 1
            if args.every and n % args.every == 0:
                print(json.dumps(summary_line(state)))
            if state["robot_mode"] != 2:
                break  # the motion ended on the robot side (reflex)
            finished = state["message_id"] / 1000.0 >= t_end
            probe.send_torques(state["message_id"], [0.0] * 7, finished)
            if finished:
                break
            state = probe.state()
        resp = None
        deadline = time.monotonic() + 5.0
        while terminal is None and time.monotonic() < deadline:
            for k, (command, rid, payload) in enumerate(probe.responses):
                if rid == move:
                    terminal = MOVE_STATUS[payload[0]]
            if terminal is None:
                resp = probe.read_response(0.2)
                if resp is not None:
                    probe.responses.append(resp)
        try:
            last = probe.latest_state()
        except socket.timeout:
            pass
        moved = [round(b - a, 4) for a, b in zip(start["O_T_EE"][12:15], last["O_T_EE"][12:15])]
        result = {"motion": motion + 1, "move": terminal, "cycles": n, "flange_moved_m": moved,
                  "peak_force_n": round(peak, 3), "robot_mode": ROBOT_MODES[last["robot_mode"]],
                  "errors": error_names(last["errors"]), "reflex_reason": error_names(last["reflex_reason"])}
        print(json.dumps(result))
        if teacher and motion == 0:
            ok &= check_teacher(teacher, seen, listed, args)
        if terminal == "kReflexAborted":
            ok &= bool(args.expect_reflex) and args.expect_reflex in result["reflex_reason"]
            reflexed = True
            break
        if terminal != "kSuccess":
            ok = False
        if args.expect_push_n is not None:
            ok &= peak >= args.expect_push_n
    if args.expect_reflex and not reflexed:
        ok = False
    if args.recover:
        status = probe.command(K_RECOVERY, b"")[0]
        state = probe.latest_state()
        print(json.dumps({"automatic_error_recovery": status, "robot_mode": ROBOT_MODES[state["robot_mode"]],
                          "errors": error_names(state["errors"])}))
        ok &= status == 0 and state["robot_mode"] == 1
    print("probe: %s" % ("ok" if ok else "FAILED"))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
