#!/usr/bin/env python3
"""A silc robot-bridge driver (protocol version 2) whose robot is a MuJoCo model.

A physics twin for drivers: the same bridge a real robot's driver speaks
(docs/bridge.md), with the robot, the surface it presses on and the force
sensor simulated by MuJoCo instead of a vendor SDK.

Two models (`--model`):

- `planar`: the end effector alone, a point mass on two sliders in the path's
  x-y plane (the world's), pressing on a surface placed along the path. Its
  mass is set to the target mass `m` of each trial.
- `panda`: the 7-joint Franka Emika Panda (the URDF of `example-robot-data`,
  its links' inertias, primitive shapes instead of meshes, no fingers), with
  joint damping (1 N·m·s/rad) and rotor armature, torque-controlled with
  gravity and Coriolis compensation from MuJoCo's `qfrc_bias`, its tool
  pointing down. The path's plane is mounted as the vertical plane y = 0 of
  the Panda's base: path x is base x, path y is base −z, so the path's normal
  (the tangent turned 90° left) points down into a table; `--task-origin` is
  where the path frame's origin sits in the base frame (default: the preset
  surface-realistic's path, x 0.5–0.9 m, lies 0.3 m above the base, base x
  0.3–0.7 m). The workspace it declares is in path coordinates.

The surface (`--surface`) is a plate on a spring mount (100 N/m, 4 N·s/m by
default), its face along the path's chord, tilted so that its rest offset
rises from −2 mm to +2 mm over a 0.4 m path; the tool is a 1 cm ball touching
it through a MuJoCo soft contact, frictionless by default (a ball-roller tool;
MuJoCo's sliding friction makes this light plate chatter).

Control, in the path frame (tangent, normal, out of the plane), 500 Hz, two
1 ms MuJoCo steps per period:

- along the normal the target impedance of TRIAL_START,
  m·ë + v·c·ė + k·e = −f, e = x − x_ref, v the speed along the path (at least
  0.05 m/s), realised as admittance control: e_des integrated from the
  measured force (trapezoidal rule), the robot tracking x_ref + e_des with a
  stiff inner loop (ω = 60 rad/s) with the measured contact force cancelled.
  The server's reference passes a 5 ms low-pass first (a robot's interpolator):
  without it the learner's reference, which moves by λ·(f − fd) within a tick,
  and the contact closed a loop at the tick rate;
- along the tangent s tracks the planned speed (ramped at 1 m/s², stopping at
  the path's end), a PD of ω = 30 rad/s; out of the plane it holds 0.
- The Panda turns that task acceleration into torques by operational-space
  control: the Jacobian's pseudo-inverse, the joint-space mass matrix, the
  bias forces, the orientation held, a posture task in the null space.

The force it reports is the contact force MuJoCo computes (`mj_contactForce`)
between the tool and the surface, along the path's normal, positive when the
robot presses into the surface. A state that is not finite is never sent: the
robot holds and reports FAULT (with HOLDING) and its last finite state;
`--inject-nan-force TRIAL:TICK` sends one NaN force anyway, to test the
server's refusal. Before READY the robot moves to the start pose in simulated
time (lifting off the surface first), in real time unless `--lockstep`.

    python3 drivers/python/mujoco_driver.py --model panda --connect 127.0.0.1:7700 --lockstep

Needs `mujoco` and `numpy` (scripts/test-mujoco.sh makes a venv with them).
"""

import argparse
import math
import os
import struct
import sys
import time
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

sys.dont_write_bytecode = True  # no __pycache__ beside the example driver in the checkout
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import silc_driver  # noqa: E402  the example driver: its framing and its link
from silc_driver import (  # noqa: E402  the framing helpers of the example driver
    END,
    ERROR,
    FAULT,
    HEARTBEAT,
    HELLO,
    HOLD,
    HOLDING,
    NON_FINITE,
    OUT_OF_ORDER,
    READY,
    REFERENCE,
    REFERENCE_FORMAT,
    REFUSED,
    STATE,
    STATE_FORMAT,
    TRIAL_END,
    TRIAL_START,
    WELCOME,
    ProtocolError,
)

V_MIN = 0.05  # the speed below which the damping v·c uses this (docs/bridge.md)


