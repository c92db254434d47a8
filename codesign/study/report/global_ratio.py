"""Global ratio (paper Figures 8a-8c, 9): M_gm, its structure-only and actuator-only variants and
R_100:1,HD against one gearing ratio on all six joints, and each technology's optimum."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from codesign.study.report.grids import BOUNDS, GRIDS, LABEL, REFERENCE_RATIO, TECHS, at_bound, point, ratio_grid
from codesign.study.report.optimum import curve_optimum
from codesign.study.report.style import COLOR, curve, log_ratio_axis, plt, styled


@dataclass(frozen=True, eq=False)
class GlobalRatio:
    sweep: pd.DataFrame            # table global_ratio_sweep (with in_bounds)
    optima: pd.DataFrame           # table global_ratio_optima, one row per technology
    reference: pd.Series           # the sweep row of HD 100:1 (M_gm_kg of the reference arm)

    @property
    def by_tech(self) -> pd.DataFrame:
        """optima indexed by technology."""
        return self.optima.set_index("technology")

    def designs(self) -> list:
        """[(technology, ratio, M_gm kg, is_reference)]: the HD 100:1 reference, then each
        technology's optimal global ratio (the designs the later analyses compare)."""
        opt = self.by_tech
        return [("hd", REFERENCE_RATIO, float(self.reference.M_gm_kg), True)] + \
            [(t, float(opt.loc[t].ratio_opt), float(opt.loc[t].M_gm_opt_kg), False) for t in TECHS]


def global_points(ctx):
    g = ctx.grid
    pts = []
    for t in TECHS:
        lo, hi = BOUNDS[t]
        rs = list(ratio_grid(t, g.n_global)) + [lo * f for f in g.beyond_factors if f < 1] + \
            [hi * f for f in g.beyond_factors if f > 1]
        pts += [point(t, r, ctx.spec, readings=ctx.readings) for r in rs]
    return pts + [point("hd", REFERENCE_RATIO, ctx.spec, readings=ctx.readings)]


def global_ratio(ctx) -> GlobalRatio:
    """The optimum is the sweep's grid minimum refined by Brent on the exact median; the
    metrics at the optimum come from the same evaluator."""
    with ctx.timed("global ratio (Figures 8, 9)"):
        df = ctx.sweep(GRIDS, global_points(ctx))
        df["in_bounds"] = [BOUNDS[t][0] * (1 - 1e-9) <= r <= BOUNDS[t][1] * (1 + 1e-9)
                           for t, r in zip(df.technology, df.ratio)]
        df = df.sort_values(["technology", "ratio"]).reset_index(drop=True)
        reference = df[(df.technology == "hd") & np.isclose(df.ratio, REFERENCE_RATIO)].iloc[0]
        opt = pd.DataFrame([_optimum_row(ctx, df, t) for t in TECHS])
        ctx.table("global_ratio_sweep", df)
        ctx.table("global_ratio_optima", opt)
        ctx.draw(_fig8, df, opt, reference)
        ctx.draw(_fig9, df, opt)
    return GlobalRatio(df, opt, reference)


def _optimum_row(ctx, df, t):
    d = df[(df.technology == t) & df.in_bounds].sort_values("ratio")
    k = int(np.argmin(d.M_gm_kg.values))
    res = curve_optimum(ctx, "global", t, d)
    r_, o = res["refine"], res["metrics"]
    beyond = df[(df.technology == t) & ~df.in_bounds]
    b_best = beyond.loc[beyond.M_gm_kg.idxmin()] if len(beyond) else None
    flat = d[d.M_gm_kg <= 1.005 * o["M_gm_kg"]].ratio      # ratios within 0.5 % of the optimum
    return {"technology": t, "ratio_opt": r_["ratio"], "M_gm_opt_kg": o["M_gm_kg"],
            "M_gm_structure_opt_kg": o["M_gm_structure_kg"], "M_gm_actuator_opt_kg": o["M_gm_actuator_kg"],
            "R_100_HD_opt": o["R_100_HD"], "safe_speed_opt_m_s": o["safe_speed_m_s"],
            "reachable_fraction_opt": o["reachable_fraction"], "MRM_opt_kg": o["MRM_kg"],
            "at_bound": at_bound(t, r_["ratio"]), "lower_bound": BOUNDS[t][0], "upper_bound": BOUNDS[t][1],
            "ratio_grid_min": float(d.ratio.values[k]), "M_gm_grid_min_kg": float(d.M_gm_kg.values[k]),
            "refine_source": r_["source"], "refine_evaluations": r_["nfev"],
            "ratio_within_0.5pct_lo": float(flat.min()) if len(flat) else r_["ratio"],
            "ratio_within_0.5pct_hi": float(flat.max()) if len(flat) else r_["ratio"],
            "best_beyond_bounds_ratio": None if b_best is None else b_best.ratio,
            "best_beyond_bounds_M_gm_kg": None if b_best is None else b_best.M_gm_kg,
            "beyond_bounds_improves": bool(b_best is not None and b_best.M_gm_kg < o["M_gm_kg"])}


