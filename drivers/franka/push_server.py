#!/usr/bin/env python3
"""franka-sim's FCI v10 server, run in-process, with scripted pushes on the flange.

franka-sim (PyPI ``franka-sim`` 1.1.7) never estimates an external wrench: its
``O_F_ext_hat_K``, ``K_F_ext_hat_K`` and ``tau_ext_hat_filtered`` stay zero. This wraps it
with a small hook, in the two places its own code leaves open:

* the physics backend (``MujocoFrankaSim``, stepped by the sim's own 1 kHz loop) gets a
  subclass whose ``_read_and_publish_state`` decides, once per step, the wrench that acts
  now and adds it to the published snapshot, and whose ``_apply_control`` applies it to the
  body ``link7`` through ``data.xfrc_applied`` (a force at the K frame's origin, i.e. the
  flange with the default ``F_T_EE``/``EE_T_K``, plus an optional pure torque). The sim's
  publish loop copies every snapshot field that is a ``RobotState`` wire field into the
  state it sends, so the client reads the wrench as the robot's own estimate.
* the server (``FrankaSimServer``) gets a subclass whose per-cycle safety check (run on the
  state-publish thread, where the sim's own reflexes run) can abort the running motion the
  way the sim aborts it for its own reflexes (``_abort_with_error``): the error bit in
  ``errors``/``reflex_reason``, ``robot_mode`` = kReflex, the pending ``Move`` answered
  ``kReflexAborted``, the arm held; a later ``Move`` is refused until
  ``AutomaticErrorRecovery``.

Sign and frame (libfranka ``robot_state.h``): ``O_F_ext_hat_K`` is the wrench "acting on
stiffness frame, expressed relative to the base frame. Forces applied by the robot to the
environment are positive, while forces applied by the environment on the robot are
negative." A push of ``force_n`` = F (the environment acting ON the robot, base axes) is
therefore published as ``O_F_ext_hat_K`` = [-F, -T] (T = ``torque_nm``, about the K origin),
``K_F_ext_hat_K`` = the same rotated into K's axes, and ``tau_ext_hat_filtered`` =
J_K^T O_F_ext_hat_K (J_K: the 6x7 zero Jacobian at the K origin, world-aligned), so the
three agree with each other the way the robot's estimates do. Pressing the flange down
(F = [0, 0, -20]) reads O_F_ext_hat_K[2] = +20.

Push script: a JSON file (``--push-script``), either a list of pushes or
``{"pushes": [...]}``; each push is::

    {"t_s": 1.0,             # start, seconds on the push's clock
     "duration_s": 0.5,      # how long it acts
     "force_n": [0, 0, -20], # base frame, acting ON the robot, at the K origin
     "torque_nm": [0, 0, 0], # optional, base frame
     "clock": "motion",      # "motion" (default): robot time since the running Move
                             #   started, once per motion (a trial); "connection": robot
                             #   time of the connection (RobotState.time = message_id ms)
     "motions": [1, 3],      # optional, motion clock only: which motions (1-based, per
                             #   connection) it acts in; default every motion
     "ramp_s": 0.0,          # optional linear ramp at both ends, inside duration_s
     "reflex": null}         # optional error name, e.g. "cartesian_reflex": abort the
                             #   running motion with it when this push starts acting

Robot time is counted in published states (1 ms each), like the robot's own ``time``; the
physics step is paced to the wall clock separately, so on a slow host a push lands within a
few ms of its robot time, not exactly on it.

A script entry (or a ``POST /push`` body) may instead be a simulated human teacher's hand,
a spring-damper that pulls the arm toward a wanted path (``Teacher``; in 3-D what
``backend/sim/src/teacher.rs`` ``Teacher::step`` does along one normal)::

    {"teacher": {
       "path_m": [[x, y, z], ...],  # >= 2 points, base frame: the path the person wants
       "stiffness_n_m": 30.0,       # spring toward the nearest point of the polyline (> 0)
       "damping_n_s_m": 1.0,        # against the velocity across the polyline there (>= 0)
       "dead_band_m": 0.002,        # closer than this to the polyline: no push (>= 0)
       "reaction_lag_s": 0.1,       # first-order lag of the push behind the intention (>= 0)
       "max_force_n": 30.0,         # |intention| is clamped to this (> 0)
       "clock": "motion",           # as for a push; "connection" by default on POST /push
       "t_s": 0.0,                  # default 0 in a script, now on POST /push
       "duration_s": 1e9,           # default: for good
       "motions": [1, 3],           # optional, motion clock only, as for a push
       "active_after_m": null,      # optional: act only while the arc length of the nearest
       "active_until_m": null}}     #   point along the polyline is within [after, until]

All fields but ``path_m`` are optional with the defaults shown; anything else, a
non-finite or out-of-range number, or fewer than 2 points is refused naming the field
(exit 2 for a script, HTTP 400 on the control port). Once per physics step (dt = 1 ms): p,
v = position and linear velocity (J_p qvel; base frame) of the K origin, which is the
flange (link7's body frame) with the default ``F_T_EE``/``EE_T_K``; c, t, s = the nearest
point of the polyline, the unit tangent of its segment, its arc length; d = c - p;
beyond = max(|d| - dead_band_m, 0); intention = stiffness_n_m * beyond * d/|d| -
damping_n_s_m * (v - (v.t) t) when beyond > 0, else 0, clamped to max_force_n; push +=
(intention - push) * dt / (reaction_lag_s + dt). The push is a force ON the robot (toward
the path), applied, summed with the other pushes and published exactly as a push's
``force_n`` (so ``O_F_ext_hat_K`` reads -push, pointing away from the path), and it counts
for ``--reflex-force-n``/``--collision-behavior``. The lag restarts from zero in each motion
(motion clock) or connection (connection clock), and whenever the teacher is off: outside
its time window, or outside ``active_after_m``/``active_until_m``, where the push is zero
at once (the person lets go).

Control port (``--control-port N``, 0 = any free port; 127.0.0.1 only), JSON over HTTP:
``GET /status`` (``active_pushes``: the ids acting now, teachers included; ``teachers``: each
teacher's push now and what it saw last: arc length, distance, nearest point); ``POST /push``
(a push or ``{"teacher": {...}}`` as above; ``t_s`` left out = now; ``clock`` defaults to
"connection" there; 400 naming the bad field, 409 when "now" has no running clock);
``POST /clear`` (pushes and teachers); ``POST /reflex`` ``{"error": "cartesian_reflex"}``
(aborts the running motion now; 409 when none runs).

Threshold reflexes: ``--reflex-force-n F`` aborts a running motion with ``cartesian_reflex``
when |force| of the published wrench exceeds F N. ``--collision-behavior`` uses what the
client sent with ``SetCollisionBehavior`` (franka-sim acknowledges and ignores it): per axis,
|O_F_ext_hat_K[i]| above ``upper_force_thresholds_nominal[i]`` is a ``cartesian_reflex``,
|tau_ext_hat_filtered[j]| above ``upper_torque_thresholds_nominal[j]`` a ``joint_reflex``;
``cartesian_contact``/``joint_contact`` are set above the lower nominal thresholds.

Usage: push_server.py [--port 1337] [--host 127.0.0.1] [--push-script FILE]
                      [--control-port N] [--reflex-force-n F] [--collision-behavior]
                      [--enforce-comm-constraints] [--enforce-motion-limits] [--quiet]
Needs ``$FR3_MJCF`` (or ``--model``) offline: see make_model.py.
"""

