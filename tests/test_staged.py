"""The staged solve (starts on a sub-sample, refine on the full sample) against the plain
full-sample multistart, and progress while a start runs."""
import csv
import json
import re
import dataclasses

import numpy as np
import pytest

from codesign.problem import load_problem
from codesign.solve import DesignNLP, solve
from codesign.solve import ipopt, multistart
from codesign.solve import staged
from codesign.solve.staged import presolve_plan, presolve_size, subsample

BODY = """[problem]
name = "staged"
technology = "gen2"
[variables.gear_ratios]
lower = 5.0
upper = 200.0
initial = 40.0
unit = "-"
[objective]
kind = "M_gm_smooth"
region = "chest"
smoothing = 0.03
[constraints]
payload_kg = 3.0
[sample]
n_raw = 12000
seed = 5
[solver]
multistart = 3
presolve_poses = 1500
"""


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    path = tmp_path_factory.mktemp("staged") / "staged.toml"
    path.write_text(BODY)
    return load_problem(path)


@pytest.mark.slow
def test_staged_matches_full_sample_multistart(problem, tmp_path, monkeypatch):
    lines = []
    monkeypatch.setattr(ipopt, "PROGRESS_EVERY_S", 0.0)   # an iteration line at every iteration
    staged = solve(problem, tmp_path / "s", progress=lines.append)
    full = solve(dataclasses.replace(problem, solver=dataclasses.replace(problem.solver, presolve_poses=0)),
                 progress=lambda *a: None)
    assert staged.success and full.success
    stages = [s.stage for s in staged.starts]
    assert stages[:3] == ["presolve"] * 3 and stages[3:] == ["refine"]
    assert all(s.stage == "full" for s in full.starts)
    # the refined optimum is the full-sample problem's: same objective (on the same sample) and design
    assert staged.fun == pytest.approx(full.fun, rel=1e-5)
    assert np.allclose(staged.x, full.x, rtol=2e-3, atol=1e-3)
    nlp = DesignNLP(problem)
    assert nlp.metric_value(staged.x)[0] == pytest.approx(staged.fun, rel=1e-10)
    # progress: iteration lines with objective and violation, and one line per start
    it_lines = [ln for ln in lines if "iteration" in ln]
    assert any("presolve iteration" in ln for ln in it_lines) and any("refine iteration" in ln for ln in it_lines)
    assert all("constraint violation" in ln for ln in it_lines)
    # starts.csv holds every start, with its stage
    rows = list(csv.DictReader(open(tmp_path / "s" / "starts.csv")))
    assert [r["stage"] for r in rows] == stages
    assert staged["solver"]["presolve"]["poses"] == 1500
    # each stage's IPOPT options recorded, in result.json too: the sub-sample starts' (no second-order
    # corrections, the loose tol) beside the refine's, which the record's own "options" are
    recorded = json.loads((tmp_path / "s" / "result.json").read_text())["solver"]
    pre_opts, refine_opts = recorded["presolve"]["options"], recorded["options"]
    assert pre_opts["ipopt.max_soc"] == 0 and pre_opts["ipopt.tol"] == 3e-3
    assert pre_opts["ipopt.limited_memory_aug_solver"] == "extended"
    assert refine_opts["ipopt.tol"] == 1e-4 and refine_opts["ipopt.warm_start_init_point"] == "yes"
    assert "ipopt.max_soc" not in refine_opts and "ipopt.warm_start_init_point" not in pre_opts
    assert staged["solver"]["path"]["kind"] == "staged" and staged["solver"]["path"]["presolve_poses"] == 1500
    assert any(ln.strip().startswith("path: staged, every start on 1500 poses") for ln in lines)
    # the sub-sample stage ends by IPOPT's convergence test, not by the iteration cap
    assert all(s.return_status == "Solve_Succeeded" for s in staged.starts[:3])
    # each start line ends with the stage's elapsed time (and the time left while starts remain)
    start_lines = [ln for ln in lines if ln.startswith(("  start ", "  refine start "))]
    assert start_lines and all(re.search(r"\(elapsed [^)]+\)$", ln) for ln in start_lines)
    assert "left)" in start_lines[0] and "left" not in start_lines[-1]
    # one numbering: the message names the best start as best_start and starts.csv do (from 1)
    assert staged.message.endswith(f"best is start {staged.best_start}")
    assert staged.best_start in {int(r["start"]) for r in rows}


