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

Control port (``--control-port N``, 0 = any free port; 127.0.0.1 only), JSON over HTTP:
``GET /status``; ``POST /push`` (a push as above; ``t_s`` left out = now; ``clock`` defaults
to "connection" there); ``POST /clear``; ``POST /reflex`` ``{"error": "cartesian_reflex"}``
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


def load_script(path: str) -> List[Push]:
    with open(path, encoding="utf-8") as f:
        doc = json.load(f)
    items = doc.get("pushes", []) if isinstance(doc, dict) else doc
    if not isinstance(items, list):
        raise ValueError("%s: expected a list of pushes or {\"pushes\": [...]}" % path)
    return [Push.from_json(item, i + 1) for i, item in enumerate(items)]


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
        #: Rebound whole by other threads (HTTP), read here: no lock needed.
        self.pushes: Tuple[Push, ...] = tuple(pushes)
        self._wrench = np.zeros(6)  # force, torque (base frame) acting on the robot now
        self._point = np.zeros(3)   # where the force acts (K origin)
        self._fired = set()         # (push id, motion generation) whose reflex was raised
        self._jk = None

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

    def _current_push(self):
        """The wrench the script asks for now, and a reflex to raise (or None)."""
        force = np.zeros(3)
        torque = np.zeros(3)
        reflex = None
        active = []
        now = self.clock.read()
        if now is None:
            return force, torque, reflex, active
        conn_t, motion_t, motion_no = now
        for push in self.pushes:
            if push.clock == "connection":
                t = conn_t
            else:
                if motion_t is None or (push.motions and motion_no not in push.motions):
                    continue
                t = motion_t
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
        force, torque, reflex, active = self._current_push()
        rot_k, origin_k = self._k_frame()
        self._wrench = np.concatenate([force, torque])
        self._point = origin_k
        # The estimate, libfranka's sign: what the robot applies to the environment.
        o_f = -self._wrench
        k_f = np.concatenate([rot_k.T @ o_f[:3], rot_k.T @ o_f[3:]])
        if self._jk is None:
            self._jk = np.zeros((6, self.model.nv))
        jacp, jacr = self._jk[:3], self._jk[3:]
        mujoco.mj_jac(self.model, self.data, jacp, jacr, origin_k, self.ee_body_id)
        tau_ext = self._jk[:, self.arm_dofs_idx].T @ o_f
        snapshot = dict(self._state_snapshot)
        snapshot["O_F_ext_hat_K"] = [float(v) for v in o_f]
        snapshot["K_F_ext_hat_K"] = [float(v) for v in k_f]
        snapshot["tau_ext_hat_filtered"] = [float(v) for v in tau_ext]
        snapshot["push_active"] = active
        self._state_snapshot = snapshot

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
        clock.server = self

    def reset_state(self):
        super().reset_state()
        self.push_generation_base = self._motion_generation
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
            snap = sim.get_robot_state()
            self.reply(200, {
                "connected": bool(server.transmitting_state),
                "time_s": t[0] if t else None,
                "motion_time_s": t[1] if t else None,
                "motion": t[2] if t else None,
                "robot_mode": int(server.robot_state.state["robot_mode"]),
                "applied_wrench": sim.applied_wrench(),
                "O_F_ext_hat_K": snap.get("O_F_ext_hat_K"),
                "active_pushes": snap.get("push_active"),
                "pushes": [p.to_json() for p in sim.pushes],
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
                    push = Push.from_json(body, ident, default_clock="connection", now=now)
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
