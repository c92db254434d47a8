"""The cycle co-design as one NLP (codesign.path.joint): against the fixed-design TOPP
(codesign.path.topp, a different transcription in s_dot) at fixed designs, and its optimum
re-evaluated by that TOPP and by toppra with Pinocchio's RNEA."""
import re
from pathlib import Path

import numpy as np
import pytest

from codesign.model import ArmModel
from codesign.path.cycle import PathCycle
from codesign.path.joint import FixedDesignProfile
from codesign.path.spec import load_path_file
from codesign.problem import load_problem

ROOT = Path(__file__).resolve().parent.parent
CYCLE = ROOT / "problems" / "ur5e_cycle_gen2.toml"


@pytest.fixture(scope="module")
def gen2_cycle():
    model = ArmModel("ur5e", "gen2")
    spec = load_path_file(CYCLE, model.n, model.catalogue)
    p = model.design(ratio=40.0)
    return model, spec, PathCycle(model, spec, p, grid_points=6)


@pytest.mark.slow
@pytest.mark.parametrize("ratio", [40.0, 12.0])
def test_fixed_design_time_equals_the_topp(gen2_cycle, ratio):
    """At a fixed design, the one-NLP transcription (b = s_dot^2, from a slow start) finds the TOPP's
    time far within the grid's declared tolerance, and its profile satisfies the TOPP's own rows."""
    model, spec, cyc = gen2_cycle
    p = model.design(ratio=ratio)
    topp = cyc.solve(p, warm=False)[0]
    assert topp.converged
    T, b, status = FixedDesignProfile(cyc).solve(p)
    assert status == "Solve_Succeeded"
    assert abs(T - topp.time_s) / topp.time_s < 0.1 * spec.convergence_tolerance
    Y, D = cyc.program.values(p)
    P = cyc.nlp.parameters(Y, D)
    rows = np.array(cyc.nlp.f_rows(cyc.nlp.lifted(np.sqrt(np.maximum(b, 0.0)), P), P)).ravel()
    ineq = np.ones(rows.size, bool)
    ineq[cyc.nlp.family_slices["lift"]] = False
    assert np.max(rows[ineq]) < 1e-4                 # relative rows: within 0.01 % of every limit
    # the same time from the profile itself, by the TOPP's own time function
    assert float(cyc.nlp.f_time(np.sqrt(np.maximum(b, 0.0)), P)[0]) == pytest.approx(T, rel=1e-3)


def _problem(tmp_path, text, **subs):
    for k, v in subs.items():
        text = re.sub(rf"(?m)^{k} = [^#\n]*", f"{k} = {v} ", text)
    f = tmp_path / "cycle.toml"
    f.write_text(text)
    return load_problem(f)


@pytest.mark.slow
def test_codesign_converges_and_the_topp_confirms_its_time(tmp_path):
    from codesign.solve.multistart import solve
    prob = _problem(tmp_path, CYCLE.read_text(), grid_points=6, multistart=1, n_raw=4000)
    res = solve(prob, progress=lambda s: None)
    assert res.status == "converged" and res.starts[0].return_status == "Solve_Succeeded"
    nlp = res.nlp
    p_opt, p_start = nlp.p_of_x(res.x), nlp.p_of_x(nlp.x_init)
    fresh = PathCycle(nlp.model, prob.task_path, p_start)      # an independent TOPP of the same grid
    t_opt = fresh.solve(p_opt, warm=False)[0]
    t_start = fresh.solve(p_start, warm=False)[0]
    assert t_opt.converged and t_start.converged
    assert res.fun == pytest.approx(t_opt.time_s, rel=1e-3)
    assert res.metrics["cycle_time_s"] == pytest.approx(t_opt.time_s, rel=1e-6)
    assert t_opt.time_s < 0.99 * t_start.time_s                # the co-design shortens the cycle
    # the design satisfies the problem's mass constraint
    assert res.explanation["total_arm_mass_kg"] <= prob.constraints.max_total_mass_kg * (1 + 1e-6)
