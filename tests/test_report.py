"""The results report: every figure and table, consistent optima, the page, and resume on rerun."""
import json
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import codesign

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("report")]      # one report per module: one worker

from codesign.study.report import BOUNDS, FIGURES, TABLES, TECHS, ReportGrid, build_report, sensitivity_rows
from codesign.metric.sampling import SampleSpec
from codesign.path.spec import load_path_file
from codesign.records.catalogue import default_catalogue
from codesign.study.report.cycle import CHECKS_STEP, CODESIGN, CODESIGN_START, FAMILIES, HD_100
from codesign.study.report.grids import LABEL

ROOT = Path(__file__).resolve().parents[1]

SPEC = SampleSpec(n_raw=3000)
# A coarse grid (about a third of the default's sweep points): every analysis, figure, table and
# check runs as in the default report, the curves are just sampled at fewer designs.
GRID = ReportGrid(n_global=8, n_wrist=5, reaches=(0.6, 0.85, 1.1), n_reach_ratios=3,
                  cycle_grid_points=8)     # the task path on 8 intervals per segment (the file's: 50)


def _checkpoints(out):
    return {f.relative_to(out).as_posix(): f.stat().st_mtime_ns for f in (out / "sweeps").glob("*/points/*.json")}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    docs = out / "docs" / "results.md"
    t = time.perf_counter()
    tables = build_report(out, SPEC, docs_page=docs, progress=False, grid=GRID)
    return out, docs, tables, time.perf_counter() - t


def test_every_figure_and_table_is_written(run):
    out, docs, tables, _ = run
    for name in FIGURES:
        for ext in ("png", "pdf"):
            f = out / "figures" / f"{name}.{ext}"
            assert f.exists() and f.stat().st_size > 1000, f
        assert (docs.parent / "figures" / f"{name}.png").exists()
    assert set(tables) == set(TABLES)
    for name in TABLES:
        csv = pd.read_csv(out / "tables" / f"{name}.csv")
        assert len(csv) == len(tables[name]) > 0, name


def test_tables_have_the_expected_rows_and_columns(run):
    _, _, T, _ = run
    n_beyond = len(GRID.beyond_factors)
    assert len(T["global_ratio_sweep"]) == len(TECHS) * (GRID.n_global + n_beyond) + 1     # + HD 100:1
    assert len(T["wrist_sweep"]) == len(TECHS) * GRID.n_wrist + 1
    assert len(T["reach_map"]) == len(GRID.reaches) * (len(TECHS) * GRID.n_reach_ratios + 1)
    assert len(T["reach_optima"]) == len(GRID.reaches) * len(TECHS)
    for name in ("global_ratio_optima", "wrist_optima", "table3_per_joint_ratios", "table4_R_one_vs_six"):
        assert list(T[name].technology) == list(TECHS), name
    t3 = T["table3_per_joint_ratios"]
    assert (t3.status == "converged").all()
    for t in TECHS:
        r = t3[t3.technology == t][[f"ratio_j{j}" for j in range(1, 7)]].values.ravel()
        lo, hi = BOUNDS[t]
        assert np.all((r >= lo * (1 - 1e-6)) & (r <= hi * (1 + 1e-6)))
    t4 = T["table4_R_one_vs_six"]
    assert {"R_global", "R_six_ratios", "gain_factor"} <= set(t4.columns)
    # Eq 54 factors, recomputed from the M_gm columns and the HD 100:1 reference of the sweep
    M_ref = T["global_ratio_sweep"].M_gm_reference_kg.iloc[0]
    assert np.allclose(t4.R_global, M_ref / t4.M_gm_global_kg)
    assert np.allclose(t4.gain_factor, t4.M_gm_global_kg / t4.M_gm_six_ratios_kg)
    ro = T["reach_optima"]
    hd100 = T["reach_map"].query("technology == 'hd' and ratio == 100").set_index("reach").M_gm_kg
    assert np.allclose(ro.R_100_HD_opt, M_ref / ro.M_gm_opt_kg)
    assert np.allclose(ro.factor_vs_hd100_same_reach, ro.reach_m.map(hd100).values / ro.M_gm_opt_kg)
    assert np.allclose(ro.benefit_vs_hd100_same_reach, 1 - ro.M_gm_opt_kg / ro.reach_m.map(hd100).values)
    ss = T["safe_speed_regions"]
    assert len(ss) == 12 * (len(TECHS) + 1)
    assert (ss.safe_speed_iso_reduced_mass_m_s > 0).all() and (ss.safe_speed_paper_eq1_m_s > 0).all()
    sd = T["sensitivity"]
    rows = sensitivity_rows(SPEC, GRID.sensitivity_reach)
    assert list(dict.fromkeys(sd.row)) == [r.name for r in rows]
    assert len(sd) == len(rows) * len(TECHS)
    assert sd[["ratio_opt", "M_gm_opt_kg", "R_100_HD_opt", "safe_speed_hands_m_s"]].notna().all().all()
    assert np.allclose(sd.R_100_HD_opt, sd.M_gm_reference_kg / sd.M_gm_opt_kg)       # Eq 54 factor
    base = sd[sd.row == "default"].set_index("technology").R_100_HD_opt
    dflt = sd[sd.baseline.fillna("").isin(["", "default"])]
    assert np.allclose(dflt.delta_R_100_HD_opt_pct, 100 * (dflt.R_100_HD_opt / dflt.technology.map(base).values - 1))
    # readings that only change speeds leave M_gm unchanged, and change the safe speed
    d = sd.set_index(["row", "technology"])
    for t in TECHS:
        assert d.loc[("collision_paper_eq1", t), "M_gm_opt_kg"] == d.loc[("default", t), "M_gm_opt_kg"]
        assert d.loc[("collision_paper_eq1", t), "safe_speed_hands_m_s"] != d.loc[("default", t), "safe_speed_hands_m_s"]
    assert len(T["sensitivity_summary"]) == len(rows) - 1
    pc = T["paper_comparison"]
    assert len(pc) == 5 and set(pc.verdict) <= {"agrees", "differs", "differs in part"}
    assert len(T["distribution_summary"]) == len(TECHS) + 1
    assert "total (wall, before writing the page)" in set(T["timing"].analysis)


