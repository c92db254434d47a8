"""Rigid bodies of the structural model (section 2.2) and their link inertial parameters.

A body is a solid cylinder fixed to one link: mass (kg), centre (m, link frame), and
rotational inertia about its centre (kg m^2, link frame). Masses and positions may be
CasADi expressions of the design.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from codesign.records.arm import AXES


@dataclass(frozen=True)
class Body:
    label: str
    link: int
    mass: object          # kg (float or SX)
    com: object           # 3-vector, m, link frame
    inertia: object       # 3x3 about the COM, kg m^2, link frame
    axis: str = "z"       # cylinder axis in the link frame
    com0: tuple = (0.0, 0.0, 0.0)   # unit-reach COM: com = reach_scale * (com0 + wrist_position * com1)
    com1: tuple = (0.0, 0.0, 0.0)
    general_inertia: bool = False   # inertia is a full tensor, not a cylinder's about `axis`


def cylinder_inertia(mass, radius, length, axis):
    """Solid-cylinder inertia about its centre: m r^2/2 about its axis, m(3r^2 + L^2)/12 across."""
    axial = mass * radius ** 2 / 2
    transverse = mass * (3 * radius ** 2 + length ** 2) / 12
    diag = [transverse] * 3
    diag[AXES.index(axis)] = axial
    return ca.diag(ca.vertcat(*diag))


def link_parameters(bodies, link):
    """Mass (kg), first moment h = sum m c (kg m) and inertia about the link origin (kg m^2)."""
    m = 0
    h = ca.SX.zeros(3, 1)
    I = ca.SX.zeros(3, 3)
    for b in bodies:
        if b.link != link:
            continue
        c = ca.SX(b.com) if not isinstance(b.com, ca.SX) else b.com
        m = m + b.mass
        h = h + b.mass * c
        I = I + b.inertia + b.mass * (ca.dot(c, c) * ca.SX.eye(3) - c @ c.T)
    return m, h, I


def spatial_inertia_world(m, h, I_o, R):
    """6x6 inertia at the link origin for twists [v; w] in world axes (R: link -> world)."""
    hw = R @ h
    Sh = ca.vertcat(ca.horzcat(0, -hw[2], hw[1]), ca.horzcat(hw[2], 0, -hw[0]), ca.horzcat(-hw[1], hw[0], 0))
    Iw = R @ I_o @ R.T
    return ca.vertcat(ca.horzcat(m * ca.SX.eye(3), -Sh), ca.horzcat(Sh, Iw))
