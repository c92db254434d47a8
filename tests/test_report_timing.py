"""The results page's timing table (codesign.study.report.context/page): a step that read its work
from an earlier run's checkpoints is marked resumed, and shows the time its real work took in
the last run of the folder that did it; the page says whether the run was resumed."""
from __future__ import annotations

import json
import time

import pandas as pd

from codesign.study.report.context import ReportContext
from codesign.study.report.page import _timing


def _run(out, resumed: bool, seconds: float):
    """One report-like run with one step: two solves, computed now or found from an earlier run."""
    ctx = ReportContext(out, progress=False)
    with ctx.timed("per-joint IPOPT solves (Table 3)"):
        ctx.count_solve(resumed=resumed, n=2)
        time.sleep(seconds)
    with ctx.timed("setup: pose sample"):
        pass
    total = {"analysis": "total (wall, before writing the page)", "time_s": seconds,
             "points_computed": 0, "points_resumed": 0}
    return pd.DataFrame(ctx.timings + [total])


def _page(df):
    lines = []
    _timing(lines.append, df, 0, "Test CPU, 2 CPUs; load average (1 min) 0.5 at the start, 1.5 at the end")
    return "\n".join(lines)


def test_fresh_then_resumed_run(tmp_path):
    first = _run(tmp_path, resumed=False, seconds=0.2)
    step = first.set_index("analysis").loc["per-joint IPOPT solves (Table 3)"]
    assert not step.resumed and step.solves_computed == 2 and step.fresh_time_s == step.time_s >= 0.2
    page = _page(first)
    assert "**A fresh run**" in page and "2 IPOPT solves computed" in page and "was resumed" not in page
    assert "Measured on Test CPU, 2 CPUs; load average (1 min) 0.5 at the start, 1.5 at the end." in page

    second = _run(tmp_path, resumed=True, seconds=0.0)
    step2 = second.set_index("analysis").loc["per-joint IPOPT solves (Table 3)"]
    assert step2.resumed and step2.solves_resumed == 2 and step2.time_s < 0.2
    assert step2.fresh_time_s == step.time_s                       # the first run's real cost, not this one's
    page = _page(second)
    assert "**This run was resumed**" in page and "2 solves resumed" in page
    assert f"{step.time_s:.1f} (" in page and "load" in page       # the fresh time with where it was measured
    # a step with no work at all is neither resumed nor stale
    assert not second.set_index("analysis").loc["setup: pose sample"].resumed


def test_fresh_times_are_kept_per_sample(tmp_path):
    from codesign.metric.sampling import SampleSpec
    _run(tmp_path, resumed=False, seconds=0.0)
    ctx = ReportContext(tmp_path, sample=SampleSpec(n_raw=1234), progress=False)
    with ctx.timed("per-joint IPOPT solves (Table 3)"):
        ctx.count_solve(resumed=True, n=2)
    assert ctx.timings[0]["resumed"] and ctx.timings[0]["fresh_time_s"] is None   # another sample: no fresh time
    store = json.loads((tmp_path / "timings_fresh.json").read_text())
    assert len(store) == 2 and all("measured" in v for v in store.values())