def test_global_optimum_is_no_worse_than_any_sweep_value(run):
    _, _, T, _ = run
    sw, opt = T["global_ratio_sweep"], T["global_ratio_optima"].set_index("technology")
    for t in TECHS:
        curve = sw[(sw.technology == t) & sw.in_bounds]
        lo, hi = BOUNDS[t]
        assert lo <= opt.ratio_opt[t] <= hi
        assert opt.M_gm_opt_kg[t] <= curve.M_gm_kg.min() * (1 + 1e-12), t
        assert np.isclose(opt.R_100_HD_opt[t], curve.M_gm_reference_kg.iloc[0] / opt.M_gm_opt_kg[t])   # Eq 54
    w, wo = T["wrist_sweep"], T["wrist_optima"].set_index("technology")
    for t in TECHS:
        assert wo.M_gm_opt_kg[t] <= w[w.technology == t].M_gm_kg.min() * (1 + 1e-12), t


def test_results_page_mentions_every_figure_and_the_command(run):
    out, docs, T, _ = run
    page = (out / "results.md").read_text()
    assert page == docs.read_text()
    for name in FIGURES:
        assert f"(figures/{name}.png)" in page, name
    assert "Comparison with the paper's qualitative statements" in page
    for r in T["paper_comparison"].itertuples():
        assert r.verdict in page
    assert f"{int(T['global_ratio_sweep'].n_poses.iloc[0]):,} poses" in page
    assert "build_report(" in page                  # the API call that produced it (the CLI records its command)
    # a first run into an empty folder did all its work, and its page says so
    assert "**A fresh run**" in page and "was resumed" not in page
    assert f"{os.cpu_count()} CPUs; load average (1 min) " in page      # the times say where they were measured
    steps = T["timing"].iloc[:-1]
    assert not steps.resumed.any() and (steps.fresh_time_s == steps.time_s).all()
    assert steps.solves_computed.sum() >= 8 and steps.solves_resumed.sum() == 0   # 4 per-joint, 3 task, 1 cycle
    # every step once (a rerun looks its fresh time up by name); the cycle section's fixed-design
    # profiles come from the co-design's lane
    assert not steps.analysis.duplicated().any(), list(steps.analysis[steps.analysis.duplicated()])
    assert f"{CHECKS_STEP} (in the lane)" in set(steps.analysis)


