"""Wrist at the elbow (paper Figure 11): the global-ratio curves with the three wrist actuators
delocalised to the elbow, against the baseline arm of the global-ratio analysis."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from codesign.study.report.global_ratio import GlobalRatio
from codesign.study.report.grids import GRIDS, LABEL, REFERENCE_RATIO, TECHS, at_bound, point, ratio_grid
from codesign.study.report.optimum import curve_optimum
from codesign.study.report.style import COLOR, curve, log_ratio_axis, plt, styled


@dataclass(frozen=True, eq=False)
class Wrist:
    sweep: pd.DataFrame            # table wrist_sweep
    optima: pd.DataFrame           # table wrist_optima, one row per technology

    @property
    def by_tech(self) -> pd.DataFrame:
        return self.optima.set_index("technology")


def wrist_points(ctx):
    return [point(t, r, ctx.spec, wrist_position=1.0, readings=ctx.readings)
            for t in TECHS for r in ratio_grid(t, ctx.grid.n_wrist)] + \
        [point("hd", REFERENCE_RATIO, ctx.spec, wrist_position=1.0, readings=ctx.readings)]


def wrist_at_elbow(ctx, global_ratio: GlobalRatio) -> Wrist:
    """Optima by grid + Brent as for the baseline; the baseline optima come from global_ratio."""
    base = global_ratio.by_tech
    with ctx.timed("wrist at elbow (Figure 11)"):
        df = ctx.sweep(GRIDS, wrist_points(ctx)).sort_values(["technology", "ratio"]).reset_index(drop=True)
        df["in_bounds"] = True
        hd100w = df[(df.technology == "hd") & np.isclose(df.ratio, REFERENCE_RATIO)].iloc[0]
        out = []
        for t in TECHS:
            d = df[df.technology == t].sort_values("ratio")
            res = curve_optimum(ctx, "wrist", t, d, wrist=True)
            r_, o = res["refine"], res["metrics"]
            b = base.loc[t]
            out.append({"technology": t, "ratio_opt": r_["ratio"], "M_gm_opt_kg": o["M_gm_kg"],
                        "M_gm_structure_opt_kg": o["M_gm_structure_kg"], "M_gm_actuator_opt_kg": o["M_gm_actuator_kg"],
                        "R_100_HD_opt": o["R_100_HD"], "refine_source": r_["source"], "at_bound": at_bound(t, r_["ratio"]),
                        "baseline_ratio_opt": b.ratio_opt, "baseline_M_gm_opt_kg": b.M_gm_opt_kg,
                        "baseline_R_100_HD_opt": b.R_100_HD_opt,
                        "M_gm_reduction_vs_baseline": 1 - o["M_gm_kg"] / b.M_gm_opt_kg,
                        "M_gm_hd100_wrist_kg": hd100w.M_gm_kg,
                        "benefit_vs_hd100_same_arm": 1 - o["M_gm_kg"] / hd100w.M_gm_kg,
                        "baseline_benefit_vs_hd100": 1 - b.M_gm_opt_kg / global_ratio.reference.M_gm_kg,
                        # the same comparisons as Eq 54 factors
                        "factor_vs_hd100_same_arm": hd100w.M_gm_kg / o["M_gm_kg"],
                        "baseline_factor_vs_hd100": global_ratio.reference.M_gm_kg / b.M_gm_opt_kg})
        opt = pd.DataFrame(out)
        hw, hb = opt.set_index("technology").M_gm_opt_kg["hd"], base.loc["hd"].M_gm_opt_kg
        opt["benefit_vs_hd_opt_same_arm"] = 1 - opt.M_gm_opt_kg / hw
        opt["baseline_benefit_vs_hd_opt"] = 1 - opt.baseline_M_gm_opt_kg / hb
        opt["factor_vs_hd_opt_same_arm"] = hw / opt.M_gm_opt_kg
        opt["baseline_factor_vs_hd_opt"] = hb / opt.baseline_M_gm_opt_kg
        ctx.table("wrist_sweep", df)
        ctx.table("wrist_optima", opt)
        ctx.draw(_fig11, df, opt, global_ratio.sweep)
    return Wrist(df, opt)


@styled
def _fig11(ctx, df, opt, base):
    fig, axs = plt().subplots(1, 4, figsize=(13, 3.5))
    cols = [("M_gm_kg", "M_gm_opt_kg", "$M_{gm}$ (kg)", False), ("M_gm_structure_kg", "M_gm_structure_opt_kg",
            "structure only, $M_{gm}$ (kg)", False), ("M_gm_actuator_kg", "M_gm_actuator_opt_kg",
            "actuators only, $M_{gm}$ (kg)", True), ("R_100_HD", "R_100_HD_opt", "$R_{100:1,HD}$ (factor, ×)", False)]
    for ax, (c, co, lab, logy) in zip(axs, cols):
        s = 1
        for t in TECHS:
            d = df[df.technology == t]
            ax.plot(d.ratio, s * d[c], color=COLOR[t], label=f"{LABEL[t]}, wrist at elbow")
            x, y = curve(base, t, c)
            ax.plot(x, s * y, color=COLOR[t], ls="--", lw=0.8, alpha=0.8)
            o = opt[opt.technology == t].iloc[0]
            ax.plot(o.ratio_opt, s * o[co], "*", ms=10, color=COLOR[t], mec="k", mew=0.5)
        log_ratio_axis(ax)
        ax.set_ylabel(lab)
        if logy:
            ax.set_yscale("log")
    axs[3].axhline(1, color="k", lw=0.8)         # R = 1: no change against HD 100:1
    axs[0].plot([], [], "--", color="0.4", lw=0.8, label="wrist actuators at the wrist (baseline)")
    axs[0].legend(loc="upper right", fontsize=6.5)
    fig.suptitle("Figure 11: UR5e with the three wrist actuators at the elbow (wrist_position = 1); "
                 "stars: optima", fontsize=9)
    ctx.figure("fig11_wrist_at_elbow", fig, "M_gm, its structure-only and actuator-only variants and R_100:1,HD "
               "(Eq 54 factor M_gm(HD 100:1)/M_gm) against the global ratio with the wrist actuators delocalised to the elbow (solid), against the "
               "baseline arm (dashed); stars: optima with the wrist at the elbow.")
