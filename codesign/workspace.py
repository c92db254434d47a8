"""Workspace metrics of one design, with its reference, as a plain dict (the `evaluate` job).

Units: kg, m/s, m; every result records the sample, the readings and the versions.
"""
from __future__ import annotations

import platform
from functools import lru_cache

import casadi as ca
import numpy as np

from . import __version__
from .collision import region as get_region, safe_speed
from .evaluator import WorkspaceEvaluator
from .model import ArmModel
from .readings import DEFAULT_READINGS, Readings
from .sampling import SampleSpec, draw

DEFAULT_REGION = "hands_and_fingers"


def versions() -> dict:
    return {"codesign": __version__, "casadi": ca.__version__, "numpy": np.__version__,
            "python": platform.python_version()}


@lru_cache(maxsize=8)
def _sample(arm_path, spec: SampleSpec):
    return draw(ArmModel(arm_path), spec)


@lru_cache(maxsize=4)
def evaluator(arm_path, technologies: tuple, readings: Readings, wrist_delocalised: bool, spec: SampleSpec):
    """Compiled evaluator for one model configuration on one sample (cached in-process)."""
    model = ArmModel(arm_path, technologies, readings, wrist_delocalised)
    return WorkspaceEvaluator(model, _sample(arm_path, spec))


def reference_M_gm(arm_path, readings: Readings, spec: SampleSpec) -> float:
    """M_gm (kg) of the reference arm: the calibration technology at its ratio, unit reach."""
    ev = evaluator(arm_path, _calibration_techs(arm_path), readings, False, spec)
    return float(np.median(ev.masses(ev.model.design())))


@lru_cache(maxsize=8)
def _calibration_techs(arm_path):
    m = ArmModel(arm_path)
    return (m.arm.calibration_technology,) * m.n


def evaluate(technologies="hd", ratio=None, ratios=None, reach=None, wrist_at_elbow=False, wrist_position=None,
             torques=None, region=DEFAULT_REGION, spec: SampleSpec = SampleSpec(),
             readings: Readings = DEFAULT_READINGS, arm=None) -> dict:
    """Metrics of one fixed design on the pose sample.

    technologies: one name or one per joint; ratio / ratios: gearing (-); reach: m
    (default: the arm's own); wrist_at_elbow: delocalise the wrist actuators, placed at
    wrist_position (default 1 = elbow); torques: N m per joint; region: ISO/TS 15066 body
    region for the safe speed.
    """
    base = ArmModel(arm, "hd", readings)
    arm_path = base.arm.path
    techs = (technologies,) * base.n if isinstance(technologies, str) else tuple(technologies)
    reg = get_region(region)
    ev = evaluator(arm_path, techs, readings, bool(wrist_at_elbow), spec)
    model = ev.model
    reach_scale = 1.0 if reach is None else reach / model.arm.reach
    p = model.design(ratio=ratio, ratios=ratios, torques=torques, reach_scale=reach_scale,
                     wrist_position=wrist_position)
    m, mrm = ev.masses_and_mrm(p)
    M_gm = float(np.median(m))
    M_ref = reference_M_gm(arm_path, readings, spec)
    n = model.n
    return {
        "arm": model.arm.name,
        "technologies": list(techs),
        "design": {"gear_ratios": p[:n].tolist(), "torques_N_m": p[n:2 * n].tolist(),
                   "reach_m": float(reach_scale * model.arm.reach), "reach_scale": float(reach_scale),
                   "wrist_at_elbow": bool(wrist_at_elbow), "wrist_position": float(p[2 * n + 1])},
        "M_gm_kg": M_gm,
        "M_gm_structure_kg": float(np.median(ev.masses(p, "structure"))),
        "M_gm_actuator_kg": float(np.median(ev.masses(p, "actuator"))),
        "MRM_kg": float(mrm.mean()),
        "mean_max_reflected_mass_kg": float(m.mean()),
        "M_gm_reference_kg": M_ref,
        "R_100_HD": 1.0 - M_gm / M_ref,
        "region": reg.name,
        "safe_speed_m_s": float(safe_speed(M_gm, reg, readings)),
        "actuator_masses_kg": [float(x) for x in model.actuator_masses(p)],
        "actuator_output_inertias_kg_m2": [float(x) for x in model.actuator_inertias(p)],
        "n_poses": ev.n,
        "n_raw": ev.sample.n_raw,
        "filtered_fraction": ev.sample.filtered_fraction,
        "sample": {"n_raw": spec.n_raw, "seed": spec.seed, "ranges_rad": [list(r) for r in spec.ranges],
                   "det_threshold": spec.det_threshold},
        "readings": readings.as_dict(),
        "versions": versions(),
    }