import argparse
import collections
import json
import logging
import math
import os
import signal
import sys
import threading
from dataclasses import dataclass
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import List, Optional, Tuple

import mujoco
import numpy as np

from franka_sim.franka_protocol import RobotMode, SetCollisionBehaviorCommand
from franka_sim.franka_sim_server import FrankaSimServer
from franka_sim.mujoco_franka_sim import MujocoFrankaSim

logger = logging.getLogger("push_server")

#: libfranka's 41 error names in wire order (research_interface::robot::Error).
ERROR_NAMES = [
    "joint_position_limits_violation", "cartesian_position_limits_violation",
    "self_collision_avoidance_violation", "joint_velocity_violation",
    "cartesian_velocity_violation", "force_control_safety_violation", "joint_reflex",
    "cartesian_reflex", "max_goal_pose_deviation_violation", "max_path_pose_deviation_violation",
    "cartesian_velocity_profile_safety_violation",
    "joint_position_motion_generator_start_pose_invalid",
    "joint_motion_generator_position_limits_violation",
    "joint_motion_generator_velocity_limits_violation",
    "joint_motion_generator_velocity_discontinuity",
    "joint_motion_generator_acceleration_discontinuity",
    "cartesian_position_motion_generator_start_pose_invalid",
    "cartesian_motion_generator_elbow_limit_violation",
    "cartesian_motion_generator_velocity_limits_violation",
    "cartesian_motion_generator_velocity_discontinuity",
    "cartesian_motion_generator_acceleration_discontinuity",
    "cartesian_motion_generator_elbow_sign_inconsistent",
    "cartesian_motion_generator_start_elbow_invalid",
    "force_controller_desired_force_tolerance_violation", "start_elbow_sign_inconsistent",
    "communication_constraints_violation", "power_limit_violation",
    "cartesian_motion_generator_joint_position_limits_violation",
    "cartesian_motion_generator_joint_velocity_limits_violation",
    "cartesian_motion_generator_joint_velocity_discontinuity",
    "cartesian_motion_generator_joint_acceleration_discontinuity",
    "cartesian_position_motion_generator_invalid_frame_flag", "controller_torque_discontinuity",
    "joint_p2p_insufficient_torque_for_planning", "tau_J_range_violation", "instability_detected",
    "joint_move_in_wrong_direction", "cartesian_spline_motion_generator_violation",
    "joint_via_motion_generator_planning_joint_limit_violation",
    "base_acceleration_initialization_timeout", "base_acceleration_invalid_reading",
]
assert len(ERROR_NAMES) == 41

#: Snapshot keys this hook adds that are not wire fields (filtered out of RobotState).
INTERNAL_FIELDS = ("push_active",)

K_MOVE = int(RobotMode.kMove)