@pytest.mark.slow
def test_starts_are_written_as_each_start_ends(problem, tmp_path, monkeypatch):
    seen = []
    real = multistart.run_start

    def spy(nlp, k, *a, **kw):
        # before start k runs, starts.csv already has the k starts before it; while the solve
        # runs it grows in the output transaction's fresh folder beside --out
        paths = list(tmp_path.glob(".o.new-*/starts.csv"))
        n = sum(1 for _ in open(paths[0])) - 1 if paths else 0
        seen.append(n)
        return real(nlp, k, *a, **kw)
    monkeypatch.setattr(multistart, "run_start", spy)
    prob = dataclasses.replace(problem, solver=dataclasses.replace(problem.solver, presolve_poses=0))
    solve(prob, tmp_path / "o", progress=lambda *a: None)
    assert seen == [0, 1, 2]


def test_presolve_size_follows_the_sample(problem):
    # problem's floor 1500: a fixed share of the sample above it, at most a quarter of the
    # sample, off only when a quarter is below MIN_POSES (1000)
    assert staged.MIN_POSES == 1000
    assert presolve_size(problem, 8000) == 1500
    assert presolve_size(problem, 5000) == 1250              # a small sample: a quarter of it
    assert presolve_size(problem, 4000) == 1000
    assert presolve_size(problem, 3999) == 0                 # too small to stage: solved whole
    assert presolve_size(problem, 10000, presolve_poses=4000) == 2500   # a quarter: 10000 // 4
    assert presolve_size(problem, 100_000) == 2000           # 2 % of the sample, above the floor 1500
    assert presolve_size(problem, 10 ** 6) == 20000          # 2 % of 10^6 exceeds the floor
    assert presolve_size(problem, 10 ** 6, presolve_poses=30000) == 30000
    assert presolve_size(problem, 10 ** 6, presolve_poses=0) == 0
    off = dataclasses.replace(problem, solver=dataclasses.replace(problem.solver, presolve_poses=0))
    assert presolve_size(off, 10 ** 6) == 0
    n, why = presolve_plan(problem, 10000, presolve_poses=4000)
    assert "quarter" in why and "16000" in why            # the reason names what the floor needed
    assert "fewer than 4 x 1000" in presolve_plan(problem, 3999)[1]
    nlp = DesignNLP(problem)
    sub = subsample(nlp.sample, 1000)
    assert sub.n == 1000 and np.array_equal(sub.q, nlp.sample.q[:1000])


def test_presolve_band_widens_as_the_cube_root():
    assert staged.presolve_band(0.02, 8000, 1000) == pytest.approx(0.04)
    assert staged.presolve_band(0.02, 1000, 1000) == pytest.approx(0.02)


def test_dominance_drops_only_clearly_trailing_feasible_starts():
    d = staged._Dominance()
    assert not d(100, 5.0, 0.0)                              # nothing finished yet
    d.finished(-1.0)                                         # best scaled (minimised) objective -1
    after, m = staged.DROP_AFTER, staged.DROP_MARGIN
    assert d(after, -1.0 + 1.5 * m, 0.0)                     # trails by 1.5 margins: dropped
    assert not d(after, -1.0 + 0.5 * m, 0.0)                 # within the margin
    assert not d(after - 1, 0.0, 0.0)                        # too early
    assert not d(after, 0.0, 10 * staged.DROP_VIOLATION)     # infeasible: may still improve
    d.finished(-2.0)
    assert d(after, -2.0 + 1.5 * 2 * m, 0.0) and not d(after, -2.0 + 0.5 * 2 * m, 0.0)


def test_a_dominated_start_is_stopped_by_ipopt(problem, monkeypatch):
    # a margin of -1: every start past DROP_AFTER iterations "trails" the first finished one
    monkeypatch.setattr(staged, "DROP_MARGIN", -1.0)
    monkeypatch.setattr(staged, "DROP_AFTER", 1)
    res = solve(problem, progress=lambda *a: None)
    pre = [s for s in res.starts if s.stage == "presolve"]
    assert pre[0].status == "converged"
    later = pre[1:]
    assert later and all(s.status == "dropped" and s.return_status == "User_Requested_Stop" for s in later)
    assert all(s.iterations <= 1 for s in later)             # stopped at the iteration callback of iteration 1
    assert res.success and res["solver"]["presolve"]["n_dropped"] == len(later)


def test_the_solve_states_its_path(problem):
    lines = []
    res = solve(dataclasses.replace(problem, solver=dataclasses.replace(problem.solver, presolve_poses=0)),
                progress=lines.append)
    assert any(ln.strip() == "path: full-sample multistart (presolve_poses = 0)" for ln in lines)
    assert res["solver"]["path"] == {"kind": "full", "presolve_poses": 0, "middle_poses": 0, "reason": "presolve_poses = 0",
                                        "warm_start": False}


