"""Safe speed per body region: the ISO/TS 15066 safe speed at M_gm for every region, for HD 100:1 and
each technology at its optimum, under the ISO reduced-mass model and the paper's Eq 1."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from codesign.model.safety import safe_speed
from codesign.records.catalogue import default_catalogue
from codesign.study.report.global_ratio import GlobalRatio
from codesign.study.report.grids import LABEL, TECHS
from codesign.study.report.style import COLOR, plain_log_axis, plt, styled

COLLISION_MODELS = ("iso_reduced_mass", "paper_eq1")


@dataclass(frozen=True, eq=False)
class SafeSpeeds:
    table: pd.DataFrame            # table safe_speed_regions


def safe_speeds(ctx, global_ratio: GlobalRatio) -> SafeSpeeds:
    """Transient contact; v_safe(M_gm) is the function (model.safety.safe_speed) the sweep applies."""
    with ctx.timed("safe speed per body region"):
        designs = [("HD 100:1 (reference)" if ref else f"{LABEL[t]} at optimum", t, r, M)
                   for t, r, M, ref in global_ratio.designs()]
        rows = []
        for name, reg in default_catalogue().regions.items():
            for label, t, r, M in designs:
                row = {"region": name, "design": label, "technology": t, "ratio": r, "M_gm_kg": M,
                       "m_H_kg": reg.m_H, "k_N_per_m": reg.k,
                       "F_limit_transient_N": reg.force_limit("transient"),
                       "transient_limit_given": reg.F_transient is not None}
                for cm in COLLISION_MODELS:
                    row[f"safe_speed_{cm}_m_s"] = float(safe_speed(M, reg, ctx.readings_obj({"collision_model": cm}.items())))
                rows.append(row)
        df = ctx.table("safe_speed_regions", pd.DataFrame(rows))
        ctx.draw(_fig_safe, df, [d[0] for d in designs])
    return SafeSpeeds(df)


@styled
def _fig_safe(ctx, df, designs):
    regions = list(dict.fromkeys(df.region))
    fig, axs = plt().subplots(1, 2, figsize=(11, 5.2), sharey=True)
    colors = ["#999999"] + [COLOR[t] for t in TECHS]
    h = 0.8 / len(designs)
    y = np.arange(len(regions))
    for ax, cm, title in zip(axs, COLLISION_MODELS,
                             ("ISO/TS 15066 reduced mass", "paper's Eq 1 (inelastic impact, grounded spring)")):
        for k, (dname, c) in enumerate(zip(designs, colors)):
            d = df[df.design == dname].set_index("region").loc[regions]
            ax.barh(y + (k - (len(designs) - 1) / 2) * h, d[f"safe_speed_{cm}_m_s"], height=h, color=c, label=dname)
        ax.set_xscale("log")
        plain_log_axis(ax.xaxis, [0.05, 0.1, 0.2, 0.5, 1, 2, 5])
        ax.set_xlabel("safe speed at $M_{gm}$ (m/s), transient contact")
        ax.set_title(title)
    axs[0].set_yticks(y)
    axs[0].set_yticklabels([r.replace("_", " ") + ("*" if not df[df.region == r].transient_limit_given.iloc[0] else "")
                            for r in regions])
    axs[0].invert_yaxis()
    axs[1].legend(loc="upper right")
    fig.suptitle("Safe speed per ISO/TS 15066 body region at each technology's optimal global ratio "
                 "(* no transient limit in the standard: quasi-static limit used)", fontsize=9)
    ctx.figure("safe_speed_regions", fig, "ISO/TS 15066 safe speed at M_gm per body region, for the UR5e "
               "(HD 100:1) and each technology at its optimal global ratio, under both collision models.")
