"""Arm data files: DH kinematics, published link data and the structural body model.

An arm is data (codesign/data/arms/*.toml); a variant arm is a new file, not new code.
Lengths in m, angles in rad, masses in kg, torques in N m, speeds in rad/s.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from codesign.records import urdf
from codesign.records.arm_data import (AXES, ActuatorMount, ArmData, ArmSampling, ChainJoint, Cylinder,  # noqa: F401
                                       Joint, Link, Wrist, parse_cylinder)
from codesign.records.fields import Fields, load_toml, package_data_path
from codesign.errors import DataError, InputError
from codesign.records.ros_frames import ros_to_dh, tensor_matrix

def _cylinder(f: Fields) -> Cylinder:
    c = parse_cylinder(f)
    f.reject_unknown()
    return c


# A mapped ROS centre of mass must match the DH-article one to this (m): both are published
# to 0.1 mm or better, so a larger gap means a wrong frame or a typing error.
ROS_COM_TOLERANCE = 1e-6


def _link_inertia(lf: Fields, path, joint: Joint, mass, com):
    """The published inertia about the COM (DH axes, kg m^2) from `inertia` (DH axes) or
    `ros_inertial` (ROS link frame, mapped by records.ros_frames), or None."""
    if lf.has("inertia") and lf.has("ros_inertial"):
        raise DataError(path, f"{lf.prefix}.inertia", "either inertia or ros_inertial, not both")
    if not (lf.has("inertia") or lf.has("ros_inertial")):
        return None
    if mass is None:
        raise DataError(path, f"{lf.prefix}.mass", "the published mass and com with a published inertia")
    if lf.has("inertia"):
        I = tensor_matrix(lf.vector("inertia", 6))
    else:
        rf = lf.sub("ros_inertial")
        c, I = ros_to_dh(joint.a, joint.alpha, rf.vector("cog"), rf.vector("rpy"), rf.vector("tensor", 6))
        rf.reject_unknown()
        gap = float(np.max(np.abs(c - np.array(com))))
        if gap > ROS_COM_TOLERANCE:
            raise DataError(path, f"{rf.prefix}.cog", f"a ROS COM that maps to com = {list(com)} in the DH "
                            f"frame (within {ROS_COM_TOLERANCE} m)", f"{list(rf.vector('cog'))}, which maps to "
                            f"{[round(float(x), 9) for x in c]} ({gap:.3g} m off)")
    return tuple(tuple(float(x) for x in row) for row in I)


def load_arm(path: str | Path | None = None) -> ArmData:
    """Read and validate an arm file. `path` None or a bare name ('ur5e') picks a packaged arm;
    a URDF arm is a placement file (records.urdf), or 'robot.urdf::placement.toml'."""
    if path is None:
        path = "ur5e"
    if urdf.is_urdf_arm(path):
        return urdf.load_urdf_arm(path)
    p = Path(path)
    if not p.suffix and not p.exists():
        p = package_data_path("arms", f"{path}.toml")
        if not p.exists():
            raise InputError(f"unknown arm {path!r}: no packaged arm of that name and no such file")
        if urdf.is_urdf_arm(p):            # a packaged URDF arm (panda): its placement file
            return urdf.load_urdf_arm(p)
    root = Fields(load_toml(p), p)
    name = root.string("name")
    source = root.string("source", "")
    reach = root.number("reach", positive=True)
    cal = root.sub("calibration")
    cal_tech = cal.string("technology")
    cal_ratio = cal.number("ratio", positive=True)
    cal.reject_unknown()
    joints = []
    jfs = root.table_list("joints")
    n = len(jfs)
    if n < 1:
        raise DataError(p, "joints", "at least one joint")
    for jf in jfs:
        joints.append(Joint(jf.number("a"), jf.number("d"), jf.number("alpha"),
                            jf.number("rated_torque", positive=True), jf.number("max_speed", positive=True)))
        jf.reject_unknown()
    links = []
    for lf in root.table_list("links", n):
        structure = _cylinder(lf.sub("structure"))
        mass = lf.number("mass", None, positive=True)
        com = lf.vector("com", 3, None)
        smass = lf.number("structure_mass", None, positive=True)
        scom = lf.vector("structure_com", 3, None)
        if (mass is None) != (com is None):
            raise DataError(p, f"{lf.prefix}.mass/com", "both published mass and com, or neither")
        if mass is None and (smass is None or scom is None):
            raise DataError(p, f"{lf.prefix}.structure_mass", "structure_mass and structure_com when no published mass/com")
        if mass is not None and (smass is not None or scom is not None):
            raise DataError(p, f"{lf.prefix}.structure_mass", "either published mass/com (calibrated) or structure_mass/com, not both")
        inertia = _link_inertia(lf, p, joints[len(links)], mass, com)
        links.append(Link(mass, com, structure, smass, scom, inertia))
        lf.reject_unknown()
    acts = []
    for af in root.table_list("actuators", n):
        link = af.number("link", integer=True)
        if not 0 <= link < n:
            raise DataError(p, f"{af.prefix}.link", f"an integer in [0, {n - 1}]", link)
        shape = parse_cylinder(af)
        acts.append(ActuatorMount(link, af.vector("position"), shape))
        af.reject_unknown()
    wrist = None
    if root.has("wrist"):
        wf = root.sub("wrist")
        wj = wf.raw("joints")
        if not (isinstance(wj, list) and wj and all(isinstance(j, int) and 1 <= j <= n for j in wj)):
            raise DataError(p, "wrist.joints", f"a non-empty list of joint numbers in 1..{n}", wj)
        host = wf.number("host_link", integer=True)
        if not 1 <= host < n or any(j - 1 < host for j in wj):
            raise DataError(p, "wrist.host_link", "a link before every wrist joint's carrying link", host)
        wrist = Wrist(tuple(wj), host, wf.vector("wrist_point"), wf.vector("elbow_point"),
                      wf.string("axis", choices=set(AXES)))
        wf.reject_unknown()
    root.reject_unknown()
    return ArmData(name, source, reach, tuple(joints), tuple(links), tuple(acts), wrist,
                   cal_tech, cal_ratio, str(p))
