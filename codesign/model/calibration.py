"""Calibration of the structure bodies against the published link data (section 2.2).

At the calibration design (the arm's own technology and ratio, unit reach) each link's
structure body plus the actuators it carries reproduces the published link mass and centre
of mass; the structure is what remains after the calibration actuators are taken out.

Two readings make the unknown split between structure and actuator explicit (docs/model.md,
section Readings): `structure_share` keeps only that share of the residual as structure (the
arm becomes lighter than published), `calibration_actuator_mass_scale` scales the calibration
technology's actuator masses (the published link masses stay exact, the structure shrinks).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from codesign.errors import InputError
from codesign.model import actuator_laws as act
from codesign.records.arm import ArmData
from codesign.records.readings import Readings


@dataclass(frozen=True)
class Calibration:
    """Structure body of each link, calibrated against the published link data (s = 1)."""
    masses: tuple        # kg
    coms: tuple          # m, link frame
    reference_actuator_masses: tuple   # kg, calibration technology at its ratio


def calibrate(arm: ArmData, readings: Readings, catalogue) -> Calibration:
    tech = catalogue.get(arm.calibration_technology)
    k = readings.calibration_actuator_mass_scale
    ref = tuple(k * float(act.actuator_mass(tech, arm.calibration_ratio, act.indicated_torque(t, readings), readings,
                                            catalogue.laws)) for t in arm.rated_torques)
    shares = readings.structure_shares(arm.n)
    masses, coms = [], []
    for l, link in enumerate(arm.links, start=1):
        if link.mass is None:
            masses.append(link.structure_mass)
            coms.append(link.structure_com)
            continue
        carried = [(ref[j], np.array(a.position)) for j, a in enumerate(arm.actuators) if a.link == l]
        ms = link.mass - sum(m for m, _ in carried)
        if ms <= 0:
            raise InputError(f"{arm.path}: links[{l - 1}].mass: expected more than the carried calibration "
                             f"actuators' mass ({link.mass - ms:.4g} kg), got {link.mass}")
        c = (link.mass * np.array(link.com) - sum((m * p for m, p in carried), np.zeros(3))) / ms
        masses.append(ms * shares[l - 1])          # the residual's COM is kept for its share
        coms.append(tuple(float(x) for x in c))
    return Calibration(tuple(masses), tuple(coms), ref)