@pytest.mark.slow
def test_cli_presolve_poses_overrides_the_problem(problem, tmp_path):
    import json
    from codesign.cli import build_parser, main
    ap = build_parser()
    with pytest.raises(SystemExit):
        ap.parse_args(["solve", str(problem.path), "--presolve-poses", "-1"])     # a count >= 0
    out = tmp_path / "cli"
    assert main(["solve", str(problem.path), "--presolve-poses", "0", "--out", str(out), "--quiet"]) == 0
    rec = json.loads((out / "result.json").read_text())
    assert rec["solver"]["path"] == {"kind": "full", "presolve_poses": 0, "middle_poses": 0, "reason": "presolve_poses = 0",
                                        "warm_start": False}
    assert {s["stage"] for s in rec["solver"]["starts"]} == {"full"}


def test_a_middle_stage_between_the_sub_sample_and_the_full_sample(problem, tmp_path):
    """A sample MIDDLE_RATIO times the sub-sample's: the picked start is refined on the middle sample
    (the geometric mean of the two sizes) and then on all poses, to the full-sample multistart's
    optimum (how many full-sample iterations it saves is benchmarks/bench_joint_solve.py's); the
    stages, starts.csv and the solver record say so; a smaller sample or a [path] problem (an
    iteration there is the profile's work) has no middle stage."""
    big = dataclasses.replace(problem, sample=dataclasses.replace(problem.sample, n_raw=40000),
                              solver=dataclasses.replace(problem.solver, presolve_poses=1000))
    n = DesignNLP(big).sample.n
    n_sub = presolve_size(big, n)
    assert n >= staged.MIDDLE_RATIO * n_sub
    n_mid = staged.middle_size(big, n, n_sub)
    assert n_mid == round((n * n_sub) ** 0.5) and n_sub < n_mid < n
    assert staged.middle_size(big, staged.MIDDLE_RATIO * n_sub - 1, n_sub) == 0
    from pathlib import Path
    cycle = load_problem(Path(__file__).resolve().parent.parent / "problems" / "ur5e_cycle_pareto_gen2.toml")
    assert cycle.task_path is not None and staged.middle_size(cycle, 10 ** 6, 1000) == 0
    lines = []
    res = solve(big, tmp_path / "m", progress=lines.append)
    assert any(ln.strip() == f"path: staged, every start on {n_sub} poses (presolve_poses = 1000 (above 2 % of the "
               f"sample)), the best refined on {n_mid} poses, then on all {n}" for ln in lines), lines[:3]
    assert res["solver"]["path"]["middle_poses"] == n_mid
    full = solve(dataclasses.replace(big, solver=dataclasses.replace(big.solver, presolve_poses=0)),
                 progress=lambda *a: None)
    assert res.success and full.success
    stages = [s.stage for s in res.starts]
    assert stages == ["presolve"] * 3 + ["middle", "refine"]
    assert [r["stage"] for r in csv.DictReader(open(tmp_path / "m" / "starts.csv"))] == stages
    assert res["solver"]["middle"]["poses"] == n_mid and res["solver"]["middle"]["n_converged"] == 1
    mid_opts = res["solver"]["middle"]["options"]        # the middle stage: warm, at the refine's tol
    assert mid_opts["ipopt.warm_start_init_point"] == "yes" and mid_opts["ipopt.tol"] == 1e-4
    assert res.fun == pytest.approx(full.fun, rel=1e-5)
    # a flat optimum: joint 2's ratio within a few % (44.4 and 45.6) at the same M_gm to 1e-5
    assert np.allclose(res.x, full.x, rtol=5e-2, atol=1e-3)
    middle, refine = res.starts[3], res.starts[4]
    # solve.log holds each stage's whole IPOPT log: the middle and refine solvers are both built
    # (their log file opened) before either runs, and neither overwrites the other's part
    parts = (tmp_path / "m" / "solve.log").read_text().split("===== ")[1:]
    assert [p.split(" (")[0] for p in parts] == ["start 1/3", "start 2/3", "start 3/3", f"middle start {middle.index + 1}",
                                                 f"refine start {refine.index + 1}"]
    for part, st in zip(parts, res.starts):
        assert part.count("EXIT:") == 1 and f"Number of Iterations....: {st.iterations}\n" in part, part[:300]
    assert middle.index == refine.index and middle.x0 == refine.x0 == res.starts[middle.index].x0
    # with the ratio out of reach, the sub-sample optimum goes straight to the full-sample refine
    orig = staged.MIDDLE_RATIO
    try:
        staged.MIDDLE_RATIO = 10 ** 9
        direct = solve(big, progress=lambda *a: None)
    finally:
        staged.MIDDLE_RATIO = orig
    assert [s.stage for s in direct.starts][-1] == "refine" and "middle" not in [s.stage for s in direct.starts]
    assert direct["solver"]["middle"] is None and direct.fun == pytest.approx(res.fun, rel=1e-5)
