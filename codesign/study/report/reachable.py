"""Reachable safe speed: the fraction of poses where the ISO safe speed (hands) is reachable under
the motor speed limits, against the global ratio (columns of the global-ratio sweep)."""
from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from codesign.study.report.global_ratio import GlobalRatio
from codesign.study.report.grids import LABEL, TECHS
from codesign.study.report.style import COLOR, log_ratio_axis, plt, styled

COLUMNS = ["technology", "ratio", "reachable_fraction", "median_reachable_speed_m_s",
           "median_achievable_safe_speed_m_s", "safe_speed_m_s", "region"]


@dataclass(frozen=True, eq=False)
class Reachable:
    table: pd.DataFrame            # table reachable_fraction


def reachable(ctx, global_ratio: GlobalRatio) -> Reachable:
    with ctx.timed("reachable safe speed"):
        g = global_ratio.sweep
        df = g[g.in_bounds][COLUMNS].reset_index(drop=True)
        ctx.table("reachable_fraction", df)
        ctx.draw(_fig_reachable, df, global_ratio.by_tech)
    return Reachable(df)


@styled
def _fig_reachable(ctx, df, opt):
    fig, axs = plt().subplots(1, 2, figsize=(10, 3.7))
    for t in TECHS:
        d = df[df.technology == t]
        axs[0].plot(d.ratio, 100 * d.reachable_fraction, color=COLOR[t], label=LABEL[t])
        axs[1].plot(d.ratio, d.median_achievable_safe_speed_m_s, color=COLOR[t], label=f"{LABEL[t]}: achievable")
        axs[1].plot(d.ratio, d.safe_speed_m_s, color=COLOR[t], ls=":", lw=0.9)
        o = opt.loc[t]
        axs[0].plot(o.ratio_opt, 100 * o.reachable_fraction_opt, "*", ms=10, color=COLOR[t], mec="k", mew=0.5)
    axs[1].plot([], [], ":", color="0.3", label="ISO safe speed at $M_{gm}$")
    for ax in axs:
        log_ratio_axis(ax)
    axs[0].set_ylabel("poses where the safe speed is reachable (%)")
    axs[1].set_ylabel("median over poses of min($v_{safe}$, $v_{reach}$) (m/s)")
    axs[0].legend()
    axs[1].legend(fontsize=6.5)
    axs[0].set_title("reachable fraction (stars: M_gm optima)")
    axs[1].set_title("median achievable safe speed")
    fig.suptitle("Motor speed limits (codesign/data/motors.toml) against the ISO/TS 15066 safe speed, "
                 "hands and fingers, transient", fontsize=9)
    ctx.figure("reachable_fraction", fig, "Fraction of poses where the end effector can reach the ISO safe "
               "speed along the worst collision direction under the motors' speed limits, and the median "
               "achievable safe speed, against the global ratio.")
