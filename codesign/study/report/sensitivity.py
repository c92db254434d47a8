"""Sensitivity: optimal global ratio, M_gm and R_100:1,HD at it (and the hands safe speed), per
technology, under each reading and uncertain modelling choice (sensitivity_rows).

A technology whose reflected-mass model and sample are unchanged by a row is not re-swept (its
curve is the default one; R uses the row's reference). Otherwise a window of points around the
default optimum is swept (extended while the minimum sits on a window edge inside the bounds)
and the optimum is the parabolic refinement of the window minimum; the default row uses the
same procedure, so rows compare like with like.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from codesign.model.safety import safe_speed
from codesign.records.catalogue import default_catalogue
from codesign.study.report.global_ratio import GlobalRatio
from codesign.study.report.grids import BOUNDS, GRIDS, LABEL, REGION, TECHS, at_bound, point
from codesign.study.report.optimum import parabolic_min
from codesign.study.report.reach import Reach
from codesign.study.report.sensitivity_rows import model_signature, sensitivity_rows
from codesign.study.report.style import COLOR, log_ratio_axis, plain_log_axis, plt, spans_decades, styled

SENS = GRIDS               # same folder: windows reuse grid points where they coincide
R_MOVE_PCT = 10.0          # an R factor changing by more than this (relative, %) "moves" a conclusion


@dataclass(frozen=True, eq=False)
class Sensitivity:
    table: pd.DataFrame            # table sensitivity
    summary: pd.DataFrame          # table sensitivity_summary


@dataclass(frozen=True, eq=False)
class _Plan:
    rows: list                     # SensitivityRow, in table order
    sweep: dict                    # (row, tech) -> True when that pair is swept
    windows: dict                  # (row, tech) -> ratios to sweep (extended in place)

    @property
    def by_name(self):
        return {r.name: r for r in self.rows}

    def spec(self, name, default):
        """The sample of a row (default: the report's)."""
        return self.by_name[name].sample or default


def _plan(ctx, global_ratio: GlobalRatio, reach: Reach) -> _Plan:
    """Which (row, technology) pairs need a sweep, and their ratio windows (deterministic)."""
    g = ctx.grid
    rows = sensitivity_rows(ctx.spec, g.sensitivity_reach)
    opt, rm = global_ratio.by_tech, reach.sweep
    span = {}
    for row in rows:
        for t in TECHS:
            lo, hi = BOUNDS[t]
            if row.reach is None:           # around the refined default optimum
                c = float(opt.loc[t].ratio_opt)
                span[row.name, t] = list(np.geomspace(max(lo, c / g.window_factor), min(hi, c * g.window_factor),
                                                      g.window_points))
            else:                           # the reach map's grid cell pair around its minimum at this reach
                d = rm[(rm.technology == t) & np.isclose(rm.reach, row.reach)].sort_values("ratio")
                if not len(d):
                    raise ValueError(f"sensitivity reach {row.reach} m is not one of the reach-map reaches")
                k = int(np.argmin(d.M_gm_kg.values))
                rr = [float(x) for x in d.ratio.values]
                base = rr[max(k - 1, 0):k + 2]              # the map's own points (reused at default readings)
                extra = list(np.geomspace(base[0], base[-1], g.window_points)[1:-1]) \
                    if g.window_points > len(base) else []
                span[row.name, t] = sorted(set(base + extra))
    base_sig = {t: model_signature(t, dict(ctx.readings)) for t in TECHS}
    sweep, windows = {}, {}
    for row in rows:
        for t in TECHS:
            same = (row.sample is None and row.reach is None and row.name != "default"
                    and model_signature(t, dict(ctx.merged_readings(row.readings))) == base_sig[t])
            sweep[row.name, t] = not same
            if not same:
                windows[row.name, t] = list(span[row.name, t])
    return _Plan(rows, sweep, windows)


def _points(ctx, plan: _Plan):
    rows = plan.by_name
    # M_gm alone (a row's optimum, its R and safe speed follow from it): the mass program
    return [point(t, r, plan.spec(n, ctx.spec), reach=rows[n].reach, readings=ctx.merged_readings(rows[n].readings),
                  metrics="mass")
            for (n, t), rs in plan.windows.items() for r in rs]


def sensitivity_points(ctx, global_ratio: GlobalRatio, reach: Reach):
    """The initial window points (build_report sweeps them in the background)."""
    return _points(ctx, _plan(ctx, global_ratio, reach))


def _window_df(df, t, spec, row, readings):
    """The swept points of one (row, technology) window; readings: the row's merged overrides."""
    d = df[(df.technology == t) & (df.n_raw == spec.n_raw) & (df.seed == spec.seed)
           & np.isclose(df.det_threshold, spec.det_threshold) & (df.joint_ranges == repr(spec.ranges))
           & (df.readings == (";".join(f"{k}={v}" for k, v in readings) or "default"))]
    d = d[d.reach.isna()] if row.reach is None else d[np.isclose(d.reach, row.reach)]
    return d.sort_values("ratio").drop_duplicates("ratio")


def _extend_windows(ctx, plan, df):
    """Grow the windows whose minimum is on an edge inside the bounds; True if any grew."""
    grow = False
    for (n, t), rs in plan.windows.items():
        d = _window_df(df, t, plan.spec(n, ctx.spec), plan.by_name[n],
                           ctx.merged_readings(plan.by_name[n].readings))
        rr, M = d.ratio.values, d.M_gm_kg.values
        k = int(np.argmin(M))
        lo, hi = BOUNDS[t]
        s = (rr[-1] / rr[0]) ** (1 / max(len(rr) - 1, 1)) if len(rr) > 1 else ctx.grid.window_factor
        if k == 0 and rr[0] > lo * (1 + 1e-9):
            rs.extend(max(lo, rr[0] / s ** j) for j in (1, 2))
            grow = True
        elif k == len(rr) - 1 and rr[-1] < hi * (1 - 1e-9):
            rs.extend(min(hi, rr[-1] * s ** j) for j in (1, 2))
            grow = True
    return grow


def sensitivity(ctx, global_ratio: GlobalRatio, reach: Reach) -> Sensitivity:
    g = ctx.grid
    reg = default_catalogue().region(REGION)
    with ctx.timed("sensitivity"):
        plan = _plan(ctx, global_ratio, reach)
        df = ctx.sweep(SENS, _points(ctx, plan), chunk=2 * g.window_points)
        for _ in range(g.max_extensions):
            if not _extend_windows(ctx, plan, df):
                break
            ctx.log("sensitivity: extending windows whose minimum is on an edge")
            df = ctx.sweep(SENS, _points(ctx, plan), chunk=2 * g.window_points)
        results = {}
        for (n, t) in plan.windows:
            d = _window_df(df, t, plan.spec(n, ctx.spec), plan.by_name[n],
                           ctx.merged_readings(plan.by_name[n].readings))
            r, M, where = parabolic_min(d.ratio.values, d.M_gm_kg.values)
            results[n, t] = {"ratio_opt": r, "M_gm_opt_kg": M, "where": where, "n_points": len(d),
                             "M_ref": float(d.M_gm_reference_kg.iloc[0]), "n_poses": int(d.n_poses.iloc[0])}
        sdf = _deltas(pd.DataFrame(_rows(ctx, plan, results, reg)))
        ctx.table("sensitivity", sdf)
        summary = ctx.table("sensitivity_summary", _summary(sdf, plan.rows))
        ctx.draw(_fig_sensitivity, sdf, plan.rows)
    return Sensitivity(sdf, summary)


def _rows(ctx, plan, results, reg):
    out = []
    for row in plan.rows:
        # M_ref of a row: from its swept points, else (none swept) the default reference
        refs = [results[row.name, t]["M_ref"] for t in TECHS if (row.name, t) in results]
        M_ref = refs[0] if refs else results["default", "hd"]["M_ref"]
        R = ctx.readings_obj(row.readings)
        for t in TECHS:
            if plan.sweep[row.name, t]:
                res = results[row.name, t]
                method = f"window sweep ({res['n_points']} points) + parabola"
                if res["where"] != "interior":
                    bd = at_bound(t, res["ratio_opt"])
                    method += (f"; optimum on the {bd} bound" if bd else
                               f"; minimum still at the {res['where']} of the window (extension limit)")
            else:
                res = dict(results["default", t])
                method = "model and sample unchanged: default curve, reference of this row"
            out.append({"row": row.name, "assumption": row.assumption, "technology": t,
                        "ratio_opt": res["ratio_opt"], "M_gm_opt_kg": res["M_gm_opt_kg"],
                        "R_100_HD_opt": M_ref / res["M_gm_opt_kg"],           # Eq 54
                        "M_gm_reference_kg": M_ref,
                        "safe_speed_hands_m_s": float(safe_speed(res["M_gm_opt_kg"], reg, R)),
                        "at_bound": at_bound(t, res["ratio_opt"]), "n_poses": res["n_poses"],
                        "baseline": "" if row.name == "default" else row.baseline, "method": method})
    return out


def _deltas(sdf):
    """delta_*_pct columns: each row against its baseline row, relative in % (R is the Eq 54
    factor, so its delta is the relative change of the factor)."""
    base = sdf.set_index(["row", "technology"])
    for c in ("ratio_opt", "M_gm_opt_kg", "R_100_HD_opt", "safe_speed_hands_m_s"):
        vals = []
        for _, r in sdf.iterrows():
            b = base.loc[(r.baseline or "default", r.technology), c]
            vals.append(100 * (r[c] / b - 1))
        sdf[f"delta_{c}_pct"] = vals
    return sdf


def _summary(sdf, rows_def):
    """Per row, which headline conclusions move (thresholds stated in the column names)."""
    out = []
    for row in rows_def:
        if row.name == "default":
            continue
        d = sdf[sdf.row == row.name].set_index("technology")
        b = sdf[sdf.row == row.baseline].set_index("technology")
        rank = lambda x: " < ".join(LABEL[t] for t in x.M_gm_opt_kg.sort_values().index)   # noqa: E731
        moved = []
        if rank(d) != rank(b):
            moved.append("ranking")
        big_r = [LABEL[t] for t in TECHS if abs(d.delta_ratio_opt_pct[t]) > 20]
        big_R = [LABEL[t] for t in TECHS if abs(d.delta_R_100_HD_opt_pct[t]) > R_MOVE_PCT]
        # R > 1: lower M_gm than HD 100:1 (Eq 54 factor)
        sign = [LABEL[t] for t in TECHS[1:] if (d.R_100_HD_opt[t] > 1) != (b.R_100_HD_opt[t] > 1)]
        bnd = [LABEL[t] for t in TECHS if d.at_bound[t] != b.at_bound[t]]
        if big_r:
            moved.append("optimal ratio >20 %: " + ",".join(big_r))
        if big_R:
            moved.append(f"R >{R_MOVE_PCT:g} %: " + ",".join(big_R))
        if sign:
            moved.append("R crosses 1: " + ",".join(sign))
        if bnd:
            moved.append("bound status: " + ",".join(bnd))
        out.append({"row": row.name, "assumption": row.assumption, "compared_with": row.baseline,
                    "ranking_by_M_gm": rank(d), "baseline_ranking": rank(b),
                    "max_abs_delta_ratio_opt_pct": float(d.delta_ratio_opt_pct.abs().max()),
                    "max_abs_delta_M_gm_opt_pct": float(d.delta_M_gm_opt_kg_pct.abs().max()),
                    "max_abs_delta_R_pct": float(d.delta_R_100_HD_opt_pct.abs().max()),
                    "max_abs_delta_safe_speed_pct": float(d.delta_safe_speed_hands_m_s_pct.abs().max()),
                    "moves": "; ".join(moved) if moved else "nothing"})
    return pd.DataFrame(out)


@styled
def _fig_sensitivity(ctx, sdf, rows_def):
    names = [r.name for r in rows_def]
    fig, axs = plt().subplots(1, 3, figsize=(12, 4.4), sharey=True)
    y = np.arange(len(names))
    off = {t: (k - 1.5) * 0.18 for k, t in enumerate(TECHS)}
    for t in TECHS:
        d = sdf[sdf.technology == t].set_index("row").loc[names]
        axs[0].plot(d.ratio_opt, y + off[t], "o", color=COLOR[t], ms=4, label=LABEL[t])
        axs[1].plot(d.M_gm_opt_kg, y + off[t], "o", color=COLOR[t], ms=4)
        axs[2].plot(d.R_100_HD_opt, y + off[t], "o", color=COLOR[t], ms=4)
    log_ratio_axis(axs[0])
    axs[0].set_xlabel("optimal global ratio (-)")
    axs[1].set_xscale("log")
    plain_log_axis(axs[1].xaxis, [2, 5, 10, 20, 50, 100, 1000])
    axs[1].set_xlabel("$M_{gm}$ at the optimum (kg), log scale")
    axs[2].axvline(1, color="k", lw=0.8)
    if spans_decades(sdf.R_100_HD_opt):           # one outlier row (HD zeta as printed) would squash the rest
        axs[2].set_xscale("log")
        plain_log_axis(axs[2].xaxis, [0.5, 1, 2, 5, 10, 20, 50, 100, 200, 500, 1000])
        axs[2].set_xlabel("$R_{100:1,HD}$ at the optimum (factor, ×), log scale")
    else:
        axs[2].set_xlabel("$R_{100:1,HD}$ at the optimum (factor, ×)")
    axs[0].set_yticks(y)
    axs[0].set_yticklabels(names)
    axs[0].invert_yaxis()
    axs[0].legend(loc="center")
    for ax in axs:
        ax.axhspan(-0.5, 0.5, color="0.85", zorder=0)
    fig.suptitle("Sensitivity of the headline results (grey band: default)", fontsize=9)
    ctx.figure("sensitivity", fig, "Optimal global ratio, M_gm and R_100:1,HD (Eq 54 factor) at it, per technology, under each "
               "reading and modelling choice of the sensitivity table.")
