"""A solve's set-up reads what it drew before from the cache (the pose sample, the task poses, the
multistart's Latin hypercube) instead of drawing again: the same numbers as a fresh draw, and
no scipy.stats (about a second to import) in a warm solve."""
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import qmc

from codesign.metric.sampling import draw
from codesign.problem import load_problem
from codesign.solve.ipopt import start_points
from codesign.solve.nlp import DesignNLP
from codesign.infra.cache import cache_root

ROOT = Path(__file__).resolve().parents[1]
TASK_PROBLEM = ROOT / "problems" / "ur5e_task_gen2.toml"


def _small(path, n_raw=3000, seed=3):
    p = load_problem(path)
    return dataclasses.replace(p, sample=dataclasses.replace(p.sample, n_raw=n_raw, seed=seed))


def test_the_kept_sample_and_task_poses_are_a_fresh_draws():
    prob = _small(TASK_PROBLEM)
    nlp = DesignNLP(prob)
    fresh = draw(nlp.model, prob.sample)                      # sampling.draw on the solve's own model
    assert np.array_equal(nlp.sample.q, fresh.q) and np.array_equal(nlp.sample.det, fresh.det)
    assert nlp.sample.poses_digest() == fresh.poses_digest()
    n_raw = 4 * prob.task.n_poses                             # task_constraints.TASK_DRAW_FACTOR raw poses
    task = draw(nlp.model, dataclasses.replace(prob.sample, n_raw=n_raw), for_median=False).q
    assert np.array_equal(nlp.task_poses, task[:prob.task.n_poses])


def test_start_points_are_scipys_latin_hypercube_and_survive_a_damaged_entry(capsys, monkeypatch, tmp_path):
    monkeypatch.setenv("CODESIGN_CACHE", str(tmp_path))        # a private cache: its entries are damaged below
    z = np.full(5, 0.5)
    want = qmc.LatinHypercube(d=5, seed=np.random.default_rng(11)).random(3)
    got = start_points(z, 4, 11)
    assert np.array_equal(got[0], z) and np.array_equal(np.array(got[1:]), want)
    for entry in (cache_root() / "start_points").glob("*.npz"):
        entry.write_bytes(b"garbage")                          # every kept hypercube damaged
    again = start_points(z, 4, 11)
    assert np.array_equal(np.array(again[1:]), want)
    assert "recomputing" in capsys.readouterr().err
    assert len(start_points(z, 1, 11)) == 1                    # the initial guess alone: no hypercube


@pytest.mark.subprocess
def test_a_warm_solves_set_up_does_not_import_scipy_stats(run_python_subprocess):
    code = ("import sys, dataclasses\n"
            "from codesign.problem import load_problem\n"
            "from codesign.solve.nlp import DesignNLP\n"
            f"p = load_problem({str(TASK_PROBLEM)!r})\n"
            "p = dataclasses.replace(p, sample=dataclasses.replace(p.sample, n_raw=3000, seed=3))\n"
            "nlp = DesignNLP(p)\n"
            "nlp.starts()\n"
            "print('scipy.stats' in sys.modules)\n")
    runs = [run_python_subprocess(code) for _ in range(2)]
    for r in runs:
        assert r.returncode == 0, r.stderr
    assert runs[1].stdout.strip() == "False"                 # warm: the cache holds every draw
