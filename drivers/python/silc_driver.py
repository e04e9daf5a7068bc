#!/usr/bin/env python3
"""An example silc robot-bridge driver (protocol version 2), standard library only.

It connects to `silc teach --robot bridge:ADDR` (or `silc serve --robot
bridge:ADDR`), introduces a robot, and for every trial streams the robot's
state and applies the references it gets back. docs/bridge.md is the
protocol's reference.

To drive your robot, replace the `Robot` class: `start` moves to the start
pose, `state` reads the robot, `command` sends one reference, `hold` stops it.
Everything else (framing, sequence numbers, the watchdog) can stay.

The `Robot` here is a simulation, so the driver can be tried without
hardware: a point along the path under the target impedance
m·ë + c·v·ė + k·e = −f, against a compliant bump that rises from the nominal
path to its height at the path's middle and falls back at its end.
"""

import argparse
import math
import os
import socket
import struct
import sys
import time

MAGIC = b"SB"
VERSION = 2
HELLO, WELCOME, TRIAL_START, READY, STATE, REFERENCE, TRIAL_END, HEARTBEAT, ERROR = range(1, 10)
# State flags.
END, HOLDING, FAULT, TARGET = 1, 2, 4, 8
# Reference flags.
HOLD = 1
# Error codes.
MALFORMED, OUT_OF_ORDER, OVERSIZED, NON_FINITE, BAD_VERSION, WATCHDOG, ROBOT_FAULT, REFUSED = range(1, 9)
MAX_PAYLOAD = 65536
EXTRAPOLATE_TICKS = 5  # periods a missed reference is carried on at its rate

STATE_FORMAT = "<II" + "d" * 11  # seq, flags, t, s, speed, position[2], velocity[2], force[2], target[2]
REFERENCE_FORMAT = "<II" + "d" * 5  # seq, flags, offsets[2], point[3]


class ProtocolError(Exception):
    pass


class Link:
    """Frames over a TCP socket: an 8-byte header ("SB", version, kind, u32 length), then the payload."""

    def __init__(self, sock):
        self.sock = sock
        self.buf = b""

    def send(self, kind, payload=b""):
        self.sock.sendall(MAGIC + bytes([VERSION, kind]) + struct.pack("<I", len(payload)) + payload)

    def recv(self, timeout):
        """The next (kind, payload), or None when nothing came within `timeout` seconds."""
        deadline = time.monotonic() + timeout
        while True:
            if len(self.buf) >= 8:
                if self.buf[:2] != MAGIC:
                    raise ProtocolError("bad magic bytes")
                if self.buf[2] != VERSION:
                    raise ProtocolError("protocol version %d" % self.buf[2])
                (length,) = struct.unpack_from("<I", self.buf, 4)
                if length > MAX_PAYLOAD:
                    raise ProtocolError("oversized frame")
                if len(self.buf) >= 8 + length:
                    kind, payload = self.buf[3], self.buf[8 : 8 + length]
                    self.buf = self.buf[8 + length :]
                    return kind, payload
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            self.sock.settimeout(left)
            try:
                chunk = self.sock.recv(65536)
            except socket.timeout:
                return None
            if not chunk:
                raise ConnectionError("the server closed the link")
            self.buf += chunk

    def error(self, code, message):
        data = message.encode()[:1024]
        self.send(ERROR, struct.pack("<HH", code, len(data)) + data)