class Path:
    """The nominal polyline in path coordinates: the point, tangent and normal at s, and projection."""

    def __init__(self, points):
        self.p = np.asarray(points, dtype=float)
        d = np.diff(self.p, axis=0)
        self.seg_len = np.linalg.norm(d, axis=1)
        keep = self.seg_len > 1e-12
        if not keep.any():
            raise ValueError("a path of zero length")
        self.p = np.vstack([self.p[0], self.p[1:][keep]])
        d = np.diff(self.p, axis=0)
        self.seg_len = np.linalg.norm(d, axis=1)
        self.tan = d / self.seg_len[:, None]
        self.cum = np.concatenate([[0.0], np.cumsum(self.seg_len)])
        self.length = float(self.cum[-1])

    def _seg(self, s):
        return int(np.clip(np.searchsorted(self.cum, s, side="right") - 1, 0, len(self.seg_len) - 1))

    def tangent(self, s):
        """The unit tangent at s, blended within a quarter segment of an interior vertex."""
        s = min(max(s, 0.0), self.length)
        i = self._seg(s)
        t = self.tan[i].copy()
        for j, sv in ((i, self.cum[i]), (i + 1, self.cum[i + 1])):
            if 0 < j < len(self.seg_len):  # an interior vertex j between segments j-1 and j
                zone = 0.25 * min(self.seg_len[j - 1], self.seg_len[j])
                dist = abs(s - sv)
                if dist < zone:
                    w = 0.5 * (1.0 - dist / zone)  # 0.5 at the vertex, 0 at the zone's edge
                    other = self.tan[j - 1] if s >= sv else self.tan[j]
                    t = (1.0 - w) * t + w * other
        return t / np.linalg.norm(t)

    def frame(self, s):
        """(point, tangent, normal) at s, clamped to [0, L]; the normal is the tangent turned 90° left."""
        sc = min(max(s, 0.0), self.length)
        i = self._seg(sc)
        point = self.p[i] + self.tan[i] * (sc - self.cum[i])
        t = self.tangent(sc)
        return point, t, np.array([-t[1], t[0]])

    def project(self, q):
        """(s, offset) of a point q: s of the nearest point of the polyline (beyond the ends along the end
        segments' lines), the offset along the normal there."""
        best = None
        last = len(self.seg_len) - 1
        for i in range(len(self.seg_len)):
            u = float(np.dot(q - self.p[i], self.tan[i]))
            lo = -math.inf if i == 0 else 0.0
            hi = math.inf if i == last else self.seg_len[i]
            u = min(max(u, lo), hi)
            dist = float(np.linalg.norm(q - (self.p[i] + self.tan[i] * u)))
            if best is None or dist < best[0]:
                best = (dist, self.cum[i] + u)
        s = best[1]
        point, t, n = self.frame(s)
        # Beyond an end, the point on the end segment's line.
        if s < 0:
            point = self.p[0] + self.tan[0] * s
        elif s > self.length:
            point = self.p[-1] + self.tan[-1] * (s - self.length)
        return s, float(np.dot(q - point, n))


