"""Readings of a whole report run (--preset / --readings-file): every sweep point, evaluator and
safe speed of the report uses them, under the sensitivity rows' own readings."""
import numpy as np
import pandas as pd

from codesign.metric.sampling import SampleSpec
from codesign.records.readings_file import base_overrides
from codesign.study.report.context import ReportContext
from codesign.study.report.global_ratio import GlobalRatio, global_points
from codesign.study.report.grids import TECHS, ReportGrid
from codesign.study.report.reach import Reach, reach_points
from codesign.study.report.sensitivity import sensitivity_points
from codesign.study.report.sensitivity_rows import sensitivity_rows
from codesign.study.report.wrist import wrist_points

SPEC = SampleSpec(n_raw=1000)
GRID = ReportGrid(n_global=3, n_wrist=2, reaches=(0.6, 0.85), n_reach_ratios=3)
RUN = {"structure_share": 0.5, "reflected_mass": "orientation_held"}


def _synthetic(ctx):
    """Global optima and a reach map shaped like the analyses' (only what the windows need)."""
    opt = pd.DataFrame({"technology": list(TECHS), "ratio_opt": [80.0, 40.0, 100.0, 150.0]})
    rows = [{"technology": t, "reach": R, "ratio": r, "M_gm_kg": 1 + (np.log(r) - 3) ** 2}
            for t in TECHS for R in GRID.reaches for r in (10.0, 20.0, 60.0, 120.0)]
    return GlobalRatio(pd.DataFrame(), opt, pd.Series(dtype=float)), Reach(pd.DataFrame(rows), pd.DataFrame())


def test_run_readings_reach_every_point(tmp_path):
    ctx = ReportContext(tmp_path, SPEC, GRID, progress=False, readings=RUN)
    want = tuple(sorted(RUN.items()))
    for p in global_points(ctx) + wrist_points(ctx) + reach_points(ctx):
        assert p.readings == want
    gr, rm = _synthetic(ctx)
    rows = sensitivity_rows(SPEC, GRID.sensitivity_reach)
    pts = sensitivity_points(ctx, gr, rm)
    # each point carries the run's readings with its row's own on top (merged by hand here)
    merged = {r.name: tuple(sorted({**RUN, **dict(r.readings)}.items())) for r in rows}
    assert {p.readings for p in pts} <= set(merged.values())     # rows that change no model are not swept
    assert want in {p.readings for p in pts}                      # the default row: the run's readings
    assert ("torque_basis", "brake") in merged["torque_brake"] and merged["torque_brake"] in {p.readings for p in pts}
    # the evaluators and safe speeds of this process use them too
    assert ctx.readings_obj().structure_share == 0.5
    assert ctx.readings_obj((("contact", "quasi_static"),)).reflected_mass == "orientation_held"


def test_default_run_has_no_overrides(tmp_path):
    ctx = ReportContext(tmp_path, SPEC, GRID, progress=False)
    assert all(p.readings == () for p in global_points(ctx))


def test_paper_preset_overrides_are_readings():
    o = base_overrides("paper")
    assert 0 < o["structure_share"] < 1


def test_cli_report_readings_options():
    from codesign.cli import build_parser
    a = build_parser().parse_args(["report", "--out", "x", "--preset", "paper", "--fidelity", "f.md"])
    assert (a.preset, a.readings_file, a.fidelity) == ("paper", None, "f.md")
    a = build_parser().parse_args(["report", "--out", "x", "--readings-file", "r.toml"])
    assert (a.preset, a.readings_file, a.fidelity) == (None, "r.toml", None)


def test_report_fidelity_with_a_preset_is_refused_before_any_work(run_cli, tmp_path):
    """--fidelity compares the default model with the paper preset: with --preset it is an input error
    at once, before the default report's minutes of work (nothing drawn, solved or written)."""
    out, page = tmp_path / "out", tmp_path / "f.md"
    rc, _, err = run_cli("report", "--out", out, "--preset", "paper", "--fidelity", page, "--quiet")
    assert rc == 2 and "--fidelity" in err and "--preset" in err
    assert not out.exists() and not page.exists()
