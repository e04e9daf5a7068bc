#!/usr/bin/env python3
"""Mesh-free FR3 MJCF for franka-sim, generated from the fr3.urdf inside the franka-sim wheel.

franka-sim (MuJoCo backend) loads its physics model from ``$FR3_MJCF`` or, failing that,
downloads the Menagerie ``fr3_v2`` model through ``robot_descriptions`` -- which is not
possible offline. This script writes a model it accepts without any mesh:

* the wheel's ``franka_sim/models/fr3.urdf`` (the very URDF the sim serves to the client
  through ``GetRobotModel``, so the client's model -- franka-rs builds its own from it --
  has the same kinematics and inertias as the physics);
* every ``<visual>`` and ``<collision>`` removed (they name ``package://`` meshes that are
  not here). With no ``link*_collision`` geoms the sim's self-collision reflex is off;
* joint damping, armature and friction loss set on all seven joints (defaults: the
  Menagerie ``franka_fr3`` values, damping 1 N·m·s/rad, armature 0.1 kg·m², no friction
  loss), integrator ``implicitfast``, 1 ms step;
* ``link7``'s body frame moved to the flange (the URDF's ``link8``, 0.107 m along link7's
  z), with joint 7 placed 0.107 m below it on the same axis. The kinematics and dynamics
  are unchanged (joint 7 turns about that same line), but franka-sim reports ``O_T_EE``
  as the pose of the body ``link7``: with this shift ``O_T_EE`` is the flange pose, as on
  a real FR3 without a hand, and it agrees with the client's model (``Frame::Flange`` /
  ``Frame::EndEffector`` with ``F_T_EE`` = identity) instead of being 10.7 cm short.

The sim itself (``franka_sim.mujoco_franka_sim.build_model``) turns on gravity
compensation on every body and disables the actuators; nothing here needs to.

Usage: make_model.py [--out target/franka-model/fr3_nomesh.xml] [--urdf PATH]
                     [--damping 1.0] [--armature 0.1] [--frictionloss 0.0] [--no-check]
"""

import argparse
import os
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

#: Joint and body names franka-sim looks up (its prefix is inferred from "*joint1": here "").
JOINTS = ["joint%d" % i for i in range(1, 8)]
FLANGE_LINK = "link8"
EE_LINK = "link7"


def default_urdf() -> Path:
    import franka_sim

    return Path(franka_sim.__file__).resolve().parent / "models" / "fr3.urdf"


def strip_urdf(text: str, fusestatic: bool) -> str:
    """The URDF without visuals and collisions, with a <mujoco><compiler> clause."""
    root = ET.fromstring(text)
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    for element in root.findall("mujoco"):
        root.remove(element)
    mujoco_clause = ET.SubElement(root, "mujoco")
    ET.SubElement(
        mujoco_clause,
        "compiler",
        {
            "discardvisual": "true",
            "fusestatic": "true" if fusestatic else "false",
            "balanceinertia": "true",
            "angle": "radian",
        },
    )
    return ET.tostring(root, encoding="unicode")


def flange_offset(text: str) -> np.ndarray:
    """Translation link7 -> link8 from the URDF's fixed joint (0 0 0.107 on the FR3)."""
    root = ET.fromstring(text)
    for joint in root.iter("joint"):
        parent = joint.find("parent")
        child = joint.find("child")
        if parent is None or child is None:
            continue
        if parent.get("link") == EE_LINK and child.get("link") == FLANGE_LINK:
            origin = joint.find("origin")
            xyz = [float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()]
            rpy = [float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()]
            if any(abs(a) > 1e-9 for a in rpy) or abs(xyz[0]) > 1e-9 or abs(xyz[1]) > 1e-9:
                raise SystemExit("make_model: link7 -> link8 is not a pure z offset; not handled")
            return np.array(xyz)
    raise SystemExit("make_model: the URDF has no fixed joint link7 -> link8 (the flange)")


def rotate(quat, vec) -> np.ndarray:
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, np.asarray(vec, dtype=float), np.asarray(quat, dtype=float))
    return out


def find_joint(spec, name):
    for joint in spec.joints:
        if joint.name == name:
            return joint
    return None