class Twin:
    """What both models share: the simulation, the path-frame controller, the force sensor."""

    rate_hz = 500.0
    substeps = 2  # MuJoCo steps of 1 ms per control period
    max_force_n = 40.0
    max_speed_m_s = 0.5
    accel_m_s2 = 1.0  # how fast the tangential speed ramps up and down
    kt, dt_gain = 900.0, 60.0  # tangential / out-of-plane PD (ω = 30 rad/s, critically damped)
    kn_in, dn_in = 3600.0, 120.0  # the inner position loop along the normal (ω = 60 rad/s)
    ref_filter_s = 0.005  # the reference filter's time constant

    def __init__(self, args):
        self.args = args
        self.surface = args.surface if isinstance(args.surface, tuple) else parse_surface(args.surface)
        self.dt = 1.0 / self.rate_hz
        self.m, self.c, self.k = 1.0, 6.0, 9.0
        self.path = None
        self.holding = False
        self.fault = None
        self.nan_at = None  # fault injection: the tick at which a NaN force is reported
        self.stall_at = None  # fault injection: (tick, ms) the driver stops for

    # --- frames: the path (task) frame is 3-D: x, y the path's plane, z out of it -----------------
    def to_world(self, p_task):
        return self.origin + self.R @ p_task

    def to_task(self, p_world):
        return self.R.T @ (p_world - self.origin)

    def add_surface(self, spec, path):
        """The surface: a plate on a spring mount (stiffness ke, damping be along its normal), its face along
        the path's chord at the surface's rest offset (plus the tip's radius), tilted by the surface's tilt:
        the rest offset at s is offset + tan(tilt)·s. The contact itself is stiff; the mount is the
        compliance, as with a plate on a force-controlled test bench or a foam pad."""
        offset, tilt, ke, be, friction = self.surface
        p0, t0 = path.p[0], path.p[-1] - path.p[0]
        t0 = t0 / np.linalg.norm(t0)
        n0 = np.array([-t0[1], t0[0]])
        d = t0 + math.tan(tilt) * n0
        d = d / np.linalg.norm(d)
        nn = np.array([-d[1], d[0]])  # the face's normal, pointing into the surface (+n side)
        half = np.array([path.length / 2 + 0.3, 0.01, 0.15])
        face0 = p0 + (offset + self.tip_radius / max(float(np.dot(nn, n0)), 1e-6)) * n0
        centre2 = face0 + d * (path.length / 2) + nn * half[1]
        centre = self.to_world(np.array([centre2[0], centre2[1], 0.0]))
        # The plate's axes: x along d, y along nn (into the surface), z out of the path's plane.
        axes = np.column_stack(
            [self.R @ np.array([d[0], d[1], 0.0]), self.R @ np.array([nn[0], nn[1], 0.0]), self.R @ np.array([0.0, 0.0, 1.0])]
        )
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, axes.flatten())
        body = spec.worldbody.add_body(name="surface", pos=centre, quat=quat, gravcomp=1)
        body.add_joint(
            name="mount", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0], stiffness=ke, damping=be, range=[-0.5, 0.5], limited=1
        )
        body.add_geom(
            name="surface",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=half,
            mass=0.05,
            solref=[0.02, 1.0],  # a soft contact (a rubber tip); the mount is the main compliance
            friction=[friction, 0.005, 0.0001],
            priority=1,
            condim=3 if friction > 0 else 1,  # frictionless by default: a ball-roller tool
            rgba=[0.6, 0.5, 0.4, 1],
        )

    def contact_force(self):
        """The force the tool presses into the surface with, along the path's normal (N, ≥ 0 when pressing)."""
        f6 = np.zeros(6)
        total = np.zeros(3)
        for i in range(self.data.ncon):
            con = self.data.contact[i]
            g1, g2 = con.geom[0], con.geom[1]
            if {g1, g2} != {self.tip_geom, self.surface_geom}:
                continue
            mujoco.mj_contactForce(self.model, self.data, i, f6)
            frame = con.frame.reshape(3, 3)  # rows: the normal (geom1 → geom2), then two tangents
            on_geom2 = frame.T @ f6[:3]
            total += on_geom2 if g2 == self.surface_geom else -on_geom2
        return total  # in the world frame, on the surface

    # --- a trial ------------------------------------------------------------------------------------
    def start(self, points, speed, start_offset, impedance, idle):
        """Move to the start pose (path(0) + start_offset along the normal) and realise `impedance`."""
        self.m, self.c, self.k = impedance
        path = Path(points)
        if self.path is None or not np.array_equal(path.p, self.path.p):
            self.path = path
            self.build_model()
        self.speed = speed if speed > 0 else self.args.speed
        self.t, self.s_cmd, self.v_cmd = 0.0, 0.0, 0.0
        self.holding, self.fault = False, None
        self.trial_setup()
        # Move there: out of contact first (back off to 3 cm short of both offsets), then to the start pose.
        self.measure()
        s, off = self.st_s, self.st_off
        p_now = self.task_pos()
        start = self.path_point(0.0, start_offset)
        if self.touching() or abs(s) > 1e-3 or abs(off - start_offset) > 1e-3:
            _, _, n = self.path.frame(max(min(s, self.path.length), 0.0))
            clear = min(off, start_offset) - 0.03
            lifted = p_now.copy()
            lifted[:2] += (clear - off) * n
            via = self.path_point(0.0, clear)
            for a, b in ((p_now, lifted), (lifted, via), (via, start)):
                self.move(a, b, idle)
        self.move(start, start, idle, duration=0.3)  # settle
        self.ref = self.ref_f = start_offset
        self.ref_rate = 0.0
        self.hold_point = None
        self.t = 0.0
        self.measure()
        # The impedance's state: where the robot is against the reference, at rest.
        self.e_des, self.ed_des, self.ed_acc = self.st_off - start_offset, 0.0, 0.0

    def path_point(self, s, offset):
        point, _, n = self.path.frame(s)
        p = point + offset * n
        return np.array([p[0], p[1], 0.0])

    def move(self, a, b, idle, duration=None):
        """A minimum-jerk move in the path frame from a to b (3-D task points), in simulated time; in real
        time unless lockstep. The normal axis stays under the target impedance."""
        dist = float(np.linalg.norm(b - a))
        T = duration if duration is not None else max(0.4, 1.875 * dist / 0.15)
        n = max(1, int(round(T / self.dt)))
        wall = time.monotonic()
        for i in range(1, n + 1):
            tau = i / n
            sh = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
            sd = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
            sdd = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2
            self.measure()
            self.control_free(a + (b - a) * sh, (b - a) * sd, (b - a) * sdd)
            self.step()
            if not self.args.lockstep:
                idle()
                pause = wall + i * self.dt - time.monotonic()
                if pause > 0:
                    time.sleep(pause)
            elif i % 50 == 0:
                idle()

    def measure(self):
        """Read the robot: forward kinematics and dynamics, path coordinates, the contact force."""
        mujoco.mj_forward(self.model, self.data)
        p = self.task_pos()
        v = self.task_vel()
        s, off = self.path.project(p[:2])
        _, t, n = self.path.frame(s)
        self.st_p, self.st_v = p, v
        self.st_s, self.st_off = s, off
        self.st_t, self.st_n = t, n
        self.st_ds = float(np.dot(v[:2], t))
        self.st_doff = float(np.dot(v[:2], n))
        fw = self.contact_force()
        ft = self.R.T @ fw
        self.st_f = float(np.dot(ft[:2], n))
        self.st_fvec_task = ft

    def touching(self):
        return self.st_f > 1e-6

    def state(self):
        """(t, s, speed, offset, offset rate, force, at_end) now."""
        at_end = self.s_cmd >= self.path.length and (self.st_s >= self.path.length - 1e-3 or self.t_at_end > 0.5)
        speed = self.st_ds
        f = self.st_f
        if self.nan_at is not None and self.tick == self.nan_at:
            f = float("nan")  # the injected fault
        return self.t, self.st_s, speed, self.st_off, self.st_doff, f, at_end

    def command(self, ref):
        """Apply one reference offset for the coming control period and let the period pass."""
        dt = self.dt
        if self.holding:
            ref = self.ref
        # The robot's reference filter (a first-order low-pass, as a robot's interpolator smooths an external
        # reference): the learner moves its reference by λ·(f − fd) within a tick, so a robot that answered a
        # reference step at once with force would close a loop at the tick rate (docs/src/method.md: λ·ke < 2τ/dt + 1).
        alpha = dt / (self.ref_filter_s + dt)
        filtered = self.ref_f + alpha * (ref - self.ref_f) if self.tick > 0 else ref
        self.ref_rate = 0.0 if self.holding or self.tick == 0 else (filtered - self.ref_f) / dt
        self.ref, self.ref_f = ref, filtered
        self.admittance_step()
        # The tangential command: s at the planned speed, ramped up, and down to a stop at L.
        L = self.path.length
        a_cmd = 0.0
        if self.holding:
            v_new = 0.0
        else:
            v_stop = math.sqrt(max(0.0, 2.0 * self.accel_m_s2 * (L - self.s_cmd)))
            v_new = min(self.speed, self.v_cmd + self.accel_m_s2 * dt, v_stop)
            a_cmd = (v_new - self.v_cmd) / dt
        if not self.holding:
            self.s_cmd = min(L, self.s_cmd + 0.5 * (self.v_cmd + v_new) * dt)
        self.v_cmd = v_new
        if self.s_cmd >= L:
            self.t_at_end += dt
        self.control_trial(a_cmd)
        self.step()
        self.t += dt
        self.tick += 1
        self.measure()

    def control_trial(self, a_cmd):
        """The task acceleration in the path frame, then the robot's own torques."""
        if self.holding and self.hold_point is None:
            self.hold_point = self.st_p.copy()
        p, v = self.st_p, self.st_v
        t, n = self.st_t, self.st_n
        # Along the tangent: s to s_cmd.
        if self.holding:
            e_t = float(np.dot(self.hold_point[:2] - p[:2], t))
            a_t = self.kt * e_t - self.dt_gain * self.st_ds
        else:
            a_t = a_cmd + self.kt * (self.s_cmd - self.st_s) + self.dt_gain * (self.v_cmd - self.st_ds)
        # Along the normal: track x_ref + e_des, where e_des is the target impedance's response to the
        # measured force (admittance control: no differentiated reference, so the learner's reference,
        # which itself reacts to the force, is never amplified at the tick rate).
        x_des = self.ref_f + self.e_des
        xd_des = self.ref_rate + self.ed_des
        a_n = self.ed_acc + self.kn_in * (x_des - self.st_off) + self.dn_in * (xd_des - self.st_doff)
        # Out of the plane: hold z = 0.
        a_z = -self.kt * p[2] - self.dt_gain * v[2]
        a = np.array([a_t * t[0] + a_n * n[0], a_t * t[1] + a_n * n[1], a_z])
        self.apply(a, self.st_f * np.array([n[0], n[1], 0.0]))

    def admittance_step(self):
        """One control period of the target impedance m·ë + c·v·ė + k·e = −f with the measured force held
        over it (the trapezoidal rule, as the example driver's simulated robot): e_des, ė_des at the period's
        end, and ë_des there."""
        dt = self.dt
        f = self.st_f
        a = self.k / self.m
        b = self.c * (V_MIN if self.holding else max(abs(self.st_ds), V_MIN)) / self.m
        e, ed = self.e_des, self.ed_des
        r0 = e + 0.5 * dt * ed
        r1 = ed + 0.5 * dt * (-a * e - b * ed) - dt * f / self.m
        det = 1.0 + 0.5 * dt * b + 0.25 * dt * dt * a
        self.e_des = (r0 * (1.0 + 0.5 * dt * b) + 0.5 * dt * r1) / det
        self.ed_des = (r1 - 0.5 * dt * a * r0) / det
        self.ed_acc = -a * self.e_des - b * self.ed_des - f / self.m

    def control_free(self, p_des, v_des, a_des):
        """Track a task-frame trajectory: PD along the tangent and out of plane, the target impedance along
        the normal (the trajectory's normal coordinate as its reference)."""
        p, v = self.st_p, self.st_v
        n3 = np.array([self.st_n[0], self.st_n[1], 0.0])
        a = a_des + self.kt * (p_des - p) + self.dt_gain * (v_des - v)
        # Replace the normal component by the impedance law.
        e = float(np.dot(p - p_des, n3))
        e_rate = float(np.dot(v - v_des, n3))
        # (critically damped while moving: the damping v·c of a trial needs a speed along the path)
        a_n = float(np.dot(a_des, n3)) + (-2.0 * math.sqrt(self.k * self.m) * e_rate - self.k * e - self.st_f) / self.m
        a = a - np.dot(a, n3) * n3 + a_n * n3
        self.apply(a, self.st_f * n3)

    def hold(self):
        self.holding = True

    def trial_setup(self):
        self.tick = 0
        self.t_at_end = 0.0

    def finite(self):
        return all(
            math.isfinite(x) for x in (self.st_s, self.st_off, self.st_ds, self.st_doff, self.st_f)
        ) and np.all(np.isfinite(self.data.qpos))