class Robot:
    """Replace with your robot. This one is simulated (see the module's doc)."""

    name = "python-example"
    axes = 1
    rate_hz = 500.0
    max_force_n = 40.0
    max_speed_m_s = 0.5
    workspace_min_m = (-2.0, -2.0, 0.0)
    workspace_max_m = (2.0, 2.0, 0.0)

    def __init__(self, bump_height_m, bump_stiffness_n_m, speed_m_s):
        self.bump = bump_height_m
        self.ke = bump_stiffness_n_m
        self.default_speed = speed_m_s
        self.m, self.c, self.k = 1.0, 6.0, 9.0  # the target impedance, until a trial says

    def start(self, points, speed_m_s, start_offset_m, impedance):
        """Move to the start pose: offset `start_offset_m` at the path's first point; realise `impedance` (m, c, k)."""
        self.m, self.c, self.k = impedance
        self.length = sum(math.dist(a, b) for a, b in zip(points, points[1:]))
        self.speed = speed_m_s if speed_m_s > 0 else self.default_speed
        self.t, self.s = 0.0, 0.0
        # The reference, its rate, and the error e = x − xr with its rate.
        self.reference, self.reference_rate = start_offset_m, 0.0
        self.e, self.e_rate = 0.0, 0.0
        self.held = False

    def position(self):
        return self.reference + self.e

    def force(self):
        """What the bump pushes back with (positive when pressed into)."""
        rest = self.bump * math.sin(math.pi * self.s / self.length)
        return self.ke * (self.position() - rest)

    def state(self):
        """(t, s, speed, offset, offset rate, force, at_end) now."""
        at_end = self.s >= self.length
        speed = 0.0 if self.held else self.speed
        return self.t, self.s, speed, self.position(), self.reference_rate + self.e_rate, self.force(), at_end

    def command(self, reference):
        """Apply one reference and let one control period pass."""
        dt = 1.0 / self.rate_hz
        if self.held:
            reference = self.reference
        # An impedance controller with the reference's rate and acceleration
        # fed forward (the paper's eq. 8) leaves the error the closed loop
        # m·ë + c·v·ė + k·e = −f.
        f = self.force()
        a = self.k / self.m
        b = self.c * max(self.speed, 0.05) / self.m
        # The trapezoidal rule, -f held over the step.
        r0 = self.e + 0.5 * dt * self.e_rate
        r1 = self.e_rate + 0.5 * dt * (-a * self.e - b * self.e_rate) - dt * f / self.m
        det = 1.0 + 0.5 * dt * b + 0.25 * dt * dt * a
        self.e = (r0 * (1.0 + 0.5 * dt * b) + 0.5 * dt * r1) / det
        self.e_rate = (r1 - 0.5 * dt * a * r0) / det
        self.reference_rate = (reference - self.reference) / dt
        self.reference = reference
        if not self.held:
            self.s = min(self.s + self.speed * dt, self.length)
        self.t += dt

    def hold(self):
        self.held = True


def connect(address, within_s=10.0):
    """A link to the server at HOST:PORT, retried while it starts."""
    host, port = address.rsplit(":", 1)
    deadline = time.monotonic() + within_s
    while True:
        try:
            sock = socket.create_connection((host, int(port)))
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.05)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return Link(sock)


def run(args):
    robot = Robot(args.bump_height, args.bump_stiffness, args.speed)
    link = connect(args.connect)
    name = robot.name.encode()
    key = (args.key or "").encode()
    link.send(
        HELLO,
        struct.pack("<BBH", robot.axes, robot.axes + 1, len(name))
        + struct.pack("<3d", robot.rate_hz, robot.max_force_n, robot.max_speed_m_s)
        + struct.pack("<3d", *robot.workspace_min_m)
        + struct.pack("<3d", *robot.workspace_max_m)
        + name
        + struct.pack("<H", len(key))
        + key,
    )
    frame = link.recv(5)
    if frame is not None and frame[0] == ERROR:
        code, length = struct.unpack_from("<HH", frame[1])
        sys.exit("refused by the server (%d): %s" % (code, frame[1][4 : 4 + length].decode(errors="replace")))
    if frame is None or frame[0] != WELCOME:
        sys.exit("no welcome from the server")
    hold_after_us, _link_timeout_us, heartbeat_us = struct.unpack("<III", frame[1])
    hold_ticks = max(1, math.ceil(hold_after_us * 1e-6 * robot.rate_hz))
    trials, beat = 0, 0
    while args.trials is None or trials < args.trials:
        try:
            frame = link.recv(heartbeat_us * 1e-6)
        except ConnectionError:
            break
        if frame is None:
            beat += 1
            link.send(HEARTBEAT, struct.pack("<I", beat))
            continue
        kind, payload = frame
        if kind == TRIAL_START:
            trial, axes, dims, n = struct.unpack_from("<IBBH", payload)
            speed, start0, _start1 = struct.unpack_from("<3d", payload, 8)
            impedance = struct.unpack_from("<3d", payload, 32)
            flat = struct.unpack_from("<%dd" % (n * dims), payload, 56)
            points = [flat[i * dims : i * dims + 2] for i in range(n)]
            robot.start(points, speed, start0, impedance)
            link.send(READY, struct.pack("<I", trial))
            run_trial(robot, link, hold_ticks, args.lockstep)
            trials += 1
        elif kind in (HEARTBEAT, TRIAL_END):
            pass
        elif kind == ERROR:
            code, length = struct.unpack_from("<HH", payload)
            sys.exit("server error %d: %s" % (code, payload[4 : 4 + length].decode(errors="replace")))
        else:
            link.error(OUT_OF_ORDER, "unexpected frame kind %d outside a trial" % kind)
            sys.exit("protocol error")
    print("trials %d" % trials, file=sys.stderr)


