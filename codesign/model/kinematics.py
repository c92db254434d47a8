"""Forward kinematics and geometric Jacobians of a serial arm (CasADi SX).

Two descriptions of the same chain, with one interface (`frames`, `link_jacobian`):

- standard DH (the TOML arms): frame i is attached to link i (frame 0 is the base) and
  joint i turns about z_{i-1};
- joint origins and axes (URDF arms, records.arm.ChainJoint): frame i is URDF joint i's
  frame, T_i = T_{i-1} . origin_i(xyz, rotation) . Rot(axis_i, q_i); link i (the joint's child)
  is expressed in it and joint i turns about axis_i through its origin.

`scale` multiplies every length (reach scaling); it may be a symbol.
"""
from __future__ import annotations

import casadi as ca
import numpy as np


def dh_transform(theta, d, a, alpha):
    """Standard DH: Rz(theta) Tz(d) Tx(a) Rx(alpha), as a 4x4 SX matrix."""
    ct, st = ca.cos(theta), ca.sin(theta)
    ca_, sa = ca.cos(alpha), ca.sin(alpha)
    return ca.vertcat(
        ca.horzcat(ct, -st * ca_, st * sa, a * ct),
        ca.horzcat(st, ct * ca_, -ct * sa, a * st),
        ca.horzcat(0, sa, ca_, d),
        ca.horzcat(0, 0, 0, 1),
    )


def is_origin_chain(joints) -> bool:
    """True for joints described by URDF origins and axes (records.arm.ChainJoint)."""
    return bool(joints) and hasattr(joints[0], "axis")


def axis_rotation(axis, theta):
    """Rotation by theta (rad) about a unit axis (Rodrigues), 3x3 SX; exact zeros stay structural."""
    k = np.asarray(axis, dtype=float)
    K = ca.SX(np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]]))
    KK = ca.SX(np.outer(k, k) - np.eye(3))          # K^2 for a unit axis
    return ca.SX.eye(3) + ca.sin(theta) * K + (1 - ca.cos(theta)) * KK


def origin_transform(xyz, rotation, scale=1.0):
    """The fixed transform of a joint origin (xyz m, scaled; rotation 3x3), 4x4 SX."""
    R = ca.SX(np.asarray(rotation, dtype=float))
    t = scale * ca.SX(np.asarray(xyz, dtype=float))
    return ca.vertcat(ca.horzcat(R, t), ca.horzcat(ca.SX.zeros(1, 3), 1))


def _rotation4(R):
    return ca.vertcat(ca.horzcat(R, ca.SX.zeros(3, 1)), ca.horzcat(ca.SX.zeros(1, 3), 1))


def frames(joints, q, scale=1.0):
    """Homogeneous transforms base -> frame i, i = 0..n (DH rows or joint origins/axes)."""
    T = [ca.SX.eye(4)]
    if is_origin_chain(joints):
        for i, j in enumerate(joints):
            T.append(T[-1] @ origin_transform(j.xyz, j.rotation, scale) @ _rotation4(axis_rotation(j.axis, q[i])))
        return T
    for i, j in enumerate(joints):
        T.append(T[-1] @ dh_transform(q[i], j.d * scale, j.a * scale, j.alpha))
    return T


def joint_axes(T, joints=None):
    """Per joint i = 1..n: (a point on its axis, its unit direction), world coordinates."""
    n = len(T) - 1
    if joints is not None and is_origin_chain(joints):
        return [(T[i][:3, 3], T[i][:3, :3] @ ca.SX(np.asarray(joints[i - 1].axis, dtype=float)))
                for i in range(1, n + 1)]
    return [(T[i - 1][:3, 3], T[i - 1][:3, 2]) for i in range(1, n + 1)]


def link_jacobian(T, link, joints=None, point=None):
    """6 x n geometric Jacobian [v; w] (world-aligned) of the origin of frame `link`, or of
    `point` (3, world coordinates) on that link. joints: the arm's joints, needed for a
    joint-origin chain (default: DH)."""
    o = T[link][:3, 3] if point is None else point
    cols = []
    for i, (p_i, z) in enumerate(joint_axes(T, joints), start=1):
        if i <= link:
            cols.append(ca.vertcat(ca.cross(z, o - p_i), z))
        else:
            cols.append(ca.SX.zeros(6, 1))
    return ca.horzcat(*cols)


def tool_point(T, tool, scale=1.0):
    """World position of the tool point: `tool` (m, unit reach, frame n) or frame n's origin."""
    if tool is None:
        return T[-1][:3, 3]
    return (T[-1] @ ca.vertcat(scale * ca.SX(np.asarray(tool, dtype=float)), 1))[:3]
