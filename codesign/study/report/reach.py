"""Reach (paper Figure 10): R_100:1,HD over reach x global ratio per technology (reference: HD
100:1 at the UR5e's own reach), and the optimal ratio at each reach."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from codesign.study.report.grids import BOUNDS, GRIDS, LABEL, REFERENCE_RATIO, TECHS, point, ratio_grid
from codesign.study.report.optimum import parabolic_min
from codesign.study.report.style import log_ratio_axis, plt, styled


@dataclass(frozen=True, eq=False)
class Reach:
    sweep: pd.DataFrame            # table reach_map
    optima: pd.DataFrame           # table reach_optima, one row per (technology, reach)


def reach_points(ctx):
    pts = []
    for t in TECHS:
        rs = sorted(list(ratio_grid(t, ctx.grid.n_reach_ratios)) + ([REFERENCE_RATIO] if t == "hd" else []))
        # M_gm alone (the map and its optima read nothing else): the mass program, not the report pass
        pts += [point(t, r, ctx.spec, reach=R, readings=ctx.readings, metrics="mass")
                for R in ctx.grid.reaches for r in rs]
    return pts


def reach_map(ctx) -> Reach:
    """Optimum at each reach: grid minimum + parabola in log ratio (no new evaluations)."""
    with ctx.timed("reach map (Figure 10)"):
        df = ctx.sweep(GRIDS, reach_points(ctx)).sort_values(["technology", "reach", "ratio"]).reset_index(drop=True)
        hd100 = df[(df.technology == "hd") & np.isclose(df.ratio, REFERENCE_RATIO)].set_index("reach").M_gm_kg
        df["M_gm_hd100_same_reach_kg"] = df.reach.map(hd100)
        df["benefit_vs_hd100_same_reach"] = 1 - df.M_gm_kg / df.M_gm_hd100_same_reach_kg
        df["factor_vs_hd100_same_reach"] = df.M_gm_hd100_same_reach_kg / df.M_gm_kg     # Eq 54 form
        rows = []
        for t in TECHS:
            for R in ctx.grid.reaches:
                d = df[(df.technology == t) & np.isclose(df.reach, R)].sort_values("ratio")
                r, M, where = parabolic_min(d.ratio.values, d.M_gm_kg.values)
                M_ref = float(d.M_gm_reference_kg.iloc[0])
                rows.append({"technology": t, "reach_m": R, "ratio_opt": r, "M_gm_opt_kg": M,
                             "R_100_HD_opt": M_ref / M, "where": where,      # Eq 54
                             "M_gm_hd100_same_reach_kg": float(hd100.loc[d.reach.iloc[0]]),
                             "benefit_vs_hd100_same_reach": 1 - M / float(hd100.loc[d.reach.iloc[0]]),
                             "factor_vs_hd100_same_reach": float(hd100.loc[d.reach.iloc[0]]) / M})
        opt = pd.DataFrame(rows)
        hd_opt = opt[opt.technology == "hd"].set_index("reach_m").M_gm_opt_kg
        opt["M_gm_hd_opt_same_reach_kg"] = opt.reach_m.map(hd_opt)
        opt["benefit_vs_hd_opt_same_reach"] = 1 - opt.M_gm_opt_kg / opt.M_gm_hd_opt_same_reach_kg
        opt["factor_vs_hd_opt_same_reach"] = opt.M_gm_hd_opt_same_reach_kg / opt.M_gm_opt_kg
        ctx.table("reach_map", df)
        ctx.table("reach_optima", opt)
        ctx.draw(_fig10, df, opt)
    return Reach(df, opt)


@styled
def _fig10(ctx, df, opt):
    # lazy: matplotlib (~0.2 s), only for figures
    from matplotlib.colors import TwoSlopeNorm
    fig, axs = plt().subplots(1, 4, figsize=(13, 3.6), sharey=True)
    vals = df.R_100_HD.values               # Eq 54 factor; 1 = no change against the reference
    vmin = min(vals.min(), 0.95)
    norm = TwoSlopeNorm(vcenter=1.0, vmin=vmin, vmax=max(vals.max(), 1.05))
    for ax, t in zip(axs, TECHS):
        d = df[df.technology == t]
        rs = np.sort(d.ratio.unique())
        Rs = np.sort(d.reach.unique())
        Z = d.pivot(index="reach", columns="ratio", values="R_100_HD").loc[Rs, rs].values
        # cell edges: midpoints in log ratio and in reach, half a cell beyond the ends
        lx = np.log(rs)
        ex = np.exp(np.concatenate([[lx[0] - (lx[1] - lx[0]) / 2], (lx[1:] + lx[:-1]) / 2, [lx[-1] + (lx[-1] - lx[-2]) / 2]]))
        ey = np.concatenate([[Rs[0] - (Rs[1] - Rs[0]) / 2], (Rs[1:] + Rs[:-1]) / 2, [Rs[-1] + (Rs[-1] - Rs[-2]) / 2]])
        pc = ax.pcolormesh(ex, ey, Z, cmap="RdBu", norm=norm, shading="flat")
        if np.nanmin(Z) < 1 < np.nanmax(Z):
            ax.contour(rs, Rs, Z, levels=[1.0], colors="k", linewidths=0.8)
        o = opt[opt.technology == t]
        ax.plot(o.ratio_opt, o.reach_m, "w*-", ms=7, mec="k", mew=0.5, lw=1, label="optimal ratio at each reach")
        ax.axhline(0.85, color="k", ls=":", lw=0.8)
        log_ratio_axis(ax)
        ax.set_xlim(ex[0], ex[-1])
        ax.set_title(f"{LABEL[t]} (ratio bounds {BOUNDS[t][0]:g}-{BOUNDS[t][1]:g})")
    axs[0].set_ylabel("reach (m); dotted: UR5e 0.85 m")
    axs[0].legend(loc="lower left", fontsize=6.5)
    cb = fig.colorbar(pc, ax=axs, shrink=0.9)
    cb.set_label("$R_{100:1,HD}$ (factor, ×)   (reference: HD 100:1 at 0.85 m)")
    fig.suptitle("Figure 10: reflected-mass reduction factor over reach x global ratio (black line: R = 1)",
                 fontsize=9)
    ctx.figure("fig10_reach_map", fig, "R_100:1,HD = M_gm(HD 100:1, 0.85 m) / M_gm (Eq 54, a factor; colour "
               "scale centred at 1, no change) over reach (0.5-1.3 m, all lengths scaled, structure mass ~ s) "
               "and the global ratio, one panel per technology; the reference is the UR5e (HD 100:1) at its own "
               "0.85 m reach; white stars: optimal ratio at each reach (grid + parabola).")
