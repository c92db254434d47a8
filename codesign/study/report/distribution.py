"""Distribution of the maximal reflected mass over the workspace (histogram, map over q3 x q5) for
HD 100:1 and each technology at its optimum, so that the median M_gm is seen in context."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from codesign.study.report.global_ratio import GlobalRatio
from codesign.study.report.grids import LABEL, TECHS
from codesign.study.report.style import COLOR, plain_log_axis, plt, styled

QUANTILES = [0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 0.99]


@dataclass(frozen=True, eq=False)
class Distribution:
    summary: pd.DataFrame          # table distribution_summary


def distribution(ctx, global_ratio: GlobalRatio) -> Distribution:
    opt = global_ratio.by_tech
    with ctx.timed("distribution of the maximal reflected mass"):
        designs = [("HD 100:1 (reference)" if ref else f"{LABEL[t]} at {r:.3g}:1", t, r)
                   for t, r, _, ref in global_ratio.designs()]
        data, rows = {}, []
        for label, t, r in designs:
            ev = ctx.evaluator(t)
            m = np.array(ev.masses(ev.model.design(ratio=r)))
            data[label] = (t, m)
            q = np.quantile(m, QUANTILES)
            rows.append({"design": label, "technology": t, "ratio": r, "n_poses": m.size, "min_kg": m.min(),
                         "p01_kg": q[0], "p05_kg": q[1], "p25_kg": q[2], "median_kg": q[3], "p75_kg": q[4],
                         "p95_kg": q[5], "p99_kg": q[6], "max_kg": m.max(), "mean_kg": m.mean(),
                         "mean_over_median": m.mean() / q[3], "fraction_above_2x_median": float(np.mean(m > 2 * q[3]))})
        df = ctx.table("distribution_summary", pd.DataFrame(rows))
        ctx.draw(_fig_histogram, data)
        ctx.draw(_fig_map, designs, data, opt)
    return Distribution(df)


@styled
def _fig_histogram(ctx, data):
    fig, ax = plt().subplots(figsize=(7, 3.8))
    allm = np.concatenate([m for _, m in data.values()])
    bins = np.geomspace(np.quantile(allm, 0.0005), np.quantile(allm, 0.999), 120)
    for (label, (t, m)), c in zip(data.items(), ["#999999"] + [COLOR[t] for t in TECHS]):
        ax.hist(m, bins=bins, histtype="step", color=c, lw=1.1, label=f"{label}: median {np.median(m):.2f} kg")
        ax.axvline(np.median(m), color=c, ls="--", lw=0.8)
    ax.set_xscale("log")
    plain_log_axis(ax.xaxis, [2, 3, 5, 10, 20, 50, 100, 200])
    ax.set_xlabel("maximal reflected mass $m_{max}$ (kg), log scale")
    ax.set_ylabel("poses per bin")
    ax.legend(fontsize=6.5)
    ax.set_title(f"Distribution of $m_{{max}}$ over the {ctx.sample().n:,} poses (dashed: medians = $M_{{gm}}$)")
    ctx.figure("distribution_histogram", fig, "Histogram of the maximal reflected mass over the workspace "
               "sample (log-spaced bins, 0.05-99.9 % quantiles), medians dashed.")


def cell_medians(x, y, v, bins: int, lo: float, hi: float):
    """(medians (bins, bins), x edges, y edges): the median of v over the points (x, y) of each cell
    of a bins x bins grid on [lo, hi]^2 (NaN: no point), as scipy.stats.binned_statistic_2d's
    "median" bins them (a point on the upper edge in the last cell; outside: in none). pandas'
    group median, which the report has imported anyway: scipy.stats cost this process 0.5 to 1.1 CPU-s
    to import for this one figure (AMD EPYC)."""
    edges = np.linspace(lo, hi, bins + 1)
    x, y, v = (np.asarray(a, dtype=float) for a in (x, y, v))
    i = np.where(x == hi, bins - 1, np.digitize(x, edges) - 1)
    j = np.where(y == hi, bins - 1, np.digitize(y, edges) - 1)
    inside = (i >= 0) & (i < bins) & (j >= 0) & (j < bins)
    med = pd.Series(v[inside]).groupby(i[inside] * bins + j[inside]).median()
    out = np.full(bins * bins, np.nan)
    out[med.index.to_numpy()] = med.to_numpy()
    return out.reshape(bins, bins), edges, edges.copy()


@styled
def _fig_map(ctx, designs, data, opt):
    # lazy: matplotlib, only when used
    from matplotlib.colors import LogNorm
    q = ctx.sample().q
    # the reference against the MR technology with the lowest M_gm
    best = min(TECHS[1:], key=lambda t: opt.loc[t].M_gm_opt_kg)
    show = [designs[0], next(d for d in designs if d[1] == best)]
    fig, axs = plt().subplots(1, 2, figsize=(10, 4.1), sharey=True)
    stats = []
    for label, t, r in show:
        m = data[label][1]
        st, ex, ey = cell_medians(np.degrees(q[:, 2]), np.degrees(q[:, 4]), m, bins=48, lo=-180.0, hi=180.0)
        stats.append((label, st, ex, ey, np.median(m)))
    finite = np.concatenate([s[1][np.isfinite(s[1])] for s in stats])
    norm = LogNorm(vmin=np.quantile(finite, 0.01), vmax=np.quantile(finite, 0.99))
    for ax, (label, st, ex, ey, med) in zip(axs, stats):
        pc = ax.pcolormesh(ex, ey, st.T, cmap="viridis", norm=norm)
        xc, yc = (ex[1:] + ex[:-1]) / 2, (ey[1:] + ey[:-1]) / 2
        ax.contour(xc, yc, np.nan_to_num(st.T, nan=0.0), levels=[med], colors="w", linewidths=0.8)
        ax.set_xlabel("joint 3 angle $q_3$ (deg)")
        ax.set_title(f"{label}: white = $M_{{gm}}$ = {med:.2f} kg")
        ax.set_xticks(range(-180, 181, 90))
    axs[0].set_ylabel("joint 5 angle $q_5$ (deg)")
    axs[0].set_yticks(range(-180, 181, 90))
    cb = fig.colorbar(pc, ax=axs)
    cb.set_label("median of $m_{max}$ in the cell (kg)")
    fig.suptitle("Maximal reflected mass over joints 3 and 5 (median over q2, q4 in each cell; blank: poses "
                 "removed by the |det J| filter)", fontsize=9)
    ctx.figure("distribution_map", fig, f"Median maximal reflected mass per (q3, q5) cell, HD 100:1 and "
               f"{LABEL[best]} at its optimum (the lowest M_gm); the white contour is the M_gm level.")