def test_second_run_resumes_without_new_sweep_points(run):
    out, _, first, t_first = run
    before = _checkpoints(out)
    t = time.perf_counter()
    tables = build_report(out, SPEC, progress=False, grid=GRID)
    t_second = time.perf_counter() - t
    assert _checkpoints(out) == before                 # same checkpoint files, none rewritten
    tm = tables["timing"].set_index("analysis")
    assert tm.points_computed.sum() == 0
    assert tm.points_resumed["total (wall, before writing the page)"] == len(before)
    assert t_second < t_first
    # the page says the run was resumed, and gives each resumed step the time its real work took in the first run
    page = (out / "results.md").read_text()
    assert "**This run was resumed**" in page
    steps, fresh = tm.iloc[:-1], first["timing"].set_index("analysis").iloc[:-1]
    worked = steps.points_resumed + steps.solves_resumed > 0
    assert worked.sum() >= 5 and (steps.resumed == worked).all() and steps.solves_computed.sum() == 0
    for name in steps.index[worked]:
        assert steps.fresh_time_s[name] == fresh.time_s[name], name
    pd.testing.assert_frame_equal(tables["global_ratio_optima"], first["global_ratio_optima"])
    pd.testing.assert_frame_equal(tables["sensitivity"], first["sensitivity"])


def test_cli_report_options():
    from codesign.cli import build_parser, report
    a = build_parser().parse_args(["report", "--out", "x", "--samples", "3000", "--seed", "2", "--docs", "d.md",
                                   "--scheduler", "tcp://h:1", "--workers", "2"])
    assert (a.out, a.samples, a.seed, a.docs, a.scheduler, a.workers) == ("x", 3000, 2, "d.md", "tcp://h:1", 2)
    assert a.func is report.run


def test_task_section_has_designs_prices_and_the_front(run):
    out, _, T, _ = run
    d = T["task_designs"]
    assert list(d.technology) == ["gen2", "gen3", "hd"] and (d.status == "converged").all()
    assert (d.reach_m >= 0.85 - 1e-6).all()                      # the task keeps its reach
    c = T["task_constraints"]
    assert set(c.technology) == {"gen2", "gen3", "hd"} and c.price_per_unit.notna().all()
    assert c.what.str.startswith("task ").any()                 # a task requirement is active somewhere
    f = T["pareto_payload"]
    assert (f.status == "converged").all() and len(f) >= 3
    # more payload, bigger actuators: the arm gets heavier and the best achievable safe speed no higher
    assert f.actuator_mass_kg.iloc[-1] > f.actuator_mass_kg.iloc[0]
    assert f.objective.iloc[-1] <= f.objective.iloc[0] * (1 + 1e-9)
    page = (out / "results.md").read_text()
    assert "## 10 Task problems" in page and "(figures/pareto_payload_gen2.png)" in page


CYCLE_FILE = ROOT / "problems" / "ur5e_cycle_gen2.toml"
CYCLE_SEGMENTS = load_path_file(CYCLE_FILE, 6, default_catalogue()).segments


def _evaluate_path(run_cli, out, tech, ratio):
    rc, stdout, _ = run_cli("evaluate", "--path", CYCLE_FILE, "--tech", tech, "--ratio", repr(float(ratio)),
                            "--grid-points", GRID.cycle_grid_points, "--out", out, "--json")
    assert rc == 0
    return json.loads(stdout)


