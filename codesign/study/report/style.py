"""The report's plot style: colours, rcParams, log-ratio axes (matplotlib imported lazily, Agg)."""
from __future__ import annotations

import functools

import numpy as np

COLOR = {"hd": "#444444", "gen1": "#1f77b4", "gen2": "#2ca02c", "gen3": "#d62728"}
DPI = 110
RC = {"font.size": 8.5, "axes.titlesize": 9, "axes.labelsize": 8.5, "legend.fontsize": 7.5, "axes.grid": True,
      "grid.alpha": 0.3, "figure.constrained_layout.use": True}


def plt():
    # lazy: matplotlib ~0.2 s, only for figures
    import matplotlib
    matplotlib.use("Agg")
    # lazy: matplotlib.pyplot ~0.5 s, only for figures
    import matplotlib.pyplot as pyplot
    return pyplot


def styled(fn):
    """Run a figure function under the report's matplotlib style (global rcParams untouched)."""
    @functools.wraps(fn)
    def wrapper(*a, **k):
        with plt().rc_context(RC):
            return fn(*a, **k)
    return wrapper


def plain_log_axis(axis, ticks, minor=True):
    """A log axis with labelled major ticks at `ticks`; minor: unlabelled minor marks in every
    decade too (False: none, where the major series is dense enough to read between, as the
    global ratio's 3-5-10-20-30-50-100-200-300: their Tick artists are laid out and drawn in the
    PNG and again in the PDF)."""
    # lazy: matplotlib (~0.2 s), only for figures
    from matplotlib.ticker import FixedLocator, FormatStrFormatter, NullFormatter, NullLocator
    axis.set_major_locator(FixedLocator(ticks))
    # each tick as written (0.5, 2, 100): a common format of the series (0.5, 2.0, 100.0) ran the
    # labels of a wide axis into each other
    axis.set_major_formatter(FormatStrFormatter("%g"))
    if minor:
        axis.set_minor_formatter(NullFormatter())
    else:
        axis.set_minor_locator(NullLocator())


DECADE_SPAN = 10.0     # a panel whose positive values span more than this factor is drawn on a log axis


def spans_decades(values) -> bool:
    """True if the finite positive `values` span more than a decade (max/min > DECADE_SPAN): on a
    linear axis one outlier would then squash every other point against the origin."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v) & (v > 0)]
    return v.size > 1 and v.max() / v.min() > DECADE_SPAN


# the global-ratio axes without minor ticks (plain_log_axis; benchmarks/bench_report_parts.py figures
# draws the report's figures both ways)
RATIO_MINOR_TICKS = False


def log_ratio_axis(ax):
    ax.set_xscale("log")
    plain_log_axis(ax.xaxis, [3, 5, 10, 20, 30, 50, 100, 200, 300], minor=RATIO_MINOR_TICKS)
    ax.set_xlabel("global gearing ratio i (-)")


def curve(df, tech, col, in_bounds=True):
    """(ratio, col) of one technology's sweep rows, sorted by ratio."""
    d = df[(df.technology == tech) & (df.in_bounds == in_bounds)].sort_values("ratio")
    return d.ratio.values, d[col].values
