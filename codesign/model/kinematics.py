"""Forward kinematics and geometric Jacobians of a standard-DH serial arm (CasADi SX).

Frame i is attached to link i (frame 0 is the base); joint i turns about z_{i-1}.
`scale` multiplies every DH length (reach scaling); it may be a symbol.
"""
from __future__ import annotations

import casadi as ca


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


def frames(joints, q, scale=1.0):
    """Homogeneous transforms base -> frame i, i = 0..n."""
    T = [ca.SX.eye(4)]
    for i, j in enumerate(joints):
        T.append(T[-1] @ dh_transform(q[i], j.d * scale, j.a * scale, j.alpha))
    return T


def link_jacobian(T, link):
    """6 x n geometric Jacobian [v; w] of the origin of frame `link` (world-aligned)."""
    n = len(T) - 1
    o = T[link][:3, 3]
    cols = []
    for i in range(1, n + 1):
        if i <= link:
            z = T[i - 1][:3, 2]
            cols.append(ca.vertcat(ca.cross(z, o - T[i - 1][:3, 3]), z))
        else:
            cols.append(ca.SX.zeros(6, 1))
    return ca.horzcat(*cols)