def test_cycle_section_agrees_with_evaluate_path(run, run_cli, tmp_path):
    """The report's cycle times are those of `codesign evaluate --path` (HD 100:1) and of
    codesign.evaluate_path (the fastest fixed design) at the same designs: independent entries that
    build their own model and path; and its derived columns follow from its times."""
    _, _, T, _ = run
    d = T["cycle_designs"].set_index("design")
    opt = T["global_ratio_optima"].set_index("technology")
    assert list(d.index[:1 + len(TECHS)]) == [HD_100] + [f"{LABEL[t]} {opt.ratio_opt[t]:.3g}:1 (global-ratio optimum)"
                                                        for t in TECHS]
    assert (d.status == "converged").all() and (d.grid_points == GRID.cycle_grid_points).all()
    hd = _evaluate_path(run_cli, tmp_path / "hd", "hd", 100.0)
    assert d.cycle_time_s[HD_100] == pytest.approx(hd["cycle_time_s"], rel=1e-9)
    assert d.cycle_time_2N_s[HD_100] == pytest.approx(hd["grid_convergence"]["time_2N_s"], rel=1e-9)
    fixed = d[d.source == "section 1 optimum"]
    fast = fixed.loc[fixed.cycle_time_s.idxmin()]
    ev, _ = codesign.evaluate_path(CYCLE_FILE, fast.technology, ratio=fast.ratio,
                                   grid_points=GRID.cycle_grid_points, convergence=False)     # the Python entry
    assert fast.cycle_time_s == pytest.approx(ev["cycle_time_s"], rel=1e-9)
    assert fast.hd_100_cycle_time_s == pytest.approx(ev["hd_100_cycle_time_s"], rel=1e-9)
    assert fast.shorter_cycle_than_hd_100 == pytest.approx(ev["shorter_cycle_than_hd_100"], rel=1e-9)
    # the % column from the times, the grid check from both grids, R from section 1's M_gm
    assert np.allclose(d.shorter_cycle_than_hd_100, 1 - d.cycle_time_s / d.cycle_time_s[HD_100])
    assert np.allclose(d.grid_relative_difference, abs(d.cycle_time_s - d.cycle_time_2N_s) / d.cycle_time_2N_s)
    assert np.allclose(fixed.R_100_HD, opt.R_100_HD_opt[fixed.technology].values)


def test_cycle_limiting_shares_and_the_codesign(run):
    out, _, T, _ = run
    d = T["cycle_designs"].set_index("design")
    shares = d[[f"share_{f}" for f in FAMILIES]]
    assert ((shares >= 0) & (shares <= 1)).all().all() and np.allclose(shares.sum(axis=1), 1.0)
    # the shares of the drawn profiles, counted again from their per-point limiting constraints
    prof = T["cycle_profiles"]
    drawn = list(dict.fromkeys(prof.design))
    assert drawn[0] == HD_100 and len(drawn) == 2
    assert drawn[1] == d[d.index != HD_100].cycle_time_s.idxmin()              # the fastest design
    for name in drawn:
        p = prof[(prof.design == name) & (prof.limiting != "rest")]
        assert len(p) == len(CYCLE_SEGMENTS) * (GRID.cycle_grid_points - 1)
        assert d.share_safety[name] == pytest.approx((p.limiting == "safety").mean())
        assert d.share_motor_speed[name] == pytest.approx(p.limiting.str.startswith("motor_speed").mean())
        assert d.share_motor_envelope[name] == pytest.approx(p.limiting.str.startswith("torque_speed").mean())
        # where the safety row is active, the tool-point speed is at the permissible speed
        on = p[(p.limiting == "safety") & (p.limiting_margin < 1e-3)]
        assert len(on) and np.allclose(on.tool_speed_m_s, on.permissible_speed_m_s, rtol=2e-3)
        assert (p.tool_speed_m_s <= p.permissible_speed_m_s * (1 + 1e-4)).all()
    # the co-design: no longer than its start design, its reported time re-found, its design in bounds
    cd, start = d.loc[CODESIGN], d.loc[CODESIGN_START]
    assert cd.cycle_time_s <= start.cycle_time_s * (1 + 1e-9)
    assert cd.cycle_time_s == pytest.approx(cd.solve_cycle_time_s, rel=1e-6)
    assert [start[f"ratio_j{j}"] for j in range(1, 7)] == [40.0] * 6        # the file's initial gearing
    r = np.array([cd[f"ratio_j{j}"] for j in range(1, 7)])
    assert np.all((r >= 5 * (1 - 1e-6)) & (r <= 200 * (1 + 1e-6)))
    page = (out / "results.md").read_text()
    assert "## 11 Safe cycle time on a task path" in page and "(figures/cycle_speed_profile.png)" in page
    assert f"HD 100:1 takes {d.cycle_time_s[HD_100]:.3f} s" in page


