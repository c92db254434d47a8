"""The scripts in examples/ run as a user would run them, and do what they say."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.subprocess

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(name, *args):
    res = subprocess.run([sys.executable, str(EXAMPLES / name), *map(str, args)], capture_output=True, text=True,
                         timeout=600, env=os.environ.copy())
    assert res.returncode == 0, res.stderr[-3000:]
    return res.stdout


def test_examples_are_all_tested():
    assert {p.name for p in EXAMPLES.glob("*.py")} == {"evaluate_design.py", "sweep_ratios.py", "solve_problem.py",
                                                       "export_c.py", "path_cycle.py"}


@pytest.mark.slow
def test_path_cycle():
    out = _run("path_cycle.py")
    assert "% shorter cycle" in out and "segment 6 (abdomen)" in out


@pytest.mark.slow
def test_evaluate_design():
    out = _run("evaluate_design.py")
    assert "M_gm = " in out and "half way to the elbow" in out


@pytest.mark.slow
def test_sweep_ratios_writes_a_table_and_resumes(tmp_path):
    out = _run("sweep_ratios.py", tmp_path)
    assert (tmp_path / "sweep.csv").exists() and len(list((tmp_path / "points").glob("*.json"))) == 12
    stamps = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "points").glob("*.json")}
    assert _run("sweep_ratios.py", tmp_path) == out            # resumed: same table, nothing recomputed
    assert {p.name: p.stat().st_mtime_ns for p in (tmp_path / "points").glob("*.json")} == stamps


@pytest.mark.slow
def test_solve_problem_writes_its_files(tmp_path):
    out = _run("solve_problem.py", EXAMPLES.parent / "problems" / "default.toml", tmp_path)
    assert "converged" in out
    assert {p.name for p in tmp_path.iterdir()} >= {"result.json", "design.csv", "starts.csv", "solve.log",
                                                     "distribution.png"}


@pytest.mark.parametrize("name", ["export_c.py"])
def test_export_c_matches_python(name, tmp_path):
    out = _run(name, tmp_path)
    assert "C median" in out and (tmp_path / "model.json").exists()