def _vec3(value, what) -> np.ndarray:
    v = np.asarray(value if value is not None else [0.0, 0.0, 0.0], dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError("%s must be 3 finite numbers" % what)
    return v


@dataclass
class Push:
    """One scripted push; see the module docstring for the fields."""

    t_s: float
    duration_s: float
    force: np.ndarray
    torque: np.ndarray
    clock: str = "motion"
    motions: Optional[Tuple[int, ...]] = None
    ramp_s: float = 0.0
    reflex: Optional[str] = None
    id: int = 0

    @classmethod
    def from_json(cls, obj, ident: int, default_clock: str = "motion", now=None) -> "Push":
        if not isinstance(obj, dict):
            raise ValueError("a push must be a JSON object")
        unknown = set(obj) - {"t_s", "duration_s", "force_n", "torque_nm", "clock", "motions",
                              "ramp_s", "reflex"}
        if unknown:
            raise ValueError("unknown push field(s): %s" % ", ".join(sorted(unknown)))
        clock = obj.get("clock", default_clock)
        if clock not in ("motion", "connection"):
            raise ValueError('clock must be "motion" or "connection"')
        force = _vec3(obj.get("force_n"), "force_n")
        torque = _vec3(obj.get("torque_nm"), "torque_nm")
        duration = float(obj.get("duration_s", 0.0))
        ramp = float(obj.get("ramp_s", 0.0))
        if not (math.isfinite(duration) and duration > 0.0):
            raise ValueError("duration_s must be > 0")
        if not (0.0 <= ramp <= duration / 2.0):
            raise ValueError("ramp_s must be within [0, duration_s / 2]")
        reflex = obj.get("reflex")
        if reflex is not None and reflex not in ERROR_NAMES:
            raise ValueError("reflex %r is not a libfranka error name" % (reflex,))
        motions = obj.get("motions")
        if motions is not None:
            if clock != "motion":
                raise ValueError('"motions" needs the motion clock')
            motions = tuple(int(m) for m in motions)
        t_s = obj.get("t_s")
        if t_s is None:
            if now is None:
                raise ValueError("t_s is required here")
            t_s = now(clock)
            if t_s is None:
                raise ValueError("no %s is running to push at 'now'" % clock)
        if not math.isfinite(float(t_s)):
            raise ValueError("t_s must be finite")
        return cls(float(t_s), duration, force, torque, clock, motions, ramp, reflex, ident)

    def scale(self, t: float) -> float:
        """0 outside the push, 1 inside, linear on the ramps."""
        u = t - self.t_s
        if u < 0.0 or u >= self.duration_s:
            return 0.0
        if self.ramp_s <= 0.0:
            return 1.0
        return min(1.0, u / self.ramp_s, (self.duration_s - u) / self.ramp_s)

    def to_json(self) -> dict:
        return {"id": self.id, "t_s": self.t_s, "duration_s": self.duration_s,
                "force_n": self.force.tolist(), "torque_nm": self.torque.tolist(),
                "clock": self.clock, "motions": list(self.motions) if self.motions else None,
                "ramp_s": self.ramp_s, "reflex": self.reflex}


def _number(obj, key, default, what, minimum=None, strict=False, allow_none=False):
    """obj[key] (or default) as a finite float, checked against minimum; ValueError names the field."""
    value = obj.get(key, default)
    field = "%s.%s" % (what, key)
    if value is None:
        if allow_none:
            return None
        raise ValueError("%s is required" % field)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError("%s must be a number, got %s" % (field, json.dumps(value)))
    value = float(value)
    if not math.isfinite(value):
        raise ValueError("%s must be finite, got %r" % (field, value))
    if minimum is not None and (value <= minimum if strict else value < minimum):
        raise ValueError("%s must be %s %g, got %g" % (field, ">" if strict else ">=", minimum, value))
    return value


class Teacher:
    """A simulated person's hand on the flange: a spring-damper toward a wanted 3-D polyline.

    Mirrors ``backend/sim/src/teacher.rs`` ``Teacher::step``, in 3-D: d = the nearest point of
    the polyline minus the K origin; beyond = d shortened by the dead band (zero inside it);
    intention = stiffness * beyond - damping * v_perp (v_perp: the K origin's velocity less its
    component along the polyline's tangent there), zero inside the dead band, its magnitude
    clamped to max_force_n; the push follows the intention with a first-order lag. The force
    acts ON the robot (toward the path), like a push's ``force_n``. See the module docstring.
    """

    FIELDS = ("path_m", "stiffness_n_m", "damping_n_s_m", "dead_band_m", "reaction_lag_s",
              "max_force_n", "clock", "t_s", "duration_s", "motions", "active_after_m",
              "active_until_m")

    def __init__(self, path, stiffness, damping, dead_band, lag, max_force, t_s, duration_s,
                 clock, motions, active_after, active_until, ident):
        self.path = path
        self.stiffness, self.damping, self.dead_band = stiffness, damping, dead_band
        self.lag, self.max_force = lag, max_force
        self.t_s, self.duration_s, self.clock, self.motions = t_s, duration_s, clock, motions
        self.active_after, self.active_until = active_after, active_until
        self.id = ident
        seg = path[1:] - path[:-1]
        length = np.linalg.norm(seg, axis=1)
        keep = length > 0.0  # repeated points: no segment (no tangent)
        self._a = path[:-1][keep]
        self._seg = seg[keep]
        self._len = length[keep]
        self._len2 = self._len ** 2
        self._tangent = self._seg / self._len[:, None]
        self._s0 = np.concatenate([[0.0], np.cumsum(self._len)[:-1]])  # arc length at each start
        self.length_m = float(np.sum(self._len))
        # Plain floats for the per-step search on short polylines (numpy's per-call overhead
        # is larger than the arithmetic there): (ax, ay, az, sx, sy, sz, len^2, s0, len).
        self._segments = [tuple(float(v) for v in (*a, *g, l2, s0, l)) for a, g, l2, s0, l
                          in zip(self._a, self._seg, self._len2, self._s0, self._len)]
        # Physics thread state (read, never written, by the control port).
        self._push = np.zeros(3)
        self._key = None
        self.reading = None  # what the last active step saw, for GET /status

    @classmethod
    def from_json(cls, obj, ident: int, default_clock: str = "motion", now=None) -> "Teacher":
        what = "teacher"
        if not isinstance(obj, dict):
            raise ValueError("teacher must be a JSON object")
        unknown = set(obj) - set(cls.FIELDS)
        if unknown:
            raise ValueError("unknown teacher field(s): %s (known: %s)" % (
                ", ".join(sorted(unknown)), ", ".join(cls.FIELDS)))
        raw = obj.get("path_m")
        if not isinstance(raw, list) or len(raw) < 2:
            raise ValueError("teacher.path_m must be a list of at least 2 points [x, y, z] (m, base frame)")
        points = []
        for i, p in enumerate(raw):
            if (not isinstance(p, list) or len(p) != 3
                    or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                           for v in p)):
                raise ValueError("teacher.path_m[%d] must be 3 finite numbers [x, y, z], got %s"
                                 % (i, json.dumps(p)))
            points.append([float(v) for v in p])
        path = np.array(points)
        if not np.any(np.linalg.norm(path[1:] - path[:-1], axis=1) > 0.0):
            raise ValueError("teacher.path_m has zero length (all its points are the same)")
        stiffness = _number(obj, "stiffness_n_m", 30.0, what, 0.0, strict=True)
        damping = _number(obj, "damping_n_s_m", 1.0, what, 0.0)
        dead_band = _number(obj, "dead_band_m", 0.002, what, 0.0)
        lag = _number(obj, "reaction_lag_s", 0.1, what, 0.0)
        max_force = _number(obj, "max_force_n", 30.0, what, 0.0, strict=True)
        clock = obj.get("clock", default_clock)
        if clock not in ("motion", "connection"):
            raise ValueError('teacher.clock must be "motion" or "connection", got %s' % json.dumps(clock))
        duration = _number(obj, "duration_s", 1e9, what, 0.0, strict=True)
        motions = obj.get("motions")
        if motions is not None:
            if clock != "motion":
                raise ValueError('teacher.motions needs "clock": "motion"')
            if (not isinstance(motions, list) or not motions
                    or any(isinstance(m, bool) or not isinstance(m, int) or m < 1 for m in motions)):
                raise ValueError("teacher.motions must be a non-empty list of motion numbers >= 1, got %s"
                                 % json.dumps(motions))
            motions = tuple(motions)
        after = _number(obj, "active_after_m", None, what, allow_none=True)
        until = _number(obj, "active_until_m", None, what, allow_none=True)
        if after is not None and until is not None and until < after:
            raise ValueError("teacher.active_until_m (%g) must be >= teacher.active_after_m (%g)"
                             % (until, after))
        if obj.get("t_s") is None and now is not None:
            t_s = now(clock)
            if t_s is None:
                raise ValueError("no %s is running to start the teacher at 'now'" % clock)
        else:
            t_s = _number(obj, "t_s", 0.0, what)
        return cls(path, stiffness, damping, dead_band, lag, max_force, float(t_s), duration, clock,
                   motions, after, until, ident)

    def on(self, t: float) -> bool:
        u = t - self.t_s
        return 0.0 <= u < self.duration_s

    def nearest(self, p):
        """(nearest point, unit tangent there, arc length of it along the path), as float tuples."""
        px, py, pz = float(p[0]), float(p[1]), float(p[2])
        if len(self._segments) <= 32:
            best = None
            for i, (ax, ay, az, sx, sy, sz, l2, s0, length) in enumerate(self._segments):
                u = ((px - ax) * sx + (py - ay) * sy + (pz - az) * sz) / l2
                u = 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)
                cx, cy, cz = ax + u * sx, ay + u * sy, az + u * sz
                dd = (cx - px) ** 2 + (cy - py) ** 2 + (cz - pz) ** 2
                if best is None or dd < best[0]:
                    best = (dd, (cx, cy, cz), (sx / length, sy / length, sz / length), s0 + u * length)
            return best[1], best[2], best[3]
        p = np.array([px, py, pz])
        rel = p - self._a
        u = np.clip(np.einsum("ij,ij->i", rel, self._seg) / self._len2, 0.0, 1.0)
        points = self._a + u[:, None] * self._seg
        i = int(np.argmin(np.einsum("ij,ij->i", points - p, points - p)))
        return (tuple(float(v) for v in points[i]), tuple(float(v) for v in self._tangent[i]),
                float(self._s0[i] + u[i] * self._len[i]))

    def reset(self) -> None:
        """The person lets go: no push, and the lag starts from zero next time."""
        if self._key is not None or self._push.any():
            self._push = np.zeros(3)
            self._key = None
            self.reading = None

    def step(self, position: np.ndarray, velocity: np.ndarray, dt: float, key) -> Optional[np.ndarray]:
        """The force on the robot after one physics step of ``dt``, or None outside
        active_after_m/active_until_m. ``key`` changes per motion (motion clock) or per
        connection: a new key restarts the lag from zero."""
        if key != self._key:
            self._push = np.zeros(3)
            self._key = key
        target, (tx, ty, tz), arc = self.nearest(position)
        if ((self.active_after is not None and arc < self.active_after)
                or (self.active_until is not None and arc > self.active_until)):
            self._push = np.zeros(3)
            self.reading = (arc, None, None)
            return None
        dx, dy, dz = target[0] - float(position[0]), target[1] - float(position[1]), target[2] - float(position[2])
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        beyond = max(dist - self.dead_band, 0.0)
        if beyond > 0.0:
            vx, vy, vz = float(velocity[0]), float(velocity[1]), float(velocity[2])
            along = vx * tx + vy * ty + vz * tz
            k = self.stiffness * beyond / dist
            c = self.damping
            ix = k * dx - c * (vx - along * tx)
            iy = k * dy - c * (vy - along * ty)
            iz = k * dz - c * (vz - along * tz)
            size = math.sqrt(ix * ix + iy * iy + iz * iz)
            if size > self.max_force:
                shrink = self.max_force / size
                ix, iy, iz = ix * shrink, iy * shrink, iz * shrink
        else:
            ix = iy = iz = 0.0
        if self.lag > 0.0:
            a = dt / (self.lag + dt)
            px, py, pz = self._push
            self._push = np.array([px + (ix - px) * a, py + (iy - py) * a, pz + (iz - pz) * a])
        else:
            self._push = np.array([ix, iy, iz])
        self.reading = (arc, dist, target)
        return self._push

    def status(self) -> dict:
        out = {"id": self.id, "force_n": [round(float(v), 4) for v in self._push]}
        reading = self.reading
        if reading is not None:
            arc, dist, target = reading
            out.update({"arc_m": round(arc, 5), "in_range": dist is not None})
            if dist is not None:
                out.update({"distance_m": round(dist, 6), "nearest_m": [round(v, 5) for v in target]})
        return out

    def to_json(self) -> dict:
        return {"id": self.id, "kind": "teacher", "teacher": {
            "path_m": self.path.tolist(), "stiffness_n_m": self.stiffness,
            "damping_n_s_m": self.damping, "dead_band_m": self.dead_band,
            "reaction_lag_s": self.lag, "max_force_n": self.max_force, "clock": self.clock,
            "t_s": self.t_s, "duration_s": self.duration_s,
            "motions": list(self.motions) if self.motions else None,
            "active_after_m": self.active_after, "active_until_m": self.active_until},
            "length_m": self.length_m}


