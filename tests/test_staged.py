"""The staged solve (starts on a sub-sample, refine on the full sample) against the plain
full-sample multistart, and progress while a start runs."""
import csv
import dataclasses

import numpy as np
import pytest

from codesign.problem import load_problem
from codesign.solve import DesignNLP, solve
from codesign.solve import multistart
from codesign.solve.staged import presolve_size, subsample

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


def test_staged_matches_full_sample_multistart(problem, tmp_path, monkeypatch):
    lines = []
    monkeypatch.setattr(multistart, "PROGRESS_EVERY_S", 0.0)   # an iteration line at every iteration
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


def test_presolve_size_and_subsample(problem):
    assert presolve_size(problem, 6000) == 1500
    assert presolve_size(problem, 5999) == 0          # the sample must be >= 4x the sub-sample
    off = dataclasses.replace(problem, solver=dataclasses.replace(problem.solver, presolve_poses=0))
    assert presolve_size(off, 10 ** 6) == 0
    nlp = DesignNLP(problem)
    sub = subsample(nlp.sample, 1000)
    assert sub.n == 1000 and np.array_equal(sub.q, nlp.sample.q[:1000])