def build(urdf_text: str, damping: float, armature: float, frictionloss: float) -> mujoco.MjSpec:
    spec = mujoco.MjSpec.from_string(strip_urdf(urdf_text, fusestatic=True))
    spec.modelname = "fr3_nomesh"
    spec.option.timestep = 0.001
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for name in JOINTS:
        joint = find_joint(spec, name)
        if joint is None:
            raise SystemExit("make_model: joint %r missing from the URDF" % name)
        joint.damping = damping
        joint.armature = armature
        joint.frictionloss = frictionloss

    # Move link7's frame to the flange; joint 7 stays where it was (same axis line).
    offset = flange_offset(urdf_text)
    link7 = spec.find_body(EE_LINK)
    if link7 is None:
        raise SystemExit("make_model: body %r missing" % EE_LINK)
    link7.pos = np.asarray(link7.pos) + rotate(link7.quat, offset)
    link7.ipos = np.asarray(link7.ipos) - offset
    joint7 = find_joint(spec, "joint7")
    joint7.pos = np.asarray(joint7.pos) - offset
    for child in (spec.find_body(FLANGE_LINK),):
        if child is not None:  # not fused yet: it now sits at link7's own origin
            child.pos = np.asarray(child.pos) - offset
    site = link7.add_site()
    site.name = "flange"
    return spec


def check(path: Path, urdf_text: str) -> None:
    """The written model loads, and link7's frame is the URDF flange for random q."""
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    for name in JOINTS:
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) < 0:
            raise SystemExit("make_model: check failed: no joint %s" % name)
    ee = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, EE_LINK)
    if ee < 0:
        raise SystemExit("make_model: check failed: no body link7")
    if model.nmesh:
        raise SystemExit("make_model: check failed: the model still has meshes")

    reference = mujoco.MjModel.from_xml_string(strip_urdf(urdf_text, fusestatic=False))
    ref_data = mujoco.MjData(reference)
    flange = mujoco.mj_name2id(reference, mujoco.mjtObj.mjOBJ_BODY, FLANGE_LINK)
    rng = np.random.default_rng(7)
    adr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in JOINTS]
    ref_adr = [reference.jnt_qposadr[mujoco.mj_name2id(reference, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in JOINTS]
    lo = model.jnt_range[[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in JOINTS], 0]
    hi = model.jnt_range[[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in JOINTS], 1]
    worst_p = worst_r = worst_m = 0.0
    for _ in range(20):
        q = rng.uniform(lo, hi)
        data.qpos[adr] = q
        ref_data.qpos[ref_adr] = q
        mujoco.mj_forward(model, data)
        mujoco.mj_forward(reference, ref_data)
        worst_p = max(worst_p, float(np.abs(data.xpos[ee] - ref_data.xpos[flange]).max()))
        worst_r = max(worst_r, float(np.abs(data.xmat[ee] - ref_data.xmat[flange]).max()))
        # Same rigid-body dynamics: joint-space mass matrices agree except for the armature.
        m = np.zeros((model.nv, model.nv))
        mr = np.zeros((reference.nv, reference.nv))
        mujoco.mj_fullM(model, m, data.qM)
        mujoco.mj_fullM(reference, mr, ref_data.qM)
        worst_m = max(worst_m, float(np.abs(m - np.diag(model.dof_armature) - (mr - np.diag(reference.dof_armature))).max()))
    # The MJCF writer keeps 6 significant digits of the inertias: ~1e-6 kg·m² is expected.
    if worst_p > 1e-9 or worst_r > 1e-9 or worst_m > 1e-5:
        raise SystemExit("make_model: check failed: flange pose off by %.3g m / %.3g, mass matrix by %.3g"
                         % (worst_p, worst_r, worst_m))
    print("make_model: checked %s: %d joints, no mesh, O_T_EE = URDF link8 (flange) to %.1e m, "
          "mass matrix = URDF + armature to %.1e kg·m²" % (path, model.njnt, worst_p, worst_m))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="target/franka-model/fr3_nomesh.xml")
    parser.add_argument("--urdf", default=None, help="default: franka_sim/models/fr3.urdf")
    parser.add_argument("--damping", type=float, default=1.0, help="N·m·s/rad, all joints")
    parser.add_argument("--armature", type=float, default=0.1, help="kg·m², all joints")
    parser.add_argument("--frictionloss", type=float, default=0.0, help="N·m, all joints")
    parser.add_argument("--no-check", action="store_true")
    args = parser.parse_args()

    urdf = Path(args.urdf) if args.urdf else default_urdf()
    urdf_text = urdf.read_text(encoding="utf-8")
    spec = build(urdf_text, args.damping, args.armature, args.frictionloss)
    spec.compile()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(out.suffix + ".tmp")
    tmp.write_text(spec.to_xml(), encoding="utf-8")
    os.replace(tmp, out)
    print("make_model: wrote %s from %s (damping %g, armature %g, frictionloss %g)"
          % (out, urdf, args.damping, args.armature, args.frictionloss))
    if not args.no_check:
        check(out, urdf_text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