def parse_entry(obj, ident: int, default_clock: str = "motion", now=None):
    """One push-script entry: a push, or ``{"teacher": {...}}``."""
    if isinstance(obj, dict) and "teacher" in obj:
        if set(obj) != {"teacher"}:
            raise ValueError("a teacher entry is {\"teacher\": {...}} alone; also got: %s"
                             % ", ".join(sorted(set(obj) - {"teacher"})))
        return Teacher.from_json(obj["teacher"], ident, default_clock, now)
    return Push.from_json(obj, ident, default_clock, now)


def load_script(path: str) -> list:
    with open(path, encoding="utf-8") as f:
        doc = json.load(f)
    items = doc.get("pushes", []) if isinstance(doc, dict) else doc
    if not isinstance(items, list):
        raise ValueError("%s: expected a list of pushes or {\"pushes\": [...]}" % path)
    entries = []
    for i, item in enumerate(items):
        try:
            entries.append(parse_entry(item, i + 1))
        except (ValueError, TypeError) as e:
            raise ValueError("%s: entry %d: %s" % (path, i + 1, e)) from None
    return entries


class Clock:
    """Robot time as the client sees it, read from the server's own counters (lock-free)."""

    def __init__(self):
        self.server = None

    def read(self):
        """(connection_t, motion_t or None, motion_number) in seconds; None when idle."""
        s = self.server
        if s is None or not s.transmitting_state:
            return None
        msg = s._last_published_message_id
        if msg <= 0:
            return None
        mode = int(s.robot_state.state["robot_mode"])
        motion_t = None
        if mode == K_MOVE and s.current_motion_id:
            motion_t = max(0.0, (msg - s._motion_epoch_id) / 1000.0)
        return msg / 1000.0, motion_t, s._motion_generation - s.push_generation_base


