"""Structure bodies from published link inertia tensors (reading structure_model =
"published_tensors").

The structure of a link is the published rigid body (mass, centre of mass, inertia about
it, DH frame) minus the bodies of the calibration actuators it carries (the calibration
technology at its ratio and the rated torques, housings as in the arm file): mass, first
moment and second moment about the link origin are subtracted exactly. What remains must be
a physical rigid body. Under reach scaling s (structure mass ~ s^e) the structure's second
moment of mass scales like the structure cylinder's: by s^2 along the cylinder axis and by
s^(e-1) across it (the radius law of the cylinder model), times the mass factor s^e.
Units: kg, m, kg m^2.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from codesign.errors import InputError
from codesign.records.arm import AXES, ArmData

# A body is physical when its principal moments are > 0 and obey the triangle inequality;
# deficits below this (kg m^2) are rounding in the published figures, not physics.
TOLERANCE = 1e-12


def cylinder_inertia_np(m, r, L, axis) -> np.ndarray:
    """Solid cylinder about its centre (kg m^2): m r^2/2 about its axis, m(3r^2 + L^2)/12 across."""
    d = np.full(3, m * (3 * r * r + L * L) / 12)
    d[AXES.index(axis)] = m * r * r / 2
    return np.diag(d)


def _about_origin(m, c, I_c):
    c = np.asarray(c, dtype=float)
    return I_c + m * (c @ c * np.eye(3) - np.outer(c, c))


@dataclass(frozen=True)
class StructureBody:
    mass: float            # kg
    com: tuple             # m, link frame
    inertia: np.ndarray    # kg m^2 about the COM, link axes


def check_physical(I, where: str):
    """Raise InputError unless I (kg m^2) is positive definite and obeys the triangle inequality."""
    lam = np.linalg.eigvalsh((I + I.T) / 2)
    if lam[0] <= TOLERANCE:
        raise InputError(f"{where}: not a physical rigid body: smallest principal moment of inertia "
                         f"{lam[0]:.4g} kg m^2 (expected > 0)")
    deficit = lam[2] - lam[0] - lam[1]
    if deficit > TOLERANCE:
        raise InputError(f"{where}: not a physical rigid body: principal moments {', '.join(f'{x:.4g}' for x in lam)} "
                         f"kg m^2 break the triangle inequality by {deficit:.4g} kg m^2 (largest > sum of the others)")


def structure_bodies(arm: ArmData, reference_actuator_masses) -> tuple:
    """Per link, the structure body: published body minus the carried calibration actuators."""
    out = []
    for l, link in enumerate(arm.links, start=1):
        where = f"{arm.path}: links[{l - 1}] (structure_model = published_tensors)"
        if link.inertia is None:
            raise InputError(f"{where}: the arm file gives no published inertia for this link "
                             f"(inertia or ros_inertial); use structure_model = \"cylinders\"")
        if link.mass is None:                  # the link's inertial is the structure itself (URDF add_actuators)
            out.append(StructureBody(float(link.structure_mass), tuple(link.structure_com),
                                     np.array(link.inertia, dtype=float)))
            continue
        m, h = link.mass, link.mass * np.array(link.com)
        I_o = _about_origin(link.mass, link.com, np.array(link.inertia))
        for j, mount in enumerate(arm.actuators):
            if mount.link != l:
                continue
            ma = float(reference_actuator_masses[j])
            m -= ma
            h = h - ma * np.array(mount.position)
            I_o = I_o - _about_origin(ma, mount.position,
                                      cylinder_inertia_np(ma, mount.shape.radius, mount.shape.length, mount.shape.axis))
        if not m > 0:
            raise InputError(f"{where}: not a physical rigid body: mass {m:.4g} kg after removing the carried "
                             f"calibration actuators (published {link.mass} kg)")
        c = h / m
        I_c = I_o - m * (c @ c * np.eye(3) - np.outer(c, c))
        check_physical(I_c, where)
        out.append(StructureBody(float(m), tuple(float(x) for x in c), (I_c + I_c.T) / 2))
    return tuple(out)


def scaled_inertia(body: StructureBody, axis: str, s, e: float):
    """Inertia (kg m^2, CasADi) of the structure body at reach scale s (float or SX)."""
    I = body.inertia
    S = np.trace(I) / 2 * np.eye(3) - I                 # second moment of mass, sum m r r^T
    k = AXES.index(axis)
    f = [s ** ((e - 1) / 2)] * 3
    f[k] = s
    D = ca.diag(ca.vertcat(*f))
    Ss = (s ** e) * (D @ ca.DM(S) @ D)
    return ca.trace(Ss) * ca.DM.eye(3) - Ss
