"""Workspace metrics of one design, with its reference, as a plain dict (the `evaluate` job).

This module is the one place where the reported metric set is assembled (`design_metrics`)
and where compiled evaluators and samples are cached in-process; `evaluate`, the sweep
runner and the solver all use it. Units: kg, m/s, m, N m.
"""
from __future__ import annotations

from functools import lru_cache

# Light imports only: `codesign --help` reads DEFAULT_REGION here without loading numpy,
# casadi or the model (tests/test_cli_imports.py); the heavy ones are imported where used.
from codesign.records.catalogue import default_catalogue
from codesign.records.readings import DEFAULT_READINGS, Readings
from codesign.records.regions import DEFAULT_REGION  # noqa: F401  (public here too)
from codesign.metric.sampling import PoseSample, SampleSpec, applied_threshold


def _arm_key(arm_path) -> str:
    from pathlib import Path
    from codesign.infra.cache import digest
    from codesign.records.arm import load_arm
    from codesign.infra.provenance import code_fingerprint
    from codesign.records.urdf import is_urdf_arm
    if is_urdf_arm(arm_path):                 # a URDF arm: the URDF and the placement file
        return digest(*(Path(f).read_bytes() for f in load_arm(arm_path).files), code_fingerprint())
    return digest(Path(arm_path).read_bytes() if Path(arm_path).is_file() else str(arm_path), code_fingerprint())


@lru_cache(maxsize=4)
def sample(arm_path, spec: SampleSpec):
    """The pose sample of an arm (it depends only on the kinematics at unit reach); kept in
    the cache, keyed by the arm file, the sample settings and the package's code."""
    import numpy as np
    from codesign.infra.cache import cached_arrays, digest
    from codesign.metric.sampling import draw
    from codesign.model.arm_model import ArmModel
    from codesign.records.arm import load_arm
    arm = load_arm(arm_path)

    def compute():                    # the symbolic model only when the sample is not kept
        s = draw(ArmModel(arm), spec)
        return {"q": s.q, "det": s.det}
    a = cached_arrays("samples", digest(_arm_key(arm.path), spec.key()), compute,
                      valid=lambda a: all(np.isfinite(a[k]).all() for k in ("q", "det")))
    return PoseSample(a["q"], spec, int(spec.n_raw), a["det"])


@lru_cache(maxsize=4)
def evaluator(arm_path, technologies: tuple, readings: Readings, wrist_delocalised: bool, spec: SampleSpec,
              region_name: str | None = None, catalogue=None, payload_kg: float = 0.0, payload_com=None):
    """Compiled evaluator of one model configuration on one sample (cached in-process; each
    holds the sample's pose regressors, ~200 MiB at the default size, hence the small cache).
    catalogue: a records.catalogue.Catalogue (default: the packaged one); it is hashed by content.
    payload_kg (kg), payload_com (m, 3-tuple, flange axes from the tool point): the payload held
    against gravity in the joint speed limits of the reading speed_envelope = "pose_torque"."""
    from codesign.metric.evaluator import WorkspaceEvaluator
    from codesign.model.arm_model import ArmModel
    cat = catalogue or default_catalogue()
    model = ArmModel(arm_path, technologies, readings, wrist_delocalised, catalogue=cat)
    return WorkspaceEvaluator(model, sample(arm_path, spec), None if region_name is None else cat.region(region_name),
                              payload_kg=payload_kg, payload_com=payload_com)


@lru_cache(maxsize=16)
def reference_M_gm(arm_path, readings: Readings, spec: SampleSpec, catalogue=None) -> float:
    """M_gm (kg) of the reference arm: the calibration technology at its ratio, unit reach
    (Eq 54's M_gm,100:1,HD for the UR5e). Kept in the cache like the sample."""
    import numpy as np
    from codesign.infra.cache import cached_value, digest
    from codesign.records.arm import load_arm
    cat = catalogue or default_catalogue()
    arm = load_arm(arm_path)

    def compute():
        ev = evaluator(arm_path, (arm.calibration_technology,) * arm.n, readings, False, spec, None, catalogue)
        return float(np.median(ev.masses(ev.model.design())))
    return cached_value("reference_M_gm", digest(_arm_key(arm.path), repr(readings), spec.key(), cat.key), compute,
                        valid=lambda m: m > 0)          # a mass (kg)


