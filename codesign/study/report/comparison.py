"""Comparison with the paper: each qualitative statement of its abstract (and the bounds of section
2.7) checked against the numbers of this run, 'agrees' or 'differs', with the evidence."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from codesign.study.report.global_ratio import GlobalRatio
from codesign.study.report.grids import LABEL, TECHS
from codesign.study.report.per_joint import PerJoint
from codesign.study.report.reach import Reach
from codesign.study.report.wrist import Wrist


@dataclass(frozen=True, eq=False)
class PaperComparison:
    table: pd.DataFrame            # table paper_comparison: statement, verdict, criterion, evidence


def paper_comparison(ctx, global_ratio: GlobalRatio, wrist: Wrist, reach: Reach,
                     per_joint: PerJoint | None = None) -> PaperComparison:
    """per_joint adds the per-joint bound status to the evidence of (v)."""
    with ctx.timed("comparison with the paper"):
        rows = [_balance(global_ratio), _mr_high_ratios(global_ratio), _reach(reach, ctx.grid.reaches),
                _wrist(global_ratio, wrist), _bounds(global_ratio, wrist, per_joint)]
        df = ctx.table("paper_comparison", pd.DataFrame(rows))
    return PaperComparison(df)


def _balance(gr):
    """(i) structure-only falls with the ratio, actuator-only rises."""
    g, opt = gr.sweep, gr.by_tech
    ev, ok = [], True
    for t in TECHS:
        d = g[(g.technology == t) & g.in_bounds].sort_values("ratio")
        s_dec = float(np.mean(np.diff(d.M_gm_structure_kg.values) < 0))
        a_inc = float(np.mean(np.diff(d.M_gm_actuator_kg.values) > 0))
        ok &= s_dec >= 0.9 and a_inc >= 0.9
        ev.append(f"{LABEL[t]}: structure-only {d.M_gm_structure_kg.iloc[0]:.3g} -> {d.M_gm_structure_kg.iloc[-1]:.3g} kg "
                  f"({100 * s_dec:.0f} % of steps falling), actuator-only {d.M_gm_actuator_kg.iloc[0]:.3g} -> "
                  f"{d.M_gm_actuator_kg.iloc[-1]:.3g} kg ({100 * a_inc:.0f} % rising) over "
                  f"{d.ratio.iloc[0]:g}-{d.ratio.iloc[-1]:g}:1; at the optimum {opt.loc[t].ratio_opt:.3g}:1 "
                  f"structure {opt.loc[t].M_gm_structure_opt_kg:.3g} kg, actuators {opt.loc[t].M_gm_actuator_opt_kg:.3g} kg")
    return {"statement": "(i) safety is governed by the balance between the reflected mass of the structure "
            "and of the actuators' rotational inertia (structure-only falls with the ratio, actuator-only rises)",
            "verdict": "agrees" if ok else "differs",
            "criterion": "each technology: >= 90 % of grid steps with falling structure-only and rising actuator-only M_gm",
            "evidence": "; ".join(ev)}


def _mr_high_ratios(gr):
    """(ii) MR: high ratios with lower reflected mass than HD 100:1."""
    g, opt = gr.sweep, gr.by_tech
    ev, ok = [], True
    M_ref = float(gr.reference.M_gm_kg)
    for t in TECHS[1:]:
        d = g[(g.technology == t) & g.in_bounds].sort_values("ratio")
        hi = d[d.ratio >= 100]
        pos = d[d.R_100_HD > 1]           # Eq 54 factor: R > 1 is a lower M_gm than HD 100:1
        ok &= bool(len(hi)) and bool((hi.R_100_HD > 1).all())
        ev.append(f"{LABEL[t]}: R > 1 for ratios {pos.ratio.min():.3g}-{pos.ratio.max():.3g}:1 "
                  f"(R at >= 100:1 between {hi.R_100_HD.min():.2f}× and {hi.R_100_HD.max():.2f}×); "
                  f"optimum {opt.loc[t].ratio_opt:.3g}:1, R {opt.loc[t].R_100_HD_opt:.2f}×"
                  if len(pos) else f"{LABEL[t]}: R <= 1 everywhere")
    return {"statement": "(ii) MR actuators allow high gearing ratios while keeping a lower reflected mass "
            "than the UR5e's HD 100:1", "verdict": "agrees" if ok else "differs",
            "criterion": f"every MR technology has R_100:1,HD > 1, i.e. M_gm < M_gm(HD 100:1) = {M_ref:.3f} kg, "
                         f"at every swept ratio >= 100:1",
            "evidence": "; ".join(ev)}


def _reach(reach, reaches):
    """(iii) shorter reach benefits proportionally more."""
    ro = reach.optima
    r_lo, r_hi = min(reaches), max(reaches)
    ev, okB, okC = [], True, True
    for t in TECHS[1:]:
        a = ro[(ro.technology == t) & np.isclose(ro.reach_m, r_lo)].iloc[0]
        b = ro[(ro.technology == t) & np.isclose(ro.reach_m, r_hi)].iloc[0]
        okB &= a.benefit_vs_hd100_same_reach > b.benefit_vs_hd100_same_reach
        okC &= a.benefit_vs_hd_opt_same_reach > b.benefit_vs_hd_opt_same_reach
        ev.append(f"{LABEL[t]} at its optimal ratio ({a.ratio_opt:.3g}:1 at {r_lo:g} m, {b.ratio_opt:.3g}:1 at {r_hi:g} m): "
                  f"M_gm {a.M_gm_opt_kg:.3g} vs {b.M_gm_opt_kg:.3g} kg; factor against HD 100:1 of the same reach "
                  f"{a.factor_vs_hd100_same_reach:.2f}× vs {b.factor_vs_hd100_same_reach:.2f}×, against HD "
                  f"at its own optimum of the same reach {a.factor_vs_hd_opt_same_reach:.2f}× vs "
                  f"{b.factor_vs_hd_opt_same_reach:.2f}×; R_100:1,HD {a.R_100_HD_opt:.2f}× vs "
                  f"{b.R_100_HD_opt:.2f}×")
    h_lo = ro[(ro.technology == "hd") & np.isclose(ro.reach_m, r_lo)].iloc[0]
    h_hi = ro[(ro.technology == "hd") & np.isclose(ro.reach_m, r_hi)].iloc[0]
    ev.append(f"HD at its optimum: M_gm {h_lo.M_gm_opt_kg:.3g} kg at {r_lo:g} m vs {h_hi.M_gm_opt_kg:.3g} kg at {r_hi:g} m")
    return {"statement": "(iii) smaller robots (shorter reach) benefit proportionally more from MR actuators",
            "verdict": "agrees" if okB and okC else ("differs in part" if okB or okC else "differs"),
            "criterion": f"each MR technology at its optimal ratio: its reduction of M_gm against an HD arm of the same "
                         f"reach is larger at {r_lo:g} m than at {r_hi:g} m, both against HD 100:1 and against HD at "
                         f"its own optimal ratio (R_100:1,HD uses the 0.85 m reference, so it favours short arms by "
                         f"construction and is shown for information)",
            "evidence": "; ".join(ev)}


def _wrist(gr, wrist):
    """(iv) wrist at the elbow: lowers the reflected mass; MR benefits proportionally more."""
    opt, w = gr.by_tech, wrist.by_tech
    ev, okA = [], True
    for t in TECHS:
        okA &= w.loc[t].M_gm_reduction_vs_baseline > 0
        ev.append(f"{LABEL[t]}: M_gm at the optimum {w.loc[t].baseline_M_gm_opt_kg:.3g} -> {w.loc[t].M_gm_opt_kg:.3g} kg "
                  f"(-{100 * w.loc[t].M_gm_reduction_vs_baseline:.1f} %; ratio {w.loc[t].baseline_ratio_opt:.3g} -> "
                  f"{w.loc[t].ratio_opt:.3g}:1), structure-only {opt.loc[t].M_gm_structure_opt_kg:.3g} -> "
                  f"{w.loc[t].M_gm_structure_opt_kg:.3g} kg")
    okB = all(w.loc[t].benefit_vs_hd100_same_arm > w.loc[t].baseline_benefit_vs_hd100 for t in TECHS[1:])
    okC = all(w.loc[t].benefit_vs_hd_opt_same_arm > w.loc[t].baseline_benefit_vs_hd_opt for t in TECHS[1:])
    ev.append("MR factor M_gm(HD 100:1)/M_gm on the same arm, baseline -> wrist at elbow: " + ", ".join(
        f"{LABEL[t]} {w.loc[t].baseline_factor_vs_hd100:.2f}× -> {w.loc[t].factor_vs_hd100_same_arm:.2f}×"
        for t in TECHS[1:]))
    ev.append("against HD at its own optimum of the same arm: " + ", ".join(
        f"{LABEL[t]} {w.loc[t].baseline_factor_vs_hd_opt:.2f}× -> {w.loc[t].factor_vs_hd_opt_same_arm:.2f}×"
        for t in TECHS[1:]))
    return {"statement": "(iv) delocalising the wrist actuators to the elbow has a similar impact (it lowers "
            "the structural reflected mass, so MR actuators benefit proportionally more)",
            "verdict": "agrees" if okA and okB and okC else ("differs in part" if okA and (okB or okC) else "differs"),
            "criterion": "(A) M_gm at the optimum lower with the wrist at the elbow for every technology [" +
                         ("holds" if okA else "fails") + "]; (B) every MR technology's reduction against HD 100:1 "
                         "of the same arm larger with the wrist at the elbow [" + ("holds" if okB else "fails") +
                         "]; (C) the same against HD at its own optimum [" + ("holds" if okC else "fails") + "]",
            "evidence": "; ".join(ev)}


def _bounds(gr, wrist, per_joint):
    """(v) the bounds are practical limits: optima interior, nothing better beyond them."""
    opt, w = gr.by_tech, wrist.by_tech
    ev, ok = [], True
    for t in TECHS:
        o = opt.loc[t]
        ok &= (not o.at_bound) and not o.beyond_bounds_improves
        ev.append(f"{LABEL[t]}: optimum {o.ratio_opt:.4g}:1 in [{o.lower_bound:g}, {o.upper_bound:g}]"
                  f"{' (on the ' + o.at_bound + ' bound)' if o.at_bound else ' (interior)'}; best outside the "
                  f"bounds {o.best_beyond_bounds_M_gm_kg:.4g} kg at {o.best_beyond_bounds_ratio:.3g}:1 vs "
                  f"{o.M_gm_opt_kg:.4g} kg{' (better)' if o.beyond_bounds_improves else ' (not better)'}")
    ev.append("wrist at elbow optima: " + ", ".join(
        f"{LABEL[t]} {w.loc[t].ratio_opt:.4g}:1{' (' + w.loc[t].at_bound + ' bound)' if w.loc[t].at_bound else ''}"
        for t in TECHS))
    t3 = per_joint.table3 if per_joint is not None else None
    if t3 is not None and "joints_at_bound" in t3:
        ev.append("per-joint optima on a bound (joint, L/U): " + ", ".join(
            f"{LABEL[r.technology]} {r.joints_at_bound or 'none'}" for r in t3.itertuples()))
    return {"statement": "(v) the bounds [5, 200] (MR) and [50, 160] (HD) are practical limits; values "
            "beyond them gave no improvement", "verdict": "agrees" if ok else "differs",
            "criterion": "every global optimum interior (> 0.5 % from a bound) and no swept ratio outside the "
                         "bounds with a lower M_gm",
            "evidence": "; ".join(ev)}
