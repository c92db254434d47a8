"""Workspace metrics of one design, with its reference, as a plain dict (the `evaluate` job).

This module is the one place where the reported metric set is assembled (`design_metrics`);
`evaluate`, the sweep runner and the solver all use it. The evaluators, samples and reference
values a run reuses are in the caller's `EvaluatorCache` (codesign.metric.evaluator_cache).
Units: kg, m/s, m, N m.
"""
from __future__ import annotations

# Light imports only: `codesign --help` reads DEFAULT_REGION here without loading numpy,
# casadi or the model (tests/test_cli_imports.py); the heavy ones are imported where used.
import sys

from codesign.records.design_point import DesignPoint, Payload, Setup, gather
from codesign.records.readings import Readings
from codesign.records.regions import DEFAULT_REGION  # noqa: F401  (public here too)
from codesign.metric.sampling import SampleSpec, applied_threshold


METRIC_SETS = ("all", "mass")


def design_metrics(ev, p, M_ref: float, payload_kg: float = 0.0, metrics: str = "all") -> dict:
    """The reported metrics of design p (exact medians and fractions over ev's sample; ev a
    codesign.metric.evaluator.WorkspaceEvaluator). metrics: "all", or "mass": M_gm and what follows
    from it (R_100:1,HD, the safe speed at M_gm), the mean of the maximal reflected mass and the
    design's own figures, from the mass program alone (a quarter of the report pass's time): no
    structure-only and actuator-only M_gm, no MRM, no per-pose speeds (reachable fraction, median
    speeds). The keys it leaves out are absent, not null."""
    # lazy: numpy/casadi, not for --help
    import numpy as np
    from codesign.model.safety import safe_speed
    if metrics not in METRIC_SETS:
        raise ValueError(f"design_metrics: metrics: expected one of {', '.join(METRIC_SETS)}, got {metrics!r}")
    model = ev.model
    if metrics == "mass":                  # the same m_max column as the report's (the same expression)
        per_pose = {"m_max": ev.masses(p)}
    else:
        per_pose = ev.report(p)            # every per-pose value below, one pass over the poses
    m = per_pose["m_max"]
    bad = int(np.count_nonzero(~np.isfinite(m)))
    if bad:     # kept in: the medians then say null in JSON rather than a number that hides them
        print(f"codesign: warning: the maximal reflected mass is not finite at {bad} of {m.size} poses of this "
              f"design; the metrics over the sample are then not finite (written null)", file=sys.stderr)
    M_gm = _median(m)
    hold = model.holding_torques(p, payload_kg)
    torques = np.asarray(p[model.layout.torques], dtype=float)
    out = {"M_gm_kg": M_gm}
    if metrics == "all":
        out.update({"M_gm_structure_kg": _median(per_pose["m_max_structure"]),
                    "M_gm_actuator_kg": _median(per_pose["m_max_actuator"]), "MRM_kg": float(per_pose["mrm"].mean())})
    out.update({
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
    })
    if ev.region is not None:
        sp = per_pose
        out.update({"region": ev.region.name,
                    "safe_speed_m_s": float(safe_speed(M_gm, ev.region, model.readings, ev.payload_kg))})
        if metrics == "all":
            out.update({
                "reachable_fraction": float(np.mean(sp["v_reach"] >= sp["v_safe"])),
                "median_reachable_speed_m_s": _median(sp["v_reach"]),
                "median_achievable_safe_speed_m_s": _median(sp["achievable"]),
            })
    return out


def _median(x) -> float:
    """np.median of the values x, bit for bit (the middle value, or the mean of the two middle
    values of an even count; NaN if any is NaN), without np.median's first-call import of
    numpy.ma (~20 ms of a warm `codesign evaluate`)."""
    # lazy: numpy ~0.15 s, not for --help
    import numpy as np
    x = np.asarray(x, dtype=float).ravel()
    if x.size == 0 or np.isnan(x).any():
        return float(np.median(x))              # numpy's own NaN (and its warning if empty)
    k = x.size // 2
    if x.size % 2:
        return float(np.partition(x, k)[k])
    part = np.partition(x, (k - 1, k))
    return float(np.mean(part[k - 1:k + 1]))    # np.median's own reduction of the two middle values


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


def evaluate(design: DesignPoint | str | tuple = "hd", *, region=DEFAULT_REGION, spec: SampleSpec = SampleSpec(),
             setup: Setup | None = None, payload: Payload | None = None, cache=None, **fields) -> dict:
    """Metrics of one fixed design on the pose sample.

    design: a DesignPoint (technologies, gear ratio(s) -, torques N m, reach m, wrist position),
    or the technologies alone (one name or one per joint); region: ISO/TS 15066 body region for
    the safe speed; spec: the pose sample; setup: the arm, catalogue and readings (Setup; the
    catalogue is the cache's if a cache is given, else the packaged one); payload: a payload
    held still (Payload: kg, and its centre in m, flange axes from the tool point), in the
    holding-torque margin and, under the reading speed_envelope = "pose_torque", in the
    per-pose joint speed limits; cache: the caller's EvaluatorCache (a fresh one for this call
    if None). fields: any field of the three objects as a keyword (ratio=, ratios=, torques=,
    reach=, wrist_position=, wrist_at_elbow=, arm=, catalogue=, readings=, payload_kg=,
    payload_com=), which replaces the object's.
    """
    # lazy: modules --help does not load
    from codesign.infra.provenance import versions
    from codesign.metric.evaluator_cache import EvaluatorCache, arm_record
    design, setup, payload = gather("evaluate", design, setup, payload, fields)
    if cache is None:
        # lazy: not loaded by --help (+3 modules)
        from codesign.records.catalogue import default_catalogue
        cache = EvaluatorCache(setup.catalogue or default_catalogue())
    cat, readings = cache.catalogue, setup.readings
    arm_data = arm_record(setup.arm)
    techs = tuple(cat.canonical(t) for t in design.per_joint(arm_data.n))        # outputs use one spelling
    reg = cat.region(region)
    ev = cache.evaluator(arm_data, techs, readings, design.wrist_delocalised, spec, reg.name, payload)
    model = ev.model
    p = design.vector(model.layout)
    res = {
        "arm": model.arm.name,
        "technologies": list(techs),
        "design": model.layout.describe(p),
    }
    res.update(design_metrics(ev, p, cache.reference_M_gm(arm_data, readings, spec), payload.mass_kg))
    res["payload_com_m"] = list(payload.com_m) if payload.com_m is not None else [0.0, 0.0, 0.0]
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