def run_trial(robot, link, hold_ticks, lockstep):
    period = 1.0 / robot.rate_hz
    seq, unanswered, holding, reference = 0, 0, False, robot.reference
    # The last reference received and its change per period: a missed one
    # is carried on at that rate for a few periods (as FCI does), so the
    # robot neither stops dead nor jumps when the next one comes.
    received, step = reference, 0.0
    next_tick = time.monotonic()
    while True:
        t, s, speed, x, v, f, at_end = robot.state()
        seq += 1
        flags = (END if at_end else 0) | (HOLDING if holding else 0)
        link.send(STATE, struct.pack(STATE_FORMAT, seq, flags, t, s, speed, x, 0.0, v, 0.0, f, 0.0, 0.0, 0.0))
        answered = False
        wait_until = time.monotonic() + 1.0 if lockstep else next_tick + period
        while not answered:
            frame = link.recv(max(0.0, wait_until - time.monotonic()))
            if frame is None:
                break
            kind, payload = frame
            if kind == REFERENCE:
                r_seq, r_flags, off0, _off1, _px, _py, _pz = struct.unpack(REFERENCE_FORMAT, payload)
                if not all(math.isfinite(val) for val in (off0, _px, _py, _pz)):
                    link.error(NON_FINITE, "non-finite reference")
                    robot.hold()
                    sys.exit("non-finite reference")
                if r_flags & HOLD:
                    # HOLD is honoured whatever its seq: stop where it is.
                    holding = True
                    robot.hold()
                    answered = answered or r_seq == seq
                elif r_seq == seq:
                    answered = True
                    if not holding:
                        step = (off0 - received) / (unanswered + 1)
                        received = reference = off0
            elif kind == TRIAL_END:
                robot.hold()
                return
        unanswered = 0 if answered else unanswered + 1
        if unanswered and not holding and unanswered <= EXTRAPOLATE_TICKS:
            reference += step
        if unanswered >= hold_ticks and not holding:
            holding = True  # the watchdog: no reference for `hold_after`
            robot.hold()
        robot.command(reference)
        if at_end and answered:
            while True:
                frame = link.recv(1.0)
                if frame is None or frame[0] == TRIAL_END:
                    return
        if not lockstep:
            next_tick += period
            pause = next_tick - time.monotonic()
            if pause > 0:
                time.sleep(pause)
            else:
                next_tick = time.monotonic()


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--connect", required=True, help="the server's bridge address, HOST:PORT")
    p.add_argument("--trials", type=int, help="exit after this many trials")
    p.add_argument("--lockstep", action="store_true", help="tick as soon as each reference arrives (simulation)")
    p.add_argument("--key", default=os.environ.get("SILC_TOKEN"), help="the server's token, when it has one (default: $SILC_TOKEN)")
    p.add_argument("--speed", type=float, default=0.2, help="speed along the path when the server leaves it to the robot (m/s)")
    p.add_argument("--bump-height", type=float, default=0.03, help="the simulated bump's height off the nominal path (m)")
    p.add_argument("--bump-stiffness", type=float, default=20.0, help="the simulated bump's stiffness (N/m)")
    run(p.parse_args())


if __name__ == "__main__":
    main()