def parse_surface(text):
    """OFFSET[,TILT_DEG[,STIFFNESS[,DAMPING[,FRICTION]]]]: the surface's rest offset along the normal at s = 0
    (m; negative: the path starts in it), its tilt along the path (degrees; the rest offset grows by
    tan(tilt) per metre of s), its mount's stiffness (N/m) and damping (N·s/m), the friction."""
    parts = [float(x) for x in text.split(",")]
    if len(parts) > 5 or not all(math.isfinite(x) for x in parts):
        raise argparse.ArgumentTypeError("--surface OFFSET[,TILT_DEG[,STIFFNESS[,DAMPING[,FRICTION]]]]")
    offset, tilt_deg, ke, be, mu = parts + SURFACE_DEFAULT[len(parts):]
    return offset, math.radians(tilt_deg), ke, be, mu


SURFACE_DEFAULT = [-0.002, 0.573, 100.0, 4.0, 0.0]


class Planar(Twin):
    """The end effector alone: a point mass on two sliders in the path's plane (the world's x-y)."""

    name = "mujoco-planar"
    tip_radius = 0.01
    joint_damping = 2.0  # N·s/m on each slider, compensated by the controller

    def __init__(self, args):
        super().__init__(args)
        self.origin = np.zeros(3)
        self.R = np.eye(3)
        self.model = None

    def build_model(self):
        xml = """
<mujoco model="silc-planar">
  <option timestep="%g" integrator="implicitfast" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="ee" pos="%g %g 0">
      <joint name="x" type="slide" axis="1 0 0" damping="%g"/>
      <joint name="y" type="slide" axis="0 1 0" damping="%g"/>
      <geom name="tip" type="sphere" size="%g" mass="1" rgba="0.2 0.4 0.8 1"/>
    </body>
  </worldbody>
</mujoco>""" % (
            self.dt / self.substeps,
            self.path.p[0][0],
            self.path.p[0][1],
            self.joint_damping,
            self.joint_damping,
            self.tip_radius,
        )
        spec = mujoco.MjSpec.from_string(xml)
        self.add_surface(spec, self.path)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.tip_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "tip")
        self.surface_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "surface")
        self.body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "ee")
        # Start a little off the path, against the normal (out of contact).
        _, _, n = self.path.frame(0.0)
        self.data.qpos[:2] = -0.03 * n
        mujoco.mj_forward(self.model, self.data)

    def trial_setup(self):
        super().trial_setup()
        # The body's mass is the target mass: m·ẍ = F − f is the target impedance with F = m·a_des + f.
        self.model.body_mass[self.body] = self.m
        i = self.model.body_inertia[self.body]
        i[:] = 0.4 * self.m * self.tip_radius**2
        mujoco.mj_setConst(self.model, self.data)

    def task_pos(self):
        return np.array([self.data.qpos[0] + self.model.body_pos[self.body][0], self.data.qpos[1] + self.model.body_pos[self.body][1], 0.0])

    def task_vel(self):
        return np.array([self.data.qvel[0], self.data.qvel[1], 0.0])

    def apply(self, a, f_contact):
        """The force on the point mass: m·a with the measured contact force cancelled and the sliders'
        damping compensated."""
        F = self.m * a[:2] + f_contact[:2] + self.joint_damping * self.data.qvel[:2]
        F = np.clip(F, -200.0, 200.0)
        self.data.qfrc_applied[:2] = F

    def step(self):
        for _ in range(self.substeps):
            mujoco.mj_step(self.model, self.data)