class PushSim(MujocoFrankaSim):
    """The MuJoCo FR3 with a scripted external wrench on link7 and its published estimate."""

    def __init__(self, clock: Clock, pushes: List[Push], model_path=None):
        super().__init__(enable_vis=False, model_path=model_path, enable_hand=False)
        self.clock = clock
        #: Pushes and teachers; rebound whole by other threads (HTTP), read here: no lock needed.
        self.pushes: tuple = tuple(pushes)
        self._wrench = np.zeros(6)  # force, torque (base frame) acting on the robot now
        self._point = np.zeros(3)   # where the force acts (K origin)
        self._fired = set()         # (push id, motion generation) whose reflex was raised
        self._jk = None
        self.readout = {"O_F_ext_hat_K": None, "active_pushes": []}

    def _k_frame(self):
        """K frame pose (rotation, origin) from the sim's EE pose and the state's EE_T_K."""
        o_t_ee = self.ee_pose()
        server = self.clock.server
        ee_t_k = None
        if server is not None:
            ee_t_k = server.robot_state.state.get("EE_T_K")
        if ee_t_k is not None:
            o_t_k = o_t_ee @ np.asarray(ee_t_k, dtype=float).reshape(4, 4).T
        else:
            o_t_k = o_t_ee
        return o_t_k[:3, :3], o_t_k[:3, 3]

    def _current_push(self, origin_k, velocity_k):
        """The wrench the script asks for now, and a reflex to raise (or None).

        ``origin_k``/``velocity_k``: the K origin's position and linear velocity (base frame),
        where the teachers hold the arm."""
        force = np.zeros(3)
        torque = np.zeros(3)
        reflex = None
        active = []
        now = self.clock.read()
        if now is None:
            for push in self.pushes:
                if isinstance(push, Teacher):
                    push.reset()
            return force, torque, reflex, active
        conn_t, motion_t, motion_no = now
        server = self.clock.server
        for push in self.pushes:
            if push.clock == "connection":
                t = conn_t
            else:
                if motion_t is None or (push.motions and motion_no not in push.motions):
                    if isinstance(push, Teacher):
                        push.reset()
                    continue
                t = motion_t
            if isinstance(push, Teacher):
                if not push.on(t):
                    push.reset()
                    continue
                key = (server._motion_generation if push.clock == "motion"
                       else ("connection", server.push_connection))
                pull = push.step(origin_k, velocity_k, self.dt, key)
                if pull is not None:
                    force = force + pull
                    active.append(push.id)
                continue
            k = push.scale(t)
            if k <= 0.0:
                continue
            force = force + k * push.force
            torque = torque + k * push.torque
            active.append(push.id)
            generation = self.clock.server._motion_generation  # unique over connections
            if push.reflex and motion_t is not None and (push.id, generation) not in self._fired:
                self._fired.add((push.id, generation))
                reflex = (push.reflex, "scripted push %d (%s N) raised %s" % (
                    push.id, np.round(push.force, 3).tolist(), push.reflex))
                # Queued, not only published: the publish loop may skip this snapshot.
                self.clock.server.reflex_queue.append((generation,) + reflex)
        return force, torque, reflex, active

    def _read_and_publish_state(self) -> None:
        super()._read_and_publish_state()
        if self.model is None:
            return
        rot_k, origin_k = self._k_frame()
        if self._jk is None:
            self._jk = np.zeros((6, self.model.nv))
        jacp, jacr = self._jk[:3], self._jk[3:]
        mujoco.mj_jac(self.model, self.data, jacp, jacr, origin_k, self.ee_body_id)
        # The K origin's linear velocity, base axes: J_p(K) qvel. (Not mj_objectVelocity with
        # mjOBJ_BODY: that is the velocity at link7's centre of mass, ~0.12 m off the flange;
        # mjOBJ_XBODY gives the flange's, equal to this with the default F_T_EE/EE_T_K.)
        velocity_k = jacp @ self.data.qvel
        force, torque, reflex, active = self._current_push(origin_k, velocity_k)
        self._wrench = np.concatenate([force, torque])
        self._point = origin_k
        # The estimate, libfranka's sign: what the robot applies to the environment.
        o_f = -self._wrench
        k_f = np.concatenate([rot_k.T @ o_f[:3], rot_k.T @ o_f[3:]])
        tau_ext = self._jk[:, self.arm_dofs_idx].T @ o_f
        snapshot = dict(self._state_snapshot)
        snapshot["O_F_ext_hat_K"] = [float(v) for v in o_f]
        snapshot["K_F_ext_hat_K"] = [float(v) for v in k_f]
        snapshot["tau_ext_hat_filtered"] = [float(v) for v in tau_ext]
        snapshot["push_active"] = active
        self._state_snapshot = snapshot
        # For GET /status, one reference: the base class publishes its own snapshot (without
        # these) just before this one replaces it, so reading the snapshot can miss them.
        self.readout = {"O_F_ext_hat_K": snapshot["O_F_ext_hat_K"], "active_pushes": active}

    def _apply_control(self) -> None:
        super()._apply_control()
        body = self.ee_body_id
        if body is None:
            return
        force, torque = self._wrench[:3], self._wrench[3:]
        # xfrc_applied acts at the body's centre of mass: move the force to the K origin.
        lever = self._point - self.data.xipos[body]
        self.data.xfrc_applied[body, :3] = force
        self.data.xfrc_applied[body, 3:] = torque + np.cross(lever, force)

    def applied_wrench(self) -> List[float]:
        return [float(v) for v in self._wrench]