FRONT_FILE = ROOT / "problems" / "ur5e_cycle_pareto_gen2.toml"


def test_cycle_front_is_a_front_within_its_bounds(run, run_cli, tmp_path):
    """The cycle-time Pareto front (table cycle_pareto): its bounds are the grid's fractions of HD
    100:1's cycle time, which `codesign evaluate --path` finds again; the lowest M_gm does not rise
    as the bound loosens; each converged point's cycle, re-solved by codesign.evaluate_path at its
    design, is within its bound; the cycle co-design (the fastest cycle, same path, grid and
    constraints) is feasible for every bound it meets, so no front point there has a higher M_gm."""
    out, _, T, _ = run
    f = T["cycle_pareto"]
    assert list(f.bound_fraction_of_hd_100) == list(GRID.cycle_front) and (f.grid_points == GRID.cycle_grid_points).all()
    hd = _evaluate_path(run_cli, tmp_path / "hd", "hd", 100.0)     # the same path as ur5e_cycle_gen2's
    assert f.hd_100_cycle_time_s.iloc[0] == pytest.approx(hd["cycle_time_s"], rel=1e-9)
    assert np.allclose(f.max_cycle_time_s, f.bound_fraction_of_hd_100 * hd["cycle_time_s"], rtol=1e-12)
    ref = T["global_ratio_sweep"]
    ref = ref[(ref.technology == "hd") & np.isclose(ref.ratio, 100.0)].M_gm_kg.iloc[0]
    assert (f.hd_100_M_gm_kg == ref).all()
    ok = f[f.status == "converged"].sort_values("max_cycle_time_s")
    assert len(ok) >= 3, f[["max_cycle_time_s", "status"]]
    assert (np.diff(ok.M_gm_smooth_kg) <= 1e-4 * ok.M_gm_smooth_kg.iloc[:-1]).all(), ok.M_gm_smooth_kg
    assert np.allclose(ok.R_100_HD, ref / ok.M_gm_kg)
    assert (ok.total_arm_mass_kg <= 20.6 * (1 + 1e-6)).all()           # the file's max_total_mass_kg
    for r in ok.itertuples():
        ev, _ = codesign.evaluate_path(FRONT_FILE, "gen2", ratios=[getattr(r, f"ratio_j{j}") for j in range(1, 7)],
                                       torques=[getattr(r, f"torque_j{j}_N_m") for j in range(1, 7)],
                                       grid_points=GRID.cycle_grid_points, convergence=False, compare_hd=False)
        assert ev["cycle_time_s"] == pytest.approx(r.cycle_time_s, rel=1e-6)
        assert ev["cycle_time_s"] <= r.max_cycle_time_s * (1 + 1e-3)   # the one NLP's b floor: 0.01 % above
    cd = T["cycle_designs"].set_index("design").loc[CODESIGN]
    assert (f.max_cycle_time_s >= cd.cycle_time_s * (1 - 1e-3)).all()   # no bound tighter than the fastest cycle
    meets = ok[ok.max_cycle_time_s >= cd.cycle_time_s]
    assert len(meets) and (meets.M_gm_kg <= ref / cd.R_100_HD * (1 + 1e-2)).all()
    page = (out / "results.md").read_text()
    assert "**The cycle-time Pareto front.**" in page and "Table `cycle_pareto`" in page
    assert "(figures/cycle_pareto_gen2.png)" in page and "*cycle_pareto_gen2: Pareto front of" in page
    assert f"| {ok.max_cycle_time_s.iloc[0]:.3f} |" in page
    for r in f[f.status != "converged"].itertuples():
        assert f"{r.max_cycle_time_s:.3f} s ({r.status})" in page