def panda_urdf():
    """The Panda's URDF from example-robot-data, without meshes and fingers."""
    candidates = []
    for base in sys.path + [sys.prefix]:
        candidates.append(os.path.join(base, "cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf"))
        candidates.append(os.path.join(base, "lib/python%d.%d/site-packages/cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf" % sys.version_info[:2]))
    for c in candidates:
        if os.path.exists(c):
            return c
    sys.exit("the Panda's URDF was not found: pip install example-robot-data")


class Panda(Twin):
    """The Franka Emika Panda, torque-controlled, its TCP pressing on a table."""

    name = "mujoco-panda"
    tip_radius = 0.01
    q_home = np.array([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4])  # 'ready', tool down
    joint_damping = 1.0  # N·m·s/rad
    armature = 0.1  # kg·m², the rotors' reflected inertia (roughly)
    tau_max = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
    kr, dr = 400.0, 40.0  # orientation PD
    kn, dn = 25.0, 10.0  # null-space posture PD

    def __init__(self, args):
        super().__init__(args)
        self.origin = np.array([float(x) for x in args.task_origin.split(",")])
        # path x → base x, path y → base −z, path z → base y (a rotation: det = +1)
        self.R = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
        self.model = None
        self.q_saved = None

    def build_model(self):
        root = ET.parse(panda_urdf()).getroot()
        for link in list(root.findall("link")):
            if "finger" in link.get("name"):
                root.remove(link)
                continue
            for tag in ("visual", "collision"):
                for e in link.findall(tag):
                    link.remove(e)
        for j in list(root.findall("joint")):
            if "finger" in j.get("name"):
                root.remove(j)
        for t in root.findall("transmission"):
            root.remove(t)
        spec = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
        spec.option.timestep = self.dt / self.substeps
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        bodies = {b.name: b for b in spec.bodies}
        tcp = bodies["panda_hand_tcp"]
        tcp.add_site(name="tcp")
        tcp.add_geom(name="tip", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[self.tip_radius, 0, 0], rgba=[0.2, 0.4, 0.8, 1])
        # Primitive shapes for the links, for the eye only (no collisions, no mass: the URDF gives inertias).
        for name, frm, to, r in (
            ("panda_link1", [0, 0, -0.19], [0, 0, 0], 0.06),
            ("panda_link3", [0, 0, -0.12], [0, 0, 0], 0.06),
            ("panda_link4", [0, 0, 0], [-0.0825, 0.12, 0], 0.06),
            ("panda_link5", [0, 0, -0.22], [0, 0.08, -0.02], 0.05),
            ("panda_link7", [0, 0, 0], [0, 0, 0.1], 0.04),
        ):
            bodies[name].add_geom(
                type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=frm + to, size=[r, 0, 0], contype=0, conaffinity=0, mass=0, group=1
            )
        for j in list(spec.joints):
            if hasattr(j.damping, "__len__"):
                j.damping = [self.joint_damping] + [0.0] * (len(j.damping) - 1)
            else:
                j.damping = self.joint_damping
            j.armature = self.armature
        # The table, a world geom; it touches only the tip (the links have no collision geoms).
        spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2, 2, 0.1], pos=[0, 0, -0.001], contype=0, conaffinity=0)
        self.add_surface(spec, self.path)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.tip_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "tip")
        self.surface_geom = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "surface")
        self.site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "tcp")
        self.nv = self.model.nv
        self.jacp = np.zeros((3, self.nv))
        self.jacr = np.zeros((3, self.nv))
        self.M = np.zeros((self.nv, self.nv))
        self.J_prev = None
        # Start at home, or where the robot was (a new path rebuilds the model, the robot stays).
        self.data.qpos[:7] = self.q_home if self.q_saved is None else self.q_saved
        mujoco.mj_forward(self.model, self.data)
        # The tool points down, as at home.
        self.R_des = self.data.site_xmat[self.site].reshape(3, 3).copy()
        if self.q_saved is None:
            # Begin above the path's start, out of contact: inverse kinematics from home.
            self.ik(self.path_point(0.0, -0.03))

    def ik(self, p_task):
        """Damped least squares to put the TCP at a task point with the tool down."""
        target = self.to_world(p_task)
        for _ in range(200):
            mujoco.mj_kinematics(self.model, self.data)
            mujoco.mj_comPos(self.model, self.data)
            x = self.data.site_xpos[self.site]
            Rm = self.data.site_xmat[self.site].reshape(3, 3)
            err = np.concatenate([target - x, orientation_error(Rm, self.R_des)])
            if np.linalg.norm(err) < 1e-7:
                break
            mujoco.mj_jacSite(self.model, self.data, self.jacp, self.jacr, self.site)
            J = np.vstack([self.jacp, self.jacr])[:, :7]
            dq = J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), err)
            self.data.qpos[:7] = np.clip(self.data.qpos[:7] + dq, self.model.jnt_range[:7, 0], self.model.jnt_range[:7, 1])
        self.data.qvel[:] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def task_pos(self):
        return self.to_task(self.data.site_xpos[self.site])

    def task_vel(self):
        mujoco.mj_jacSite(self.model, self.data, self.jacp, self.jacr, self.site)
        return self.R.T @ (self.jacp[:, :7] @ self.data.qvel[:7])

    def apply(self, a_task, f_contact_task):
        """Operational-space control: the task acceleration a (path frame), the orientation held, the posture
        in the null space; the measured contact force cancelled (it enters the target through a)."""
        m, d = self.model, self.data
        mujoco.mj_jacSite(m, d, self.jacp, self.jacr, self.site)
        J = np.vstack([self.jacp, self.jacr])[:, :7]  # the arm's joints (the surface's mount is the 8th)
        qd = d.qvel[:7]
        Jdot_qd = np.zeros(6) if self.J_prev is None else (J - self.J_prev) / self.dt @ qd
        self.J_prev = J.copy()
        Rm = d.site_xmat[self.site].reshape(3, 3)
        w = J[3:] @ qd
        a_rot = self.kr * orientation_error(Rm, self.R_des) - self.dr * w
        a = np.concatenate([self.R @ a_task, a_rot])
        Jpinv = J.T @ np.linalg.inv(J @ J.T + 1e-8 * np.eye(6))
        null = np.eye(7) - Jpinv @ J
        qdd = Jpinv @ (a - Jdot_qd) + null @ (self.kn * (self.q_home - d.qpos[:7]) - self.dn * qd)
        full_mass_matrix(m, d, self.M)
        # The contact pushes the robot back with −f along the normal: cancel it with +f (the F/T sensor).
        tau = self.M[:7, :7] @ qdd + d.qfrc_bias[:7] - d.qfrc_passive[:7] + J[:3].T @ (self.R @ f_contact_task)
        d.qfrc_applied[:7] = np.clip(tau, -self.tau_max, self.tau_max)

    def step(self):
        for _ in range(self.substeps):
            mujoco.mj_step(self.model, self.data)
        self.q_saved = self.data.qpos[:7].copy()