class PushServer(FrankaSimServer):
    """FrankaSimServer plus the push hook's reflexes and collision-behavior thresholds."""

    def __init__(self, clock: Clock, reflex_force_n: Optional[float], collision_behavior: bool, **kw):
        super().__init__(**kw)
        self.push_clock = clock
        self.push_generation_base = self._motion_generation
        self._server_owned_state_fields = tuple(self._server_owned_state_fields) + INTERNAL_FIELDS
        self.reflex_force_n = reflex_force_n
        self.use_collision_behavior = collision_behavior
        self.collision_thresholds = None  # from the client's SetCollisionBehavior
        #: (motion generation, name, reason) to raise on the next publish cycle of a running motion, from the
        #: push schedule (physics thread) or the control port; deque: thread-safe.
        self.reflex_queue = collections.deque()
        self.reflexes = []                # what this hook raised, newest last
        self.push_connection = 0          # bumped per connection: a connection-clock teacher's lag restarts
        clock.server = self

    def reset_state(self):
        super().reset_state()
        self.push_generation_base = self._motion_generation
        self.push_connection = getattr(self, "push_connection", 0) + 1
        self.collision_thresholds = None

    def handle_set_collision_behavior_command(self, client_socket, header, payload):
        try:
            cmd = SetCollisionBehaviorCommand.from_bytes(payload)
            self.collision_thresholds = {
                "lower_torque_nominal": list(cmd.lower_torque_thresholds_nominal),
                "upper_torque_nominal": list(cmd.upper_torque_thresholds_nominal),
                "lower_force_nominal": list(cmd.lower_force_thresholds_nominal),
                "upper_force_nominal": list(cmd.upper_force_thresholds_nominal),
            }
        except Exception:  # the sim's own handler reports a bad payload
            pass
        super().handle_set_collision_behavior_command(client_socket, header, payload)

    def request_reflex(self, name: str, reason: str) -> bool:
        if int(self.robot_state.state["robot_mode"]) != K_MOVE:
            return False
        self.reflex_queue.append((self._motion_generation, name, reason))
        return True

    def _raise(self, name: str, reason: str) -> None:
        with self._motion_lock:
            if int(self.robot_state.state["robot_mode"]) != K_MOVE or not self.current_motion_id:
                return
            self.reflexes.append({"error": name, "reason": reason,
                                  "time_s": self._last_published_message_id / 1000.0})
            self._abort_with_error(ERROR_NAMES.index(name), reason, self._motion_generation)

    def _run_safety_velocity_check(self, sim_state) -> None:
        super()._run_safety_velocity_check(sim_state)
        if not isinstance(sim_state, dict) or "O_F_ext_hat_K" not in sim_state:
            return
        o_f = np.asarray(sim_state["O_F_ext_hat_K"])
        tau_ext = np.asarray(sim_state["tau_ext_hat_filtered"])
        state = self.robot_state.state
        thresholds = self.collision_thresholds if self.use_collision_behavior else None
        if thresholds is not None:
            if int(state["robot_mode"]) != int(RobotMode.kReflex):
                state["cartesian_collision"] = [0.0] * 6
                state["joint_collision"] = [0.0] * 7
            state["cartesian_contact"] = [float(abs(o_f[i]) > thresholds["lower_force_nominal"][i]) for i in range(6)]
            state["joint_contact"] = [float(abs(tau_ext[j]) > thresholds["lower_torque_nominal"][j]) for j in range(7)]
        if int(state["robot_mode"]) != K_MOVE:
            return
        while self.reflex_queue:
            generation, name, reason = self.reflex_queue.popleft()
            if generation == self._motion_generation:  # not one left over from a past motion
                self._raise(name, reason)
                self.reflex_queue.clear()  # one abort per motion
                return
        force = float(np.linalg.norm(o_f[:3]))
        if self.reflex_force_n is not None and force > self.reflex_force_n:
            self._raise("cartesian_reflex", "external force %.3g N above --reflex-force-n %.3g N"
                        % (force, self.reflex_force_n))
            return
        if thresholds is not None:
            for i in range(6):
                if abs(o_f[i]) > thresholds["upper_force_nominal"][i]:
                    state["cartesian_collision"] = [float(k == i) for k in range(6)]
                    self._raise("cartesian_reflex", "O_F_ext_hat_K[%d] = %.3g above the upper "
                                "threshold %.3g" % (i, o_f[i], thresholds["upper_force_nominal"][i]))
                    return
            for j in range(7):
                if abs(tau_ext[j]) > thresholds["upper_torque_nominal"][j]:
                    state["joint_collision"] = [float(k == j) for k in range(7)]
                    self._raise("joint_reflex", "tau_ext_hat_filtered[%d] = %.3g above the upper "
                                "threshold %.3g" % (j, tau_ext[j], thresholds["upper_torque_nominal"][j]))
                    return


