"""Figure axes that keep a change in proportion: log scale where a panel spans decades
(sensitivity.png's R panel), and Pareto fronts drawn on an axis spanning at least 10 % with the
change in % beside it (codesign.study.pareto, the report's payload front)."""
from __future__ import annotations

import json
from types import SimpleNamespace

import matplotlib
import numpy as np
import pandas as pd
import pytest

matplotlib.use("Agg")

from codesign.study.pareto import MIN_RELATIVE_SPAN, context_limits  # noqa: E402
from codesign.study.report.style import spans_decades  # noqa: E402


class FakeContext:
    """Keeps each figure's axes instead of writing files."""
    def __init__(self):
        self.axes = {}

    def figure(self, name, fig, caption):
        self.axes[name] = [(ax.get_xscale(), ax.get_yscale(), ax.get_xlim(), ax.get_ylim(), ax.get_xlabel())
                           for ax in fig.axes]
        self.caption = caption


def test_spans_decades():
    assert spans_decades([1.0, 2.4, 630.0]) and not spans_decades([1.0, 3.1, 9.9])
    assert not spans_decades([5.0, np.nan, -1.0, 0.0])            # one usable value: nothing to span


def test_context_limits_keep_a_small_change_small():
    lo, hi = context_limits([1.4146, 1.4107, 1.4072, 1.4044])     # the report's payload front, m/s
    assert hi - lo >= MIN_RELATIVE_SPAN * 1.4146
    assert lo < 1.4044 and hi > 1.4146
    # the data occupy at most a tenth of the axis: a 0.7 % change is not drawn as a cliff
    assert (1.4146 - 1.4044) / (hi - lo) < 0.1
    lo, hi = context_limits([0.5, 1.5])                           # a large change keeps its own span
    assert lo < 0.5 and hi > 1.5 and hi - lo < 1.2


@pytest.mark.parametrize("outlier, log", [(630.0, True), (6.0, False)])
def test_sensitivity_R_panel_is_log_when_it_spans_decades(outlier, log):
    from codesign.study.report.sensitivity import _fig_sensitivity
    from codesign.study.report.grids import TECHS
    rows = [SimpleNamespace(name="default"), SimpleNamespace(name="odd")]
    recs = []
    for k, t in enumerate(TECHS):
        for r in rows:
            R = 1.0 + k if r.name == "default" else (outlier if t != "hd" else 1.1)
            recs.append({"technology": t, "row": r.name, "ratio_opt": 50.0 + k, "M_gm_opt_kg": 5.0 + k,
                         "R_100_HD_opt": R})
    ctx = FakeContext()
    _fig_sensitivity(ctx, pd.DataFrame(recs), rows)
    r_panel = ctx.axes["sensitivity"][2]
    assert (r_panel[0] == "log") == log
    assert r_panel[2][0] <= 1.0 and r_panel[2][1] >= outlier            # every row visible


def test_pareto_png_axis_spans_at_least_ten_percent(tmp_path):
    from codesign.study.pareto import _write
    rows = [{"payload_kg": x, "status": "converged", "objective": v, "objective_kind": "achievable_safe_speed",
             "objective_unit": "m/s"} for x, v in ((0.0, 1.4146), (2.5, 1.4107), (5.0, 1.4072), (7.5, 1.4044))]
    problem = SimpleNamespace(name="front", path="front.toml", sha256="0")
    import matplotlib.pyplot as plt
    seen = {}
    orig = plt.Figure.savefig

    def keep(fig, *a, **k):
        seen["ylim"] = fig.axes[0].get_ylim()
        seen["right"] = [ax.get_ylabel() for ax in fig.axes[0].child_axes]
        return orig(fig, *a, **k)
    plt.Figure.savefig = keep
    try:
        _write(tmp_path, "payload_kg", rows, problem)
    finally:
        plt.Figure.savefig = orig
    lo, hi = seen["ylim"]
    assert hi - lo >= 0.1 * 1.4146 and lo < 1.4044 < 1.4146 < hi
    assert any("%" in label for label in seen["right"])
    assert (tmp_path / "pareto.png").stat().st_size > 0
    assert json.loads((tmp_path / "pareto.json").read_text())["points"][0]["objective"] == 1.4146
