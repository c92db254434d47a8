"""The yardstick of every answer: the arm's reference design on the same sample, and what the body
region lets the design change.

`reference_metrics` evaluates the arm's reference design (its calibration technology at its
calibration ratio, HD 100:1 for the UR arms, at the arm's own reach and rated torques: Eq 54's
reference) with the same readings, body region, payload and pose sample as the design, and
`comparison` puts the two side by side (factor design/reference and difference). `region_effect`
says how much the body region's own effective mass m_H leaves to the design: under the ISO/TS 15066
reduced mass mu = m_R m_H / (m_R + m_H) the safe speed barely moves with m_R when m_H << m_R, and
it names the region where the design matters most. Units: kg, m/s, fractions.
"""
from __future__ import annotations

import numpy as np

# (result key, unit, what a person reads) of the compared metrics, in the order printed
COMPARED = (
    ("M_gm_kg", "kg", "M_gm"),
    ("M_gm_structure_kg", "kg", "M_gm, structure only"),
    ("M_gm_actuator_kg", "kg", "M_gm, actuators only"),
    ("MRM_kg", "kg", "MRM"),
    ("safe_speed_m_s", "m/s", "safe speed at M_gm"),
    ("reachable_fraction", "share of poses", "safe speed reachable"),
    ("median_achievable_safe_speed_m_s", "m/s", "median achievable safe speed"),
)
CAPPED_BELOW = 0.05      # "the region caps the safe speed": halving M_gm gains less than 5 %


def reference_design(model):
    """(technology, ratio) of the arm's reference design."""
    return model.arm.calibration_technology, float(model.arm.calibration_ratio)


def reference_metrics(arm, readings, sample, region, catalogue, payload_kg: float = 0.0,
                      payload_com=None) -> dict:
    """design_metrics of the arm's reference design on `sample` (a PoseSample), under `readings`,
    for the body region `region` (a BodyRegion), with the same payload (kg; centre m, flange axes).
    arm: an ArmData (or a path). Kept in the cache (`reference_metrics/`), keyed by the arm's files
    and the code, the readings, the poses, the region, the catalogue and the payload, so a warm
    run builds no evaluator for it; else the evaluator is built for this call and dropped (it
    holds the sample's pose data)."""
    # lazy: modules a warm evaluate does not load
    from codesign.infra.cache import cached_record, digest
    from codesign.metric.evaluator_cache import arm_record
    from codesign.metric.sampling import arm_key
    arm = arm_record(arm)
    com = None if payload_com is None else tuple(float(x) for x in payload_com)
    poses = sample.poses_digest()
    key = digest("reference_metrics", arm_key(arm), repr(readings), poses, sample.q.shape, sample.n_raw,
                 repr(region), catalogue.key, float(payload_kg), com)
    return cached_record("reference_metrics", key,
                         lambda: _reference_metrics(arm, readings, sample, region, catalogue, payload_kg, com))


def _reference_metrics(arm, readings, sample, region, catalogue, payload_kg, payload_com) -> dict:
    # lazy: numpy/casadi and modules a warm evaluate does not load
    from codesign.metric.evaluator import WorkspaceEvaluator
    from codesign.metric.workspace import design_metrics
    from codesign.model.arm_model import ArmModel
    model = ArmModel(arm, (arm.calibration_technology,) * arm.n, readings, False, catalogue=catalogue)
    ev = WorkspaceEvaluator(model, sample, region, payload_kg=payload_kg, payload_com=payload_com)
    p = model.design()
    M_ref = float(np.median(ev.masses(p)))
    out = design_metrics(ev, p, M_ref, payload_kg)
    out["design"] = model.layout.describe(p)
    out["technology"], out["gear_ratio"] = reference_design(model)
    return out