def design_metrics(ev, p, M_ref: float, payload_kg: float = 0.0) -> dict:
    """The reported metrics of design p (exact medians and fractions over ev's sample; ev a
    codesign.metric.evaluator.WorkspaceEvaluator)."""
    import numpy as np
    from codesign.model.safety import safe_speed
    model = ev.model
    m, mrm = ev.masses_and_mrm(p)
    bad = int(np.count_nonzero(~np.isfinite(m)))
    if bad:     # kept in: the medians then say null in JSON rather than a number that hides them
        import sys
        print(f"codesign: warning: the maximal reflected mass is not finite at {bad} of {m.size} poses of this "
              f"design; the metrics over the sample are then not finite (written null)", file=sys.stderr)
    M_gm = float(np.median(m))
    hold = model.holding_torques(p, payload_kg)
    torques = np.asarray(p[model.layout.torques], dtype=float)
    out = {
        "M_gm_kg": M_gm,
        "M_gm_structure_kg": float(np.median(ev.masses(p, "structure"))),
        "M_gm_actuator_kg": float(np.median(ev.masses(p, "actuator"))),
        "MRM_kg": float(mrm.mean()),
        "mean_max_reflected_mass_kg": float(m.mean()),
        "M_gm_reference_kg": M_ref,
        # Eq 54: R_100:1,HD = M_gm,100:1,HD / M_gm, an improvement factor (> 1: less reflected
        # mass than the reference); the fractional reduction 1 - M_gm/M_gm,ref is kept apart.
        "R_100_HD": M_ref / M_gm,
        "M_gm_reduction": 1.0 - M_gm / M_ref,
        "actuator_masses_kg": [float(x) for x in model.actuator_masses(p)],
        "actuator_output_inertias_kg_m2": [float(x) for x in model.actuator_inertias(p)],
        # Does each joint's torque rating hold the arm (and payload) still at full reach?
        "holding_torques_N_m": hold.tolist(),
        "payload_kg": payload_kg,
        "torque_margin_min": float(np.min((torques - hold) / torques)),
        "nonfinite_poses": bad,
        **payload_record(ev.payload_kg, model.readings),
    }
    if ev.region is not None:
        sp = ev.speeds(p)
        out.update({
            "region": ev.region.name,
            "safe_speed_m_s": float(safe_speed(M_gm, ev.region, model.readings, ev.payload_kg)),
            "reachable_fraction": float(np.mean(sp["v_reach"] >= sp["v_safe"])),
            "median_reachable_speed_m_s": float(np.median(sp["v_reach"])),
            "median_achievable_safe_speed_m_s": float(np.median(sp["achievable"])),
        })
    return out


def payload_record(payload_kg: float, readings: Readings) -> dict:
    """The run's payload (kg: [task] payload_kg, else [constraints] payload_kg, or evaluate's
    --payload-kg) and whether it enters the effective mass of the safe speed (the reading
    payload_in_effective_mass, ISO/TS 15066 Annex A Eq A.4), in keys and in words."""
    inside = bool(readings.payload_in_effective_mass)
    if inside:
        words = (f"in the effective mass of the safe speed (reading payload_in_effective_mass = true: "
                 f"m_R = M_gm + {payload_kg:g} kg, ISO/TS 15066 Annex A)")
    else:
        words = ("not in the effective mass of the safe speed (the arm's reflected mass alone, as the paper; "
                 "--set payload_in_effective_mass=true adds it, ISO/TS 15066 Annex A)")
    return {"task_payload_kg": float(payload_kg), "payload_in_effective_mass": inside, "payload_effect": words}


def evaluate(technologies="hd", ratio=None, ratios=None, reach=None, wrist_at_elbow=False, wrist_position=None,
             torques=None, region=DEFAULT_REGION, spec: SampleSpec = SampleSpec(),
             readings: Readings = DEFAULT_READINGS, arm=None, catalogue=None, payload_kg: float = 0.0,
             payload_com=None) -> dict:
    """Metrics of one fixed design on the pose sample.

    technologies: one name or one per joint; ratio / ratios: gearing (-); reach: m
    (default: the arm's own); wrist_at_elbow: delocalise the wrist actuators, placed at
    wrist_position (default 1 = elbow); torques: N m per joint; region: ISO/TS 15066 body
    region for the safe speed; catalogue: a Catalogue (records.catalogue.load_catalogue),
    default the packaged one; payload_kg (kg) and payload_com (m, flange axes, from the tool
    point): a payload held still in the holding-torque margin and, under the reading
    speed_envelope = "pose_torque", in the per-pose joint speed limits.
    """
    from codesign.infra.provenance import versions
    from codesign.records.arm import load_arm
    payload_com = None if payload_com is None else tuple(float(x) for x in payload_com)
    wrist_at_elbow = bool(wrist_at_elbow or wrist_position is not None)
    cat = catalogue or default_catalogue()
    arm_data = load_arm(arm)
    arm_path = arm_data.path
    techs = (technologies,) * arm_data.n if isinstance(technologies, str) else tuple(technologies)
    techs = tuple(cat.canonical(t) for t in techs)        # outputs use one spelling
    reg = cat.region(region)
    ev = evaluator(arm_path, techs, readings, bool(wrist_at_elbow), spec, reg.name, cat, float(payload_kg), payload_com)
    model = ev.model
    p = model.layout.pack(ratio=ratio, ratios=ratios, torques=torques, reach=reach, wrist_position=wrist_position)
    res = {
        "arm": model.arm.name,
        "technologies": list(techs),
        "design": model.layout.describe(p),
    }
    res.update(design_metrics(ev, p, reference_M_gm(arm_path, readings, spec, cat), float(payload_kg)))
    res["payload_com_m"] = list(payload_com) if payload_com is not None else [0.0, 0.0, 0.0]
    res.update({
        "n_poses": ev.n,
        "n_raw": ev.sample.n_raw,
        "filtered_fraction": ev.sample.filtered_fraction,
        "sample": {"n_raw": spec.n_raw, "seed": spec.seed,
                   "ranges_rad": [list(r) for r in (spec.ranges if model.arm.sampling is None
                                                    else model.arm.sampling.ranges)],
                   "det_threshold": spec.det_threshold,
                   "det_threshold_applied_m3": applied_threshold(spec, model.arm.reach)},
        "readings": readings.as_dict(),
        "versions": versions(),
        "catalogue": {"sources": list(cat.sources), "key": cat.key},
    })
    return res