def full_mass_matrix(m, d, out):
    """The joint-space mass matrix (the signature of mj_fullM changed in MuJoCo 4)."""
    try:
        mujoco.mj_fullM(m, d, out)
    except TypeError:
        mujoco.mj_fullM(m, out, d.qM)


def orientation_error(R, R_des):
    """The rotation vector (small angles) that takes R to R_des, world frame."""
    return 0.5 * (np.cross(R[:, 0], R_des[:, 0]) + np.cross(R[:, 1], R_des[:, 1]) + np.cross(R[:, 2], R_des[:, 2]))


# --- the bridge ------------------------------------------------------------------------------------


def error_text(payload):
    code, length = struct.unpack_from("<HH", payload)
    return code, payload[4 : 4 + length].decode(errors="replace")


def hello(link, robot, args):
    name = robot.name.encode()
    key = (args.key or "").encode()
    wmin, wmax = robot.workspace
    link.send(
        HELLO,
        struct.pack("<BBH", 1, 2, len(name))
        + struct.pack("<3d", robot.rate_hz, robot.max_force_n, robot.max_speed_m_s)
        + struct.pack("<3d", *wmin)
        + struct.pack("<3d", *wmax)
        + name
        + struct.pack("<H", len(key))
        + key,
    )
    frame = link.recv(5)
    if frame is not None and frame[0] == ERROR:
        code, text = error_text(frame[1])
        raise Refused("refused by the server (%d): %s" % (code, text))
    if frame is None or frame[0] != WELCOME:
        raise Refused("no welcome from the server")
    return struct.unpack("<III", frame[1])


class Refused(Exception):
    pass