def comparison(metrics: dict, reference: dict) -> dict:
    """The `baseline` record of a result: the reference design, its metrics and, per compared metric
    present in both, design value, reference value, factor (design / reference) and difference
    (design - reference, in the metric's unit)."""
    rows = []
    for key, unit, label in COMPARED:
        a, b = metrics.get(key), reference.get(key)
        if a is None or b is None:
            continue
        rows.append({"metric": key, "label": label, "unit": unit, "design": float(a), "baseline": float(b),
                     "factor": float(a) / float(b) if b else None, "difference": float(a) - float(b)})
    d = reference["design"]
    return {"description": f"{reference['technology']} {reference['gear_ratio']:g}:1 on every joint, the arm's own "
                           f"reach ({d['reach_m']:.3g} m) and rated torques; same readings, region, payload and "
                           f"pose sample",
            "technology": reference["technology"], "gear_ratio": reference["gear_ratio"],
            "reach_m": d["reach_m"], "torques_N_m": list(d["torques_N_m"]),
            "metrics": {k: reference[k] for k, _, _ in COMPARED if k in reference},
            "comparison": rows}


def region_effect(M_gm_kg: float, region, catalogue, readings) -> dict:
    """How much the body region leaves to the design: the safe speed's gain (fraction) if M_gm were
    halved, in `region` and in every region of the catalogue, and whether the region's effective
    mass caps the safe speed (gain below CAPPED_BELOW). Evaluated with the model's own safe_speed."""
    # lazy: casadi, only when used
    from codesign.model.safety import safe_speed

    def gain(reg):
        return float(safe_speed(M_gm_kg / 2, reg, readings) / safe_speed(M_gm_kg, reg, readings)) - 1.0

    rows = sorted(({"region": r.name, "m_H_kg": r.m_H, "speed_gain_if_M_gm_halved": gain(r)}
                   for r in catalogue.regions.values()),
                  key=lambda row: (-round(row["speed_gain_if_M_gm_halved"], 12), row["region"]))
    here = gain(region)
    return {"region": region.name, "m_H_kg": region.m_H, "M_gm_kg": M_gm_kg,
            "speed_gain_if_M_gm_halved": here, "capped_by_region": here < CAPPED_BELOW,
            "matters_most": rows[0]["region"], "regions": rows}


def baseline_lines(baseline: dict, effect: dict | None) -> list[str]:
    """The console lines of the comparison and the region's effect (one shared wording for
    `solve` and `evaluate`)."""
    # lazy: infra.display (+2 modules), not loaded by a warm evaluate
    from codesign.infra.display import fmt
    out = [f"  against the reference design ({baseline['description']}):"]
    for r in baseline["comparison"]:
        if r["unit"] == "share of poses":
            d = f"{100 * r['design']:.1f} % vs {100 * r['baseline']:.1f} %  ({100 * r['difference']:+.1f} points)"
        else:
            d = (f"{fmt(r['design'])} vs {fmt(r['baseline'])} {r['unit']}  (x{r['factor']:.3f}, "
                 f"{r['difference']:+.3g} {r['unit']})")
        out.append(f"    {r['label']:<30s} {d}")
    if effect is not None:
        g = 100 * effect["speed_gain_if_M_gm_halved"]
        best = effect["regions"][0]
        if effect["capped_by_region"]:
            out.append(f"  the body region caps the safe speed: {effect['region']}'s effective mass "
                       f"{effect['m_H_kg']:g} kg is small against M_gm {effect['M_gm_kg']:.3g} kg, so halving M_gm "
                       f"would raise the safe speed by only {g:.1f} %; the design matters most for {best['region']} "
                       f"(m_H {best['m_H_kg']:g} kg: +{100 * best['speed_gain_if_M_gm_halved']:.1f} % if M_gm were halved)")
        else:
            out.append(f"  halving M_gm would raise the safe speed by {g:.1f} % ({effect['region']}, m_H "
                       f"{effect['m_H_kg']:g} kg); most for {best['region']} "
                       f"(+{100 * best['speed_gain_if_M_gm_halved']:.1f} %)")
    return out
