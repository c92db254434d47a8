"""codesign.solve.ipopt: the one IPOPT layer of solve, calibrate and pareto."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from codesign.solve import ipopt
from codesign.solve.result import Start


def _start(return_status):
    return Start(0, [0.0], ipopt.status_of(return_status), return_status, 1.0, [0.0], 3, 0.1, 0.0)


def test_one_definition_of_success():
    assert ipopt.status_of("Solve_Succeeded") == "converged"
    assert ipopt.status_of("Infeasible_Problem_Detected") == "infeasible"
    assert ipopt.status_of("Maximum_Iterations_Exceeded") == "Maximum_Iterations_Exceeded"   # verbatim
    assert ipopt.converged(_start("Solve_Succeeded"))
    assert not ipopt.converged(_start("Solved_To_Acceptable_Level"))          # solve: not a success
    assert ipopt.converged(_start("Solved_To_Acceptable_Level"), acceptable=True)   # calibrate declares it
    assert not ipopt.converged(_start("Maximum_Iterations_Exceeded"), acceptable=True)


def test_options_are_layered_with_the_problem_file_last():
    opts = ipopt.options({"ipopt.tol": 1e-8, "ipopt.max_iter": 300}, None, {"ipopt.tol": 1e-4},
                         user={"max_iter": 7})
    assert opts == {"print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-4, "ipopt.max_iter": 7}


@pytest.mark.slow               # scipy.stats: about 1 s to import, more on a busy machine
def test_start_points_are_a_seeded_latin_hypercube_after_the_first():
    first = np.array([0.25, 0.5, 0.75])
    zs = ipopt.start_points(first, 5, seed=3)
    assert len(zs) == 5 and np.array_equal(zs[0], first)
    lhs = np.array(zs[1:])
    assert lhs.shape == (4, 3) and np.all((lhs >= 0) & (lhs <= 1))
    # one point in each of the 4 strata of every variable
    assert all(sorted(np.floor(lhs[:, j] * 4).astype(int)) == [0, 1, 2, 3] for j in range(3))
    assert all(np.array_equal(a, b) for a, b in zip(zs, ipopt.start_points(first, 5, seed=3)))
    assert len(ipopt.start_points(first, 1, seed=3)) == 1


def test_a_start_record_leaves_out_the_raw_solution():
    st = _start("Solve_Succeeded")
    st.solution = {"x": np.zeros(1)}
    rec = st.record()
    assert rec["start"] == 1 and "index" not in rec and "solution" not in rec
    assert list(rec)[:3] == ["start", "x0", "status"]


# ---- every solver built here, with CasADi's bundled OpenBLAS on one thread ----------------------------
ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "codesign"

_CHILD = """
import ctypes, os
from pathlib import Path
import casadi as ca
import codesign.solve.ipopt as ipopt
x = ca.MX.sym("x")
ipopt.nlpsol("t", {"x": x, "f": (x - 1) ** 2}, {"print_time": False, "ipopt.sb": "yes", "ipopt.print_level": 0})
lib = ctypes.CDLL(str(Path(ca.__file__).parent / "libcasadi-tp-openblas.so.0"), mode=os.RTLD_NOLOAD)
print(lib.openblas_get_num_threads())
"""


def test_every_solver_is_built_by_the_ipopt_layer():
    allowed = {PKG / "solve" / "ipopt.py", PKG / "problem" / "ipopt_options.py"}   # the layer; the option check
    direct = [f"{p.relative_to(ROOT)}:{i + 1}" for p in sorted(PKG.rglob("*.py")) if p not in allowed
              for i, line in enumerate(p.read_text().splitlines()) if re.search(r"\bca\.nlpsol\(", line)]
    assert direct == []


@pytest.mark.subprocess
@pytest.mark.parametrize("env,want", [({}, "1"), ({"OPENBLAS_NUM_THREADS": "2"}, "2")])
def test_the_bundled_blas_runs_one_thread_unless_the_user_says(env, want, run_python_subprocess):
    if not (Path(__import__("casadi").__file__).parent / "libcasadi-tp-openblas.so.0").exists():
        pytest.skip("this CasADi build bundles no OpenBLAS")
    r = run_python_subprocess(_CHILD, timeout=120,
                              env={"OPENBLAS_NUM_THREADS": None, "OMP_NUM_THREADS": None, **env})
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == want