def session(robot, link, args, counters):
    hold_after_us, link_timeout_us, heartbeat_us = hello(link, robot, args)
    # Heartbeats at twice the rate asked for: a driver starved of the CPU for a moment is not dropped.
    beat_s = 0.5 * heartbeat_us * 1e-6
    # In lockstep a tick waits for its reference, but never long enough for the server to call the link
    # lost (a server that stalls for a moment gets the states it missed).
    lockstep_wait_s = 0.25 * link_timeout_us * 1e-6
    # A refusal after the WELCOME (another driver has the robot) comes at once.
    hold_ticks = max(1, math.ceil(hold_after_us * 1e-6 * robot.rate_hz))
    beat = [0]
    last_beat = [time.monotonic()]

    def idle():
        """A heartbeat when one is due (while moving to the start pose)."""
        now = time.monotonic()
        if now - last_beat[0] >= beat_s:
            beat[0] += 1
            link.send(HEARTBEAT, struct.pack("<I", beat[0]))
            last_beat[0] = now

    print("connected to %s as %s" % (args.connect, robot.name), file=sys.stderr, flush=True)
    while args.trials is None or counters["trials"] < args.trials:
        frame = link.recv(max(0.0, beat_s - (time.monotonic() - last_beat[0])))
        if frame is None:
            idle()
            continue
        kind, payload = frame
        if kind == TRIAL_START:
            trial, axes, dims, n = struct.unpack_from("<IBBH", payload)
            speed = struct.unpack_from("<d", payload, 8)[0]
            start = struct.unpack_from("<2d", payload, 16)
            impedance = struct.unpack_from("<3d", payload, 32)
            if len(payload) != 56 + 8 * n * dims:
                link.error(1, "TRIAL_START of %d bytes for %d points" % (len(payload), n))
                raise ProtocolError("malformed TRIAL_START")
            flat = struct.unpack_from("<%dd" % (n * dims), payload, 56)
            points = [flat[i * dims : i * dims + 2] for i in range(n)]
            why = None
            if axes != 1 or dims != 2:
                why = "this robot does 2-D paths with one normal axis (got %d axes, %d dims)" % (axes, dims)
            elif not all(math.isfinite(x) for x in (speed, *start, *impedance, *flat)) or min(impedance) <= 0:
                why = "a trial start that is not finite or has an impedance that is not positive"
            if why is None:
                try:
                    robot.start(points, speed, start[0], impedance, idle)
                except ValueError as e:
                    why = str(e)
            if why is not None:
                print("refusing trial %d: %s" % (trial, why), file=sys.stderr, flush=True)
                link.error(REFUSED, why)
                continue
            counters["trials"] += 1
            robot.nan_at = args.inject_nan_force[1] if args.inject_nan_force and args.inject_nan_force[0] == counters["trials"] else None
            stall = args.inject_stall
            robot.stall_at = stall[1:] if stall and stall[0] == counters["trials"] else None
            link.send(READY, struct.pack("<I", trial))
            result = run_trial(robot, link, hold_ticks, lockstep_wait_s if args.lockstep else None)
            print("trial %d: %s" % (trial, result), file=sys.stderr, flush=True)
            last_beat[0] = time.monotonic()
        elif kind in (HEARTBEAT, TRIAL_END, REFERENCE):
            pass  # a reference or trial end left over from a trial ended early
        elif kind == ERROR:
            code, text = error_text(payload)
            raise Refused("server error %d: %s" % (code, text))
        else:
            link.error(OUT_OF_ORDER, "unexpected frame kind %d outside a trial" % kind)
            raise ProtocolError("unexpected frame kind %d" % kind)


def run_trial(robot, link, hold_ticks, lockstep):
    """Stream one trial. Returns how it ended, in words. `lockstep`: None for real time, or how long a tick
    waits for its reference (then it goes on, counting a miss)."""
    period = robot.dt
    seq, unanswered, holding = 0, 0, False
    reference = robot.ref
    misses = 0
    last_good = None
    next_tick = time.monotonic()
    last_sent, max_gap = None, 0.0
    while True:
        t, s, speed, x, v, f, at_end = robot.state()
        values = (t, s, speed, x, v, f)
        flags = (END if at_end else 0) | (HOLDING if holding else 0)
        if robot.fault is not None or not all(math.isfinite(val) for val in values):
            if robot.nan_at is not None and robot.tick == robot.nan_at and math.isnan(f):
                pass  # the injected fault goes out as it is, for the server to refuse
            else:
                # Never send a non-finite number: the robot has a fault; it holds and reports its last
                # finite state with FAULT (and HOLDING) until the server ends the trial.
                if robot.fault is None:
                    robot.fault = "non-finite state %r" % (values,)
                    print("fault: %s" % robot.fault, file=sys.stderr, flush=True)
                robot.hold()
                holding = True
                if last_good is None:
                    last_good = (t, 0.0, 0.0, reference, 0.0, 0.0)
                values = (max(t, last_good[0]) if math.isfinite(t) else last_good[0],) + last_good[1:]
                flags = FAULT | HOLDING
        else:
            last_good = values
        seq += 1
        t, s, speed, x, v, f = values
        link.send(STATE, struct.pack(STATE_FORMAT, seq, flags, t, s, speed, x, 0.0, v, 0.0, f, 0.0, 0.0, 0.0))
        now = time.monotonic()
        if last_sent is not None:
            max_gap = max(max_gap, now - last_sent)
        last_sent = now
        answered = False
        wait_until = time.monotonic() + lockstep if lockstep is not None else next_tick + period
        while not answered:
            frame = link.recv(max(0.0, wait_until - time.monotonic()))
            if frame is None:
                break
            kind, payload = frame
            if kind == REFERENCE:
                if len(payload) != 48:
                    link.error(1, "REFERENCE of %d bytes" % len(payload))
                    robot.hold()
                    raise ProtocolError("malformed reference")
                r_seq, r_flags, off0, off1, px, py, pz = struct.unpack(REFERENCE_FORMAT, payload)
                if not all(math.isfinite(val) for val in (off0, off1, px, py, pz)):
                    link.error(NON_FINITE, "non-finite reference")
                    robot.hold()
                    raise ProtocolError("non-finite reference")
                if r_flags & ~HOLD:
                    link.error(1, "unknown reference flags %#x" % r_flags)
                    robot.hold()
                    raise ProtocolError("unknown reference flags")
                if r_flags & HOLD:
                    holding = True  # HOLD whatever its seq: stop where it is
                    robot.hold()
                    answered = answered or r_seq == seq
                elif r_seq == seq:
                    answered = True
                    if not holding:
                        reference = off0
            elif kind == TRIAL_END:
                _trial, completed = struct.unpack_from("<IB", payload)
                robot.hold()
                return "ended (completed %d) at tick %d, %d misses, states at most %.0f ms apart" % (
                    completed, seq, misses, 1e3 * max_gap)
            elif kind == ERROR:
                robot.hold()
                code, text = error_text(payload)
                raise Refused(
                    "server error %d: %s (at tick %d; states at most %.0f ms apart before, the last %.0f ms ago)"
                    % (code, text, seq, 1e3 * max_gap, 1e3 * (time.monotonic() - last_sent))
                )
            elif kind == HEARTBEAT:
                pass
            else:
                link.error(OUT_OF_ORDER, "unexpected frame kind %d in a trial" % kind)
                robot.hold()
                raise ProtocolError("unexpected frame kind %d" % kind)
        if not answered:
            misses += 1
        unanswered = 0 if answered else unanswered + 1
        if unanswered >= hold_ticks and not holding:
            holding = True  # the watchdog: no reference for `hold_after`
            robot.hold()
        robot.command(reference)
        if robot.stall_at is not None and seq == robot.stall_at[0]:
            time.sleep(robot.stall_at[1] / 1e3)  # the injected stall
        if robot.args.log_every and seq % robot.args.log_every == 0:
            print(
                "  tick %d t %.3f s %.4f ds %.4f x %.5f dx %.4f f %.3f ref %.5f s_cmd %.4f"
                % (seq, t, s, speed, x, v, f, reference, robot.s_cmd),
                file=sys.stderr,
                flush=True,
            )
        if at_end and answered:
            deadline = time.monotonic() + 1.0
            while True:
                frame = link.recv(max(0.0, deadline - time.monotonic()))
                if frame is None:
                    return "no TRIAL_END within a second of the end"
                if frame[0] == TRIAL_END:
                    completed = struct.unpack_from("<IB", frame[1])[1]
                    return "ended (completed %d) at tick %d, %d misses, states at most %.0f ms apart" % (
                    completed, seq, misses, 1e3 * max_gap)
        if lockstep is None:
            next_tick += period
            pause = next_tick - time.monotonic()
            if pause > 0:
                time.sleep(pause)
            else:
                next_tick = time.monotonic()


