"""Declared constraint rows (codesign.solve.rows): each requirement one block, stacked by one step."""
import math

import casadi as ca
import numpy as np
import pytest

from codesign.problem import load_problem
from codesign.solve import DesignNLP, solve
from codesign.solve.explain import total_masses
from codesign.solve.rows import Row, RowBlock, transcribe
from test_task import HEAD as TASK_HEAD, TASK

HEAD = TASK_HEAD          # a gen2 arm, per-joint-free ratio, reach and torques; no requirement yet
CONSTRAINTS = """[constraints]
payload_kg = 3.0
torque_safety_factor = 1.2
max_total_mass_kg = 40.0
max_M_gm_kg = 30.0
min_reachable_fraction = 0.2
"""


def test_transcribe_stacks_blocks_in_order_with_their_bounds():
    x = ca.MX.sym("x", 2)
    a = RowBlock("a", ca.vertcat(x[0], x[1]), (Row("a1", "-", 1.0), Row("a2", "-", 1.0, -1.0, 2.0)))
    b = RowBlock("b", x[0] * x[1], (Row("b1", "kg", 5.0, -math.inf, 1.0),), design=False)
    tr = transcribe([None, a, b])
    assert [blk.kind for blk in tr.blocks] == ["a", "b"]
    assert tr.slices == {"a": slice(0, 2), "b": slice(2, 3)}
    assert tr.lbg.tolist() == [0.0, -1.0, -math.inf] and tr.ubg.tolist() == [math.inf, 2.0, 1.0]
    assert [r.label for r in tr.rows] == ["a1", "a2", "b1"]
    assert len(tr.design_expressions) == 1                       # b is not a design requirement
    g = ca.Function("g", [x], [tr.g])(ca.DM([2.0, 3.0]))
    assert np.array(g).ravel().tolist() == [2.0, 3.0, 6.0]
    with pytest.raises(ValueError, match="'c': 2 expressions but 1 row records"):
        transcribe([RowBlock("c", ca.vertcat(x[0], x[1]), (Row("c1", "-", 1.0),))])
    assert transcribe([]).g is None


def test_every_requirement_is_one_block_and_its_rows_say_what_they_are(write_problem):
    """g of the built solver, at a design, is each block's requirement in its own terms: margins
    over their declared scales, within their declared bounds, in the declared order."""
    nlp = DesignNLP(load_problem(write_problem(HEAD + CONSTRAINTS)))
    nlp.build(None)
    tr = nlp.transcription
    assert [b.kind for b in tr.blocks] == ["payload_torque", "total_mass", "reachable_fraction", "M_gm"]
    m = nlp.model
    n_torque = len(m.torque_poses) * m.n
    assert tr.slices["payload_torque"] == slice(0, n_torque)
    assert len(nlp.rows) == n_torque + 3 == nlp.lbg.size == nlp.ubg.size

    z = np.linspace(0.2, 0.7, nlp.nx)
    x = nlp.x_of_z(z)
    p = nlp.p_of_x(x)
    g = np.array(nlp.solver.get_function("nlp_g")(z, [])).ravel()
    # holding torque: (T_j^2 - (sf tau_j)^2) / T_ref^2 at each torque pose, T_j the design's rated torque
    T = np.array(m.layout.split(p)[1], dtype=float).ravel()
    k = 0
    for q in m.torque_poses:
        tau = np.array(ca.Function("tau", [m.p], [m.gravity_torque(q, 3.0)])(p)).ravel()
        for j in range(m.n):
            row = nlp.rows[k]
            assert row.joint == j + 1 and row.unit == "(N m)^2" and (row.lower, row.upper) == (0.0, math.inf)
            assert g[k] * row.scale == pytest.approx(T[j] ** 2 - (1.2 * tau[j]) ** 2, rel=1e-9, abs=1e-9)
            k += 1
    mass_row, frac_row, mgm_row = nlp.rows[n_torque:]
    total = total_masses(nlp, p)["total_arm_mass_kg"]
    assert (mass_row.label, mass_row.unit, mass_row.scale) == ("max_total_mass_kg", "kg", 40.0)
    assert g[n_torque] == pytest.approx((40.0 - total) / 40.0, rel=1e-10)
    assert (frac_row.lower, frac_row.price_factor) == (0.2, 0.01)
    assert g[n_torque + 1] == pytest.approx(nlp.metric_value(x, "reachable_fraction")[0], rel=1e-10)
    assert (mgm_row.lower, mgm_row.upper, mgm_row.scale) == (-math.inf, 1.0, 30.0)
    assert g[n_torque + 2] * 30.0 == pytest.approx(nlp.ev.objective(p, "M_gm_smooth", nlp.eps)[0], rel=1e-10)


def test_a_problem_without_requirements_has_no_rows(write_problem):
    nlp = DesignNLP(load_problem(write_problem(HEAD)))
    nlp.build(None)
    assert nlp.rows == () and nlp.transcription.g is None and nlp.callbacks[0].name() == "objective"
    with pytest.raises(RuntimeError, match="build"):
        DesignNLP(load_problem(write_problem(HEAD))).rows


@pytest.mark.slow
def test_price_of_the_total_mass_row_predicts_a_resolve(write_problem):
    """The declared row's scale turns IPOPT's multiplier into a price per kg of total arm mass: tightening
    the cap by 0.1 kg moves the optimum by price x 0.1 (to first order)."""
    free = solve(load_problem(write_problem(TASK_HEAD + TASK, "free.toml")), progress=lambda *a: None)
    assert free.success, free.message
    cap = 0.98 * free.explanation["total_arm_mass_kg"]

    def capped(c, name):
        text = TASK.replace("[task]", f"[constraints]\nmax_total_mass_kg = {c}\n[task]")
        res = solve(load_problem(write_problem(TASK_HEAD + text, name)), progress=lambda *a: None)
        assert res.success, res.message
        return res
    res = capped(cap, "a.toml")
    active = {c["constraint"]: c for c in res.explanation["active_constraints"]}
    price = active["max_total_mass_kg"]
    assert price["price_unit"].endswith("per kg of total arm mass")
    d = 0.1
    change = capped(cap - d, "b.toml").fun - res.fun      # kg of M_gm for a cap 0.1 kg tighter
    assert change > 0
    assert price["price_per_unit"] * d == pytest.approx(change, rel=0.1)
