"""build_report's parameter object (ReportRun) and the cycle-time front's pieces without a report:
the old keywords still reach the run, the page's recorded call rebuilds the same run, the CLI
hands its options over unchanged, the front's problem follows the report's grid and sample, and a
point that did not converge keeps its status and no numbers."""
import dataclasses
import shlex

import numpy as np
import pytest

import codesign.study.report as report_pkg
from codesign.metric.sampling import SampleSpec
from codesign.problem.loader import load_problem
from codesign.records.fields import package_data_path
from codesign.study.report import ReportGrid, ReportRun
from codesign.study.report.build import _python_call, as_run
from codesign.study.report.context import ReportContext
from codesign.study.report.cycle_front import STAGED_POSES, CycleFront, front_problem, front_table, problem_path


def test_old_keywords_and_a_sample_are_fields_of_the_run():
    g = ReportGrid(n_global=3, cycle_front=(0.9, 1.0))
    spec = SampleSpec(n_raw=1234, seed=3)
    assert as_run(spec, grid=g, progress=False) == ReportRun(sample=spec, grid=g, progress=False)
    base = ReportRun(workers=1, readings={"structure_share": 0.5})
    assert as_run(base, docs_page="d.md") == dataclasses.replace(base, docs_page="d.md")
    assert as_run() == ReportRun()
    with pytest.raises(TypeError, match="unknown keyword gird"):
        as_run(spec, gird=g)
    with pytest.raises(TypeError, match="expected a ReportRun or a SampleSpec"):
        as_run({"sample": spec})
    with pytest.raises(dataclasses.FrozenInstanceError):
        base.workers = 2


def test_the_recorded_call_rebuilds_the_same_run(monkeypatch):
    """The page's command (when none is given) is Python that calls build_report with this run."""
    run = ReportRun(sample=SampleSpec(n_raw=3000, seed=2), docs_page="docs/x.md",
                    grid=ReportGrid(n_global=8, reaches=(0.6, 0.85), cycle_grid_points=8, cycle_front=(0.9, 1.0)),
                    readings={"structure_share": 0.5})
    argv = shlex.split(_python_call("out dir", run))
    assert argv[:2] == ["python", "-c"]
    seen = []
    monkeypatch.setattr(report_pkg, "build_report", lambda out, r: seen.append((out, r)))
    exec(argv[2], {})
    assert seen == [("out dir", run)]
    # the defaults are left out, and still rebuild the run
    assert "grid=" not in _python_call("o", ReportRun()) and "readings=" not in _python_call("o", ReportRun())


def test_cli_report_hands_its_options_to_the_run(monkeypatch, tmp_path, run_cli):
    seen = []
    monkeypatch.setattr(report_pkg, "build_report", lambda out, r: seen.append((out, r)) or {})
    out = tmp_path / "rep"
    rc, _, _ = run_cli("report", "--out", out, "--samples", "3000", "--seed", "2", "--workers", "2", "--quiet",
                       "--preset", "paper", "--docs", tmp_path / "d.md")
    assert rc == 0 and len(seen) == 1
    o, r = seen[0]
    assert o == str(out) and r.sample == SampleSpec(n_raw=3000, seed=2) and r.workers == 2
    assert r.progress is False and r.scheduler is None and r.docs_page == str(tmp_path / "d.md")
    assert r.grid == ReportGrid() and r.readings and r.command.startswith(f"codesign report --out {out}")
    assert "--preset paper" in r.command


def test_front_problem_is_packaged_and_follows_the_report_grid(tmp_path):
    path = problem_path()
    assert path == package_data_path("problems", "ur5e_cycle_pareto_gen2.toml") and path.is_file()
    own = load_problem(path)
    ctx = ReportContext(tmp_path, SampleSpec(n_raw=3000), ReportGrid(cycle_grid_points=8, multistart=1),
                        progress=False, readings={"structure_share": 0.5})
    p = front_problem(ctx)
    assert p.task_path.grid_points == 8 and p.solver.multistart == 1 and p.sample == SampleSpec(n_raw=3000)
    assert p.readings.structure_share == 0.5 and p.objective.kind == "M_gm_smooth"
    assert p.objective.smoothing > own.objective.smoothing          # a smaller sample than the file's: wider band
    assert p.task_path.segments == own.task_path.segments and p.solver.presolve_poses == own.solver.presolve_poses
    # the file's own grid and band when the report sets none and samples more
    q = front_problem(ReportContext(tmp_path, SampleSpec(n_raw=40000), ReportGrid(), progress=False))
    assert q.task_path.grid_points == own.task_path.grid_points and q.objective.smoothing == own.objective.smoothing
    assert q.solver.presolve_poses == STAGED_POSES > own.solver.presolve_poses == 0     # larger sample: staged


def _row(bound, status, M=None, T=None):
    r = {"max_cycle_time_s": bound, "status": status, "objective": None, "objective_kind": "M_gm_smooth",
         "objective_unit": "kg", "objective_per_unit": None}
    if status == "converged":
        r.update({"objective": M * 1.001, "M_gm_kg": M, "cycle_time_s": T, "total_arm_mass_kg": 14.0,
                  "actuator_mass_kg": 4.0, "design": {"gear_ratios": [10.0] * 6, "torques": [20.0] * 6}})
    return r