def control_handler(server: PushServer, sim: PushSim):
    next_id = [1000]
    lock = threading.Lock()

    def now(clock):
        t = server.push_clock.read()
        if t is None:
            return None
        return t[0] if clock == "connection" else t[1]

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, fmt, *args):  # quiet
            logger.debug("control: " + fmt, *args)

        def reply(self, code, body):
            data = json.dumps(body).encode()
            self.send_response(code)
            self.send_header("content-type", "application/json")
            self.send_header("content-length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

        def body(self):
            n = int(self.headers.get("content-length") or 0)
            raw = self.rfile.read(n) if n else b""
            return json.loads(raw) if raw.strip() else {}

        def do_GET(self):
            if self.path != "/status":
                return self.reply(404, {"error": "GET /status only"})
            t = server.push_clock.read()
            readout = sim.readout
            self.reply(200, {
                "connected": bool(server.transmitting_state),
                "time_s": t[0] if t else None,
                "motion_time_s": t[1] if t else None,
                "motion": t[2] if t else None,
                "robot_mode": int(server.robot_state.state["robot_mode"]),
                "applied_wrench": sim.applied_wrench(),
                "O_F_ext_hat_K": readout["O_F_ext_hat_K"],
                "active_pushes": readout["active_pushes"],
                "pushes": [p.to_json() for p in sim.pushes],
                "teachers": [p.status() for p in sim.pushes if isinstance(p, Teacher)],
                "collision_thresholds": server.collision_thresholds,
                "reflexes": list(server.reflexes),
            })

        def do_POST(self):
            try:
                body = self.body()
            except ValueError as e:
                return self.reply(400, {"error": "bad JSON: %s" % e})
            if self.path == "/push":
                with lock:
                    next_id[0] += 1
                    ident = next_id[0]
                try:
                    push = parse_entry(body, ident, default_clock="connection", now=now)
                except (ValueError, TypeError) as e:
                    return self.reply(409 if "running" in str(e) else 400, {"error": str(e)})
                sim.pushes = sim.pushes + (push,)
                return self.reply(200, push.to_json())
            if self.path == "/clear":
                sim.pushes = ()
                return self.reply(200, {"pushes": 0})
            if self.path == "/reflex":
                name = body.get("error", "cartesian_reflex")
                if name not in ERROR_NAMES:
                    return self.reply(400, {"error": "%r is not a libfranka error name" % (name,)})
                if not server.request_reflex(name, "%s requested on the control port" % name):
                    return self.reply(409, {"error": "no motion is running"})
                return self.reply(200, {"error": name})
            return self.reply(404, {"error": "POST /push, /clear or /reflex"})

    return Handler


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--port", type=int, default=1337, help="FCI TCP command port")
    parser.add_argument("--host", default="127.0.0.1", help="address to bind (default loopback)")
    parser.add_argument("--model", default=None, help="FR3 MJCF (default: $FR3_MJCF)")
    parser.add_argument("--push-script", default=None, help="JSON list of pushes")
    parser.add_argument("--control-port", type=int, default=None,
                        help="HTTP control port on 127.0.0.1 (0: any free port)")
    parser.add_argument("--reflex-force-n", type=float, default=None,
                        help="cartesian_reflex when |external force| exceeds this (N)")
    parser.add_argument("--collision-behavior", action="store_true",
                        help="reflexes from the client's SetCollisionBehavior upper nominal thresholds")
    parser.add_argument("--enforce-comm-constraints", action="store_true")
    parser.add_argument("--enforce-motion-limits", action="store_true")
    parser.add_argument("--quiet", action="store_true", help="log warnings only")
    args = parser.parse_args()

    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    if args.model:
        os.environ["FR3_MJCF"] = args.model
    if not os.environ.get("FR3_MJCF"):
        print("push_server: set FR3_MJCF (or --model) to an FR3 MJCF; see drivers/franka/make_model.py",
              file=sys.stderr)
        return 2
    try:
        pushes = load_script(args.push_script) if args.push_script else []
    except (OSError, ValueError) as e:
        print("push_server: %s" % e, file=sys.stderr)
        return 2

    clock = Clock()
    sim = PushSim(clock, pushes)
    server = PushServer(clock, args.reflex_force_n, args.collision_behavior,
                        host=args.host, port=args.port, physics_sim=sim, enable_gripper=False,
                        enforce_comm_constraints=args.enforce_comm_constraints,
                        enforce_motion_limits=args.enforce_motion_limits)

    control = None
    if args.control_port is not None:
        control = ThreadingHTTPServer(("127.0.0.1", args.control_port), control_handler(server, sim))
        control.daemon_threads = True
        threading.Thread(target=control.serve_forever, name="push-control", daemon=True).start()

    # Ctrl-C and SIGTERM both take the sim's own orderly shutdown path, even when this was
    # started in the background by a non-interactive shell (which leaves SIGINT ignored).
    def interrupt(signum, frame):
        raise KeyboardInterrupt
    signal.signal(signal.SIGINT, interrupt)
    signal.signal(signal.SIGTERM, interrupt)

    print("push_server: FCI v10 on %s:%d, %d scripted push(es)%s%s%s" % (
        args.host, args.port, len(pushes),
        ", control on http://127.0.0.1:%d" % control.server_address[1] if control else "",
        ", reflex above %g N" % args.reflex_force_n if args.reflex_force_n is not None else "",
        ", reflexes from SetCollisionBehavior" if args.collision_behavior else ""), flush=True)

    from franka_sim.run_server import _shutdown
    try:
        server.start()
    except KeyboardInterrupt:
        print("push_server: shutting down", flush=True)
    finally:
        if control is not None:
            control.shutdown()
        _shutdown(server)
    return 0


if __name__ == "__main__":
    sys.exit(main())