def run(args):
    robot = Panda(args) if args.model == "panda" else Planar(args)
    if args.model == "panda":
        robot.workspace = ((-0.5, -0.8, 0.0), (1.2, 0.6, 0.0))  # the path plane's reach, path coordinates
    else:
        robot.workspace = ((-2.0, -2.0, 0.0), (2.0, 2.0, 0.0))
    counters = {"trials": 0}
    while True:
        try:
            link = silc_driver.connect(args.connect)
            session(robot, link, args, counters)
            return 0
        except Refused as e:
            print(e, file=sys.stderr, flush=True)
            if not args.reconnect:
                return 2
        except (ConnectionError, ProtocolError, OSError) as e:  # a lost link ends the trial (the robot holds)
            print("link: %s" % e, file=sys.stderr, flush=True)
            if not args.reconnect:
                return 1
        time.sleep(0.2)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", choices=("panda", "planar"), default="panda")
    p.add_argument("--connect", required=True, help="the server's bridge address, HOST:PORT")
    p.add_argument("--key", default=os.environ.get("SILC_TOKEN"), help="the server's token, when it has one (default: $SILC_TOKEN)")
    p.add_argument("--lockstep", action="store_true", help="tick as soon as each reference arrives (tests: as fast as the CPU allows)")
    p.add_argument("--trials", type=int, help="exit after this many trials")
    p.add_argument("--speed", type=float, default=0.1, help="speed along the path when the server leaves it to the robot (m/s)")
    p.add_argument(
        "--surface",
        default="-0.002,0.573",
        type=parse_surface,
        help="OFFSET[,TILT_DEG[,STIFFNESS[,DAMPING[,FRICTION]]]]: the surface's rest offset along the normal at s=0 (m; "
        "negative: the path starts in it), its tilt along the path (deg), its mount's stiffness (N/m) and damping (N·s/m), "
        "the friction "
        "(default -0.002,0.573,100,4,0; a friction above 0 makes the sliding contact chatter in MuJoCo)",
    )
    p.add_argument("--task-origin", default="-0.2,0,0.3", help="panda: the path frame's origin in the base frame, X,Y,Z (m)")
    p.add_argument("--log-every", type=int, default=0, metavar="N", help="print the state and reference every N ticks")
    p.add_argument("--reconnect", action="store_true", help="reconnect after a lost or refused link instead of exiting")
    p.add_argument(
        "--inject-nan-force",
        metavar="TRIAL:TICK",
        type=lambda v: tuple(int(x) for x in v.split(":")),
        help="fault injection: in this trial of the driver's (from 1), send a NaN force at this tick",
    )
    p.add_argument(
        "--inject-stall",
        metavar="TRIAL:TICK:MS",
        type=lambda v: tuple(int(x) for x in v.split(":")),
        help="fault injection: in this trial of the driver's (from 1), stop for MS milliseconds after this tick",
    )
    sys.exit(run(p.parse_args()))


if __name__ == "__main__":
    main()