def test_front_table_keeps_a_failed_point_without_numbers(tmp_path):
    prob = front_problem(ReportContext(tmp_path, SampleSpec(n_raw=3000), ReportGrid(cycle_grid_points=8),
                                       progress=False))
    rows = [_row(3.0, "infeasible"), _row(3.2, "converged", 4.5, 3.2003), _row(3.5, "converged", 4.4, 3.5)]
    for f, r in zip((0.857, 0.914, 1.0), rows):
        r["bound_fraction_of_hd_100"] = f
    hd = {"cycle_time_s": 3.5, "total_arm_mass_kg": 20.0, "actuator_mass_kg": 9.0}
    t = front_table(CycleFront(rows, prob, hd), M_gm_hd_100=14.4)
    assert list(t.status) == ["infeasible", "converged", "converged"] and (t.grid_points == 8).all()
    bad = t.iloc[0]
    assert all(np.isnan(bad[c]) for c in ("M_gm_kg", "cycle_time_s", "R_100_HD", "shorter_cycle_than_hd_100",
                                          "ratio_j1", "torque_j6_N_m"))
    ok = t.iloc[1]
    assert ok.R_100_HD == pytest.approx(14.4 / 4.5) and ok.shorter_cycle_than_hd_100 == pytest.approx(1 - 3.2003 / 3.5)
    assert ok.M_gm_smooth_kg == pytest.approx(4.5 * 1.001) and ok.ratio_j1 == 10.0 and ok.torque_j6_N_m == 20.0
    assert (t.hd_100_cycle_time_s == 3.5).all() and (t.hd_100_M_gm_kg == 14.4).all()


def test_cli_paper_only_runs_sections_1_to_9(monkeypatch, tmp_path, run_cli):
    """--paper-only: the report without sections 10 and 11 (ReportGrid.beyond_paper off), the flag in
    the page's command; without it the whole report."""
    seen = []
    monkeypatch.setattr(report_pkg, "build_report", lambda out, r: seen.append(r) or {})
    for flag in (["--paper-only"], ["--no-cycle"], []):
        rc, _, _ = run_cli("report", "--out", tmp_path / "rep", "--samples", "3000", "--quiet", *flag)
        assert rc == 0
    only, no_cycle, whole = seen
    assert only.grid == ReportGrid(beyond_paper=False) and only.command.endswith(" --paper-only")
    assert not only.grid.cycle
    assert no_cycle.grid == ReportGrid(cycle_section=False) and no_cycle.command.endswith(" --no-cycle")
    assert no_cycle.grid.beyond_paper and not no_cycle.grid.cycle
    assert whole.grid == ReportGrid() and whole.grid.cycle
    assert "--paper-only" not in whole.command and "--no-cycle" not in whole.command


def test_cli_paper_only_and_no_cycle_exclude_each_other(monkeypatch, tmp_path, run_cli, capsys):
    """--paper-only already leaves section 11 out: both together are a usage error naming them, before any work."""
    monkeypatch.setattr(report_pkg, "build_report", lambda out, r: pytest.fail("the report ran"))
    with pytest.raises(SystemExit) as exc:          # argparse's usage error
        run_cli("report", "--out", tmp_path / "rep", "--paper-only", "--no-cycle")
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "--no-cycle" in err and "--paper-only" in err
    assert not (tmp_path / "rep").exists()


def test_cli_fidelity_runs_the_paper_sections_only_under_the_preset(monkeypatch, tmp_path, run_cli):
    """--fidelity: the default report whole, then the preset's run without sections 10 and 11 (the
    comparison page reads neither), both handed to the fidelity page."""
    import codesign.study.report.fidelity as fidelity
    seen, pages = [], []
    monkeypatch.setattr(report_pkg, "build_report", lambda out, r: seen.append((out, r)) or {"run": len(seen)})
    monkeypatch.setattr(fidelity, "write_fidelity", lambda path, d, p, readings, cmd, also: pages.append((d, p)))
    rc, _, _ = run_cli("report", "--out", tmp_path / "rep", "--samples", "3000", "--quiet",
                       "--fidelity", tmp_path / "f.md")
    assert rc == 0 and len(seen) == 2 and pages == [({"run": 1}, {"run": 2})]
    (_, default), (out2, preset) = seen
    assert default.grid == ReportGrid() and default.grid.beyond_paper and not default.readings
    assert preset.grid == ReportGrid(beyond_paper=False) and preset.readings
    assert str(out2).endswith("preset_paper") and preset.sample == default.sample


def test_a_sweep_beside_the_lanes_gets_the_cores_they_leave(monkeypatch, tmp_path):
    """_cores_left: the run's --workers when given (or with a Dask scheduler: its own); else the
    cores left by the lanes still solving and this process, at least one."""
    from codesign.study.report.build import _cores_left
    monkeypatch.setattr("os.cpu_count", lambda: 8)
    ctx = ReportContext(tmp_path / "a", SampleSpec(n_raw=3000), ReportGrid(), None, None, False, None)
    assert _cores_left(ctx, ["cycle", "front"], "task", "checks") == 3       # 8 - 4 lanes - this process
    assert _cores_left(ctx, [], None, None) == 7                             # no lanes: all but this one
    monkeypatch.setattr("os.cpu_count", lambda: 2)
    assert _cores_left(ctx, ["cycle", "front"], "task", "checks") == 1
    assert _cores_left(ctx, [], None, None) == 1
    given = ReportContext(tmp_path / "b", SampleSpec(n_raw=3000), ReportGrid(), None, 5, False, None)
    assert _cores_left(given, ["cycle", "front"], "task", "checks") == 5
    dask = ReportContext(tmp_path / "c", SampleSpec(n_raw=3000), ReportGrid(), "tcp://x:8786", None, False, None)
    assert _cores_left(dask, ["cycle"], None, None) is None                  # the scheduler's workers