@styled
def _fig8(ctx, df, opt, reference):
    fig, axs = plt().subplots(1, 3, figsize=(11, 3.6))
    cols = [("M_gm_kg", "M_gm_opt_kg", "(a) total: $M_{gm}$ (kg)"),
            ("M_gm_structure_kg", "M_gm_structure_opt_kg", "(b) structure only ($A = A_s$), $M_{gm}$ (kg)"),
            ("M_gm_actuator_kg", "M_gm_actuator_opt_kg", "(c) actuators only ($A = A_a$), $M_{gm}$ (kg)")]
    M_ref = reference.M_gm_kg
    for ax, (c, co, lab) in zip(axs, cols):
        for t in TECHS:
            x, y = curve(df, t, c)
            ax.plot(x, y, color=COLOR[t], label=LABEL[t])
            xb, yb = curve(df, t, c, False)
            ax.plot(xb, yb, "o", mfc="none", ms=3.5, color=COLOR[t])
            o = opt[opt.technology == t].iloc[0]
            ax.plot(o.ratio_opt, o[co], "*", ms=10, color=COLOR[t], mec="k", mew=0.5)
        log_ratio_axis(ax)
        ax.set_ylabel(lab)
    axs[2].set_yscale("log")
    axs[0].axhline(M_ref, color="k", ls=":", lw=0.8)
    axs[0].plot([], [], "*", color="0.5", mec="k", mew=0.5, ms=9, label="optimum (grid + Brent)")
    axs[0].plot([], [], "o", color="0.5", mfc="none", ms=3.5, label="outside the paper's bounds")
    axs[0].plot([], [], ":", color="k", lw=0.8, label=f"HD 100:1 reference, {M_ref:.2f} kg")
    top = df[df.in_bounds].M_gm_kg.max()
    axs[0].set_ylim(top=1.55 * top)
    axs[0].legend(loc="upper left", ncol=2, fontsize=6.8)
    axs[0].set_title("Figure 8a: M_gm against the global ratio")
    axs[1].set_title("Figure 8b: structural contribution")
    axs[2].set_title("Figure 8c: actuator-inertia contribution")
    fig.suptitle(f"UR5e, one gearing ratio on all six joints; median over {int(reference.n_poses):,} poses "
                 f"(stars: optimum with the total)", fontsize=9)
    ctx.figure("fig8_global_ratio", fig, "M_gm against the global gearing ratio (a), its structure-only (b) "
               "and actuator-only (c) variants; stars mark the optimum of the total, at which (b) and (c) are "
               "also evaluated; hollow circles lie outside the paper's bounds ([5, 200] MR, [50, 160] HD).")


@styled
def _fig9(ctx, df, opt):
    fig, ax = plt().subplots(figsize=(6.2, 3.8))
    for t in TECHS:
        x, y = curve(df, t, "R_100_HD")
        ax.plot(x, y, color=COLOR[t], label=LABEL[t])
        xb, yb = curve(df, t, "R_100_HD", False)
        ax.plot(xb, yb, "o", mfc="none", ms=3.5, color=COLOR[t])
        o = opt[opt.technology == t].iloc[0]
        ax.plot(o.ratio_opt, o.R_100_HD_opt, "*", ms=10, color=COLOR[t], mec="k", mew=0.5)
        off, ha = {"gen2": ((-8, -13), "right"), "gen3": ((-8, 6), "right")}.get(t, ((4, 5), "left"))
        ax.annotate(f"{o.R_100_HD_opt:.2f}× at {o.ratio_opt:.3g}:1", (o.ratio_opt, o.R_100_HD_opt),
                    textcoords="offset points", xytext=off, ha=ha, fontsize=7, color=COLOR[t])
    ax.axhline(1, color="k", lw=0.8)             # R = 1: no change against HD 100:1
    log_ratio_axis(ax)
    ax.set_ylabel("$R_{100:1,HD}$ (factor, ×)")
    ax.plot([], [], "*", color="0.5", mec="k", mew=0.5, ms=9, label="optimum")
    ax.legend(loc="upper left")
    ax.set_title("Figure 9: reflected-mass reduction factor against UR HD 100:1")
    ctx.figure("fig9_R_global_ratio", fig, "R_100:1,HD = M_gm(HD 100:1, unit reach) / M_gm (paper Eq 54, a "
               "factor: 2× halves the reflected mass) against the global ratio; stars: optima of M_gm.")