def test_paper_sections_only(tmp_path):
    """ReportGrid.beyond_paper off (--fidelity's preset run): sections 1 to 9 and the timing, the same
    paper analyses as the whole report's, no task problem, front or cycle solved, drawn or tabled."""
    import dataclasses
    out = tmp_path / "paper"
    # an earlier whole report's section 10 and 11 files in the folder are not left beside the new page
    for stale in (out / "tables" / "cycle_designs.csv", out / "figures" / "cycle_pareto_gen2.pdf"):
        stale.parent.mkdir(parents=True, exist_ok=True)
        stale.write_text("stale")
    tables = build_report(out, SPEC, progress=False, grid=dataclasses.replace(GRID, beyond_paper=False))
    beyond_tables = {"task_designs", "task_constraints", "pareto_payload", "cycle_designs", "cycle_profiles",
                     "cycle_pareto"}
    assert set(tables) == set(TABLES) - beyond_tables
    assert {p.stem for p in (out / "tables").glob("*.csv")} == set(TABLES) - beyond_tables
    beyond_figures = {"pareto_payload_gen2", "cycle_speed_profile", "cycle_pareto_gen2"}
    assert not any((out / "figures").glob("cycle_pareto_gen2.*"))
    written = {p.stem for p in (out / "figures").glob("*.png")}
    assert written == set(FIGURES) - beyond_figures
    assert not (out / "solves" / "ur5e_task_gen2").exists() and not (out / "solves" / "ur5e_cycle_gen2").exists()
    page = (out / "results.md").read_text()
    assert "## 9 Comparison" in page and "## 12 Timing" in page
    assert "## 10 " not in page and "## 11 " not in page and "(#10-task-problems)" not in page
    steps = set(tables["timing"].analysis)
    assert not any(s.startswith(("lane:", "task problems", "payload Pareto", "safe cycle time")) for s in steps)
    assert "per-joint IPOPT solves (Table 3)" in steps


def test_no_cycle_runs_sections_1_to_10(tmp_path):
    """ReportGrid.cycle_section off (--no-cycle): the paper's analyses and section 10 (the task problems
    and their payload front), no cycle co-design, front or fixed-design profile solved, drawn or tabled;
    an earlier whole report's section 11 files are not left beside the page."""
    import dataclasses
    from codesign.study.report.grids import CYCLE_FIGURES, CYCLE_TABLES
    out = tmp_path / "no_cycle"
    for stale in (out / "tables" / "cycle_profiles.csv", out / "figures" / "cycle_speed_profile.png"):
        stale.parent.mkdir(parents=True, exist_ok=True)
        stale.write_text("stale")
    grid = dataclasses.replace(GRID, cycle_section=False)
    assert grid.beyond_paper and not grid.cycle
    tables = build_report(out, SPEC, progress=False, grid=grid)
    assert set(tables) == set(TABLES) - set(CYCLE_TABLES)
    assert {p.stem for p in (out / "tables").glob("*.csv")} == set(TABLES) - set(CYCLE_TABLES)
    assert {p.stem for p in (out / "figures").glob("*.png")} == set(FIGURES) - set(CYCLE_FIGURES)
    assert not any((out / "figures").glob("cycle_*"))
    assert len(tables["task_designs"]) == 3 and len(tables["pareto_payload"]) > 0
    assert (out / "solves" / "ur5e_task_gen2").exists() and not (out / "solves" / "ur5e_cycle_gen2").exists()
    assert not any((out / "solves").glob("pareto_cycle_time*"))
    page = (out / "results.md").read_text()
    assert "## 10 Task problems" in page and "(#10-task-problems)" in page and "## 12 Timing" in page
    assert "## 11 " not in page and "(#11-safe-cycle-time" not in page and "`--no-cycle`" in page
    timing = tables["timing"].set_index("analysis")
    steps = set(timing.index)
    # the task problems and their front in a lane of their own (the cycle's lanes are not started)
    lanes = {s for s in steps if s.startswith("lane:")}
    assert lanes == {"lane: task problems and the payload front (a worker process; overlaps the rows below it)"}
    assert {"task problems (IPOPT solves) (in the lane)",
            "payload Pareto front (IPOPT solves along the front) (in the lane)"} <= steps
    assert timing.loc["task problems (IPOPT solves) (in the lane)", "solves_computed"] == 3
    assert not any(s.startswith(("safe cycle time", "cycle")) for s in steps)
