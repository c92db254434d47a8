"""The [task] section: validation, and a solve whose design meets the task where it must."""
import numpy as np
import pytest

from codesign.errors import DataError
from codesign.problem import load_problem
from codesign.solve import DesignNLP, solve
from codesign.solve.task_constraints import TaskRequirement, task_poses

HEAD = """[problem]
name = "task"
technology = "gen2"
wrist_delocalised = true
[variables.gear_ratios]
lower = 5.0
upper = 200.0
initial = 50.0
unit = "-"
[variables.reach]
lower = 0.6
upper = 1.0
initial = 0.9
unit = "m"
[variables.torques]
lower = 1.0
upper = [400.0, 400.0, 400.0, 100.0, 100.0, 100.0]
initial = [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
unit = "N m"
[objective]
kind = "M_gm_smooth"
region = "chest"
[sample]
n_raw = 3000
seed = 2
[solver]
multistart = 1
"""
TASK = """[task]
payload_kg = 5.0
payload_inertia_kg_m2 = [0.01, 0.01, 0.02]
reach_m = 0.85
acceleration_m_s2 = 4.0
speed_m_s = 0.5
n_poses = 12
"""


def _load(tmp_path, task, name="t"):
    path = tmp_path / f"{name}.toml"
    path.write_text(HEAD + task)
    return load_problem(path)


@pytest.mark.parametrize("task,key", [
    ("[task]\npayload_kg = -1.0\n", "task.payload_kg"),
    ("[task]\npayload_inertia_kg_m2 = [0.1, 0.1]\n", "task.payload_inertia_kg_m2"),
    ("[task]\nreach_m = 1.2\n", "task.reach_m"),
    ("[task]\nposes_deg = [[0, 1, 2]]\n", "task.poses_deg[0]"),
    ("[task]\nn_poses = 0\n", "task.n_poses"),
    ("[task]\nacceleration = 3.0\n", "task.acceleration"),
    ("[task]\npayload_com_m = [0.0, 0.1]\n", "task.payload_com_m"),
    ("[task]\npayload_com_m = [0.0, 0.1, nan]\n", "task.payload_com_m"),
])
def test_bad_task_names_the_field(tmp_path, task, key):
    with pytest.raises(DataError) as exc:
        _load(tmp_path, task)
    assert key in str(exc.value)


@pytest.mark.slow
def test_task_solve_meets_the_task(tmp_path):
    prob = _load(tmp_path, TASK)
    res = solve(prob, progress=lambda *a: None)
    assert res.success
    assert res.design["reach"] >= 0.85 - 1e-6
    t = res.metrics["task"]
    T = np.array(t["rated_torque_N_m"])
    assert np.all(T >= np.array(t["peak_torque_required_N_m"]) * (1 - 1e-6))
    assert np.all(T / np.array(t["overload_factor"]) >= np.array(t["continuous_torque_required_N_m"]) * (1 - 1e-6))
    assert np.all(np.array(t["joint_speed_limit_rad_s"]) >= np.array(t["joint_speed_required_rad_s"]) * (1 - 1e-6))
    # something binds: the sizing is set by the task, not by the torque bounds
    assert np.any(np.isclose(T, t["peak_torque_required_N_m"], rtol=1e-4)
                  | np.isclose(T / np.array(t["overload_factor"]), t["continuous_torque_required_N_m"], rtol=1e-4))


@pytest.mark.slow
def test_harder_task_needs_more_torque(tmp_path):
    """The requirement grows with acceleration (at a fixed design, every pose and joint: a |r_j| + |g_j|),
    and equals the gravity torque alone at zero acceleration."""
    easy = _load(tmp_path, TASK.replace("acceleration_m_s2 = 4.0", "acceleration_m_s2 = 1.0"), "easy")
    hard = _load(tmp_path, TASK.replace("acceleration_m_s2 = 4.0", "acceleration_m_s2 = 9.0"), "hard")
    still = _load(tmp_path, TASK.replace("acceleration_m_s2 = 4.0", "acceleration_m_s2 = 0.0"), "still")
    base = _load(tmp_path, TASK, "base")
    nlp = DesignNLP(base)
    p = nlp.p_of_x(nlp.x_init)
    poses = task_poses(base.task, nlp.sample)
    need = {k: np.array([np.array(TaskRequirement(nlp.model, pr.task).f(q, p)[0]).ravel() for q in poses])
            for k, pr in (("easy", easy), ("base", base), ("hard", hard), ("still", still))}
    assert np.all(need["easy"][:, :5] < need["base"][:, :5]) and np.all(need["base"][:, :5] < need["hard"][:, :5])
    tr = TaskRequirement(nlp.model, still.task)
    gravity = np.array([np.array(tr.f_gravity(q, p)).ravel() for q in poses])
    assert np.allclose(need["still"], gravity, rtol=1e-12, atol=1e-12)


@pytest.mark.slow
def test_price_of_an_active_bound_predicts_a_resolve(tmp_path):
    """The reach bound's price (objective per m) against re-solving with the bound 1 cm higher."""
    a = solve(_load(tmp_path, TASK, "a"), progress=lambda *a: None)
    b = solve(_load(tmp_path, TASK.replace("reach_m = 0.85", "reach_m = 0.86"), "b"), progress=lambda *a: None)
    assert a.success and b.success
    on = {e["variable"]: e for e in a.explanation["variables_on_bounds"]}
    assert on["reach"]["bound"] == "lower"
    predicted = on["reach"]["price_per_unit"] * 0.01
    assert b.fun - a.fun == pytest.approx(predicted, rel=0.1)
    e = a.explanation
    assert e["total_arm_mass_kg"] == pytest.approx(e["structure_mass_kg"] + e["actuator_mass_kg"])
    assert e["actuators_on_base"] == [1] and e["actuator_mass_on_base_kg"] > 0


@pytest.mark.slow
def test_pareto_front_is_monotone_and_resumable(tmp_path):
    from codesign.study.pareto import trace
    prob = _load(tmp_path, TASK, "front")
    lines = []
    rows = trace(prob, "payload_kg", [0.0, 4.0, 8.0], tmp_path / "front", progress=lines.append)
    assert [r["status"] for r in rows] == ["converged"] * 3
    obj = [r["objective"] for r in rows]
    assert obj[0] < obj[1] < obj[2]          # M_gm (minimised) grows with the payload the actuators carry
    # the price of a kilogram along the front: one-sided at the ends, central inside
    assert [r["objective_per_unit"] for r in rows] == pytest.approx(
        [(obj[1] - obj[0]) / 4, (obj[2] - obj[0]) / 8, (obj[2] - obj[1]) / 4])
    assert rows[0]["actuator_mass_kg"] < rows[2]["actuator_mass_kg"]
    for name in ("pareto.csv", "pareto.json", "pareto.png"):
        assert (tmp_path / "front" / name).exists()
    again = trace(prob, "payload_kg", [0.0, 4.0, 8.0], tmp_path / "front", progress=lines.append)
    assert [r["objective"] for r in again] == obj
    assert sum("reused" in ln for ln in lines) == 3
    # without figures (the report's fronts): the same rows, and no figure of an earlier run left beside them
    bare = trace(prob, "payload_kg", [0.0, 4.0, 8.0], tmp_path / "front", progress=lines.append, figures=False)
    assert [r["objective"] for r in bare] == obj
    assert not (tmp_path / "front" / "pareto.png").exists() and (tmp_path / "front" / "pareto.csv").exists()


@pytest.mark.slow
def test_pareto_front_runs_outward_from_an_anchor(tmp_path, monkeypatch):
    """A point solved beforehand (the report: the task problem at its own payload) is that point's
    result; the others are solved once each, warm from their neighbour towards the anchor, and end at
    the optima of the plain front."""
    import codesign.study.pareto as pareto
    from codesign.errors import InputError
    prob = _load(tmp_path, TASK, "front")         # its own payload: 5 kg
    given_result = solve(prob, progress=lambda *a: None)
    given = given_result.as_dict()
    assert given["status"] == "converged"
    calls = []
    real = pareto.solve

    def recording(problem, *a, **k):
        calls.append((problem.task.payload_kg, problem.solver.multistart,
                      np.concatenate([np.atleast_1d(v.initial) for v in problem.variables]), k.get("warm")))
        return real(problem, *a, **k)
    monkeypatch.setattr(pareto, "solve", recording)
    lines = []
    values = [2.5, 5.0, 7.5, 8.0]
    rows = pareto.trace(prob, "payload_kg", values, tmp_path / "anchored", progress=lines.append,
                        figures=False, anchor=(5.0, given))
    assert [r["payload_kg"] for r in rows] == values and all(r["status"] == "converged" for r in rows)
    assert rows[1]["objective"] == given["objective"] and rows[1]["design"] == given["design"]
    # one solve per other point, one start each: after the anchor in order, then the one before it
    assert [c[0] for c in calls] == [7.5, 8.0, 2.5] and all(c[1] == 1 for c in calls)
    assert calls[0][3] is None and calls[2][3] is None and calls[1][3] is not None   # the anchor: no IPOPT point
    x_given = np.concatenate([np.atleast_1d(np.asarray(v, dtype=float)) for v in given["design"].values()])
    lo = np.concatenate([np.broadcast_to(v.lower, np.shape(v.initial)) for v in prob.variables])
    hi = np.concatenate([np.broadcast_to(v.upper, np.shape(v.initial)) for v in prob.variables])
    x_given = np.clip(x_given, lo, hi)
    assert np.allclose(calls[0][2], x_given) and np.allclose(calls[2][2], x_given)      # warm from the anchor
    x_75 = np.concatenate([np.atleast_1d(np.asarray(v, dtype=float)) for v in rows[2]["design"].values()])
    assert np.allclose(calls[1][2], np.clip(x_75, lo, hi))                                # 8 kg warm from 7.5 kg
    # the anchored point's folder holds the given record, and the front's rows are those of a plain front
    import json
    assert json.loads((tmp_path / "anchored" / "point_01" / "result.json").read_text())["objective"] == given["objective"]
    monkeypatch.setattr(pareto, "solve", real)
    plain = pareto.trace(prob, "payload_kg", values, tmp_path / "plain", progress=lines.append, figures=False)
    assert [r["objective"] for r in rows] == pytest.approx([r["objective"] for r in plain], rel=1e-4)
    # a rerun reuses the warm points (their keys name the anchor); another problem's record is refused
    n = len(lines)
    again = pareto.trace(prob, "payload_kg", values, tmp_path / "anchored", progress=lines.append,
                         figures=False, anchor=(5.0, given))
    assert [r["objective"] for r in again] == [r["objective"] for r in rows]
    assert sum("reused" in ln for ln in lines[n:]) == 3
    with pytest.raises(InputError, match="anchor"):
        pareto.trace(prob, "payload_kg", values, tmp_path / "other", anchor=(5.0, {**given, "problem": "x"}))
    other_sample = {**given, "provenance": {**given["provenance"], "sample_n_raw": 2 * prob.sample.n_raw}}
    with pytest.raises(InputError, match="sample_n_raw"):
        pareto.trace(prob, "payload_kg", values, tmp_path / "other", anchor=(5.0, other_sample))
    # an anchor that did not converge, or at no value of the front, is not used: every point is solved
    calls.clear()
    monkeypatch.setattr(pareto, "solve", recording)
    n = len(lines)
    pareto.trace(prob, "payload_kg", [2.5, 7.5], tmp_path / "unused", progress=lines.append, figures=False,
                 anchor=(5.0, given))
    assert [c[0] for c in calls] == [2.5, 7.5] and calls[0][1] == prob.solver.multistart
    assert any("not used" in ln for ln in lines[n:])
    # the anchored point's record is strict JSON, as a solve writes it
    json.loads((tmp_path / "anchored" / "point_01" / "result.json").read_text(), parse_constant=pytest.fail)
    # with the anchor's primal-dual point (a solve of this process), its neighbours start from it too
    # (without it, from the design alone); the front is the same
    state = given_result.warm_state()
    assert state is not None
    calls.clear()
    warm_rows = pareto.trace(prob, "payload_kg", values, tmp_path / "anchored_warm", progress=lines.append,
                             figures=False, anchor=(5.0, given, state))
    assert [c[0] for c in calls] == [7.5, 8.0, 2.5]
    assert calls[0][3] is state and calls[2][3] is state and calls[1][3] not in (None, state)
    assert [r["objective"] for r in warm_rows] == pytest.approx([r["objective"] for r in plain], rel=1e-4)


@pytest.mark.slow
def test_total_mass_constraint_binds(tmp_path):
    free = solve(_load(tmp_path, TASK, "free"), progress=lambda *a: None)
    m_free = free.explanation["total_arm_mass_kg"]
    cap = 0.98 * m_free
    text = TASK.replace("[task]", f"[constraints]\nmax_total_mass_kg = {cap}\n[task]")
    capped = solve(_load(tmp_path, text, "capped"), progress=lambda *a: None)
    assert capped.success
    assert capped.explanation["total_arm_mass_kg"] == pytest.approx(cap, rel=1e-5)
    assert capped.fun >= free.fun * (1 - 1e-9)          # M_gm (minimised) can only get worse
    names = [c["constraint"] for c in capped.explanation["active_constraints"]]
    assert "max_total_mass_kg" in names
    # the total is structure + every actuator, by an independent sum over the model's bodies
    nlp = DesignNLP(_load(tmp_path, text, "capped"))
    p = nlp.p_of_x(capped.x)
    moving = sum(b[2] for b in nlp.model.numeric_bodies(p))
    base = [float(a) for a in nlp.model.actuator_masses(p)][0]        # the UR base actuator is not a body
    assert moving + base == pytest.approx(capped.explanation["total_arm_mass_kg"], rel=1e-9)


def test_motor_envelope_shape():
    from codesign.model.motor_envelope import torque_fraction
    from codesign.records.catalogue import default_catalogue
    for name in ("gen2", "gen3", "hd"):
        motor = default_catalogue().motor_of(default_catalogue().get(name))
        wb, wm = motor.base_speed, motor.max_speed
        exact = lambda w: float(torque_fraction(motor, w, softness=0))        # noqa: E731
        assert exact(0.5 * wb) == 1.0 and exact(wm) == pytest.approx(0.0, abs=1e-12)
        mid = (wb + wm) / 2
        assert exact(mid) == pytest.approx(0.5)
        # the smooth form never exceeds the exact one and is within s log 2 of it
        for w in np.linspace(0, wm, 41):
            sm = float(torque_fraction(motor, w))
            assert sm <= exact(w) + 1e-12 and sm >= exact(w) - 0.01 * np.log(2) - 1e-12


@pytest.mark.slow
def test_task_solve_meets_torque_at_speed(tmp_path):
    prob = _load(tmp_path, TASK, "env")
    res = solve(prob, progress=lambda *a: None)
    nlp = DesignNLP(prob)
    p = nlp.p_of_x(res.x)
    tr = nlp.task_requirement
    T = np.array(tr.f_design(p)[0]).ravel()
    moving_costs = False
    for q in nlp.task_poses:
        out = [np.array(v).ravel() for v in tr.f(q, p)]
        at_rest, need = out[0], out[3]
        # IPOPT holds each row to ~1e-8 of its torque reference (N m): 1e-5 N m absolute slack
        assert np.all(T * np.array(tr.f_envelope(q, p)).ravel() >= need * (1 - 1e-6) - 1e-5)
        moving_costs |= bool(np.any(need > at_rest + 1.0))
    assert moving_costs              # the velocity terms at 0.5 m/s add over 1 N m somewhere


@pytest.mark.slow
def test_task_poses_do_not_depend_on_the_sample_size(tmp_path):
    from codesign.metric.sampling import compiled_det
    small = _load(tmp_path, TASK, "small")
    big = _load(tmp_path, TASK.replace("n_poses = 12", "n_poses = 12\n") .replace("[task]", "[task]"), "big")
    big = __import__("dataclasses").replace(big, sample=__import__("dataclasses").replace(big.sample, n_raw=9000))
    a, b = DesignNLP(small), DesignNLP(big)
    assert a.sample.n != b.sample.n
    assert a.task_poses.shape == (12, 6) and np.array_equal(a.task_poses, b.task_poses)
    # they pass the sample's |det J| filter (reference arm), and are not the sample's first poses
    det = compiled_det(a.model)(a.task_poses)
    assert np.all(det >= small.sample.det_threshold)
    assert not np.array_equal(a.task_poses, a.sample.q[:12])


@pytest.mark.slow
def test_share_lets_a_near_singular_pose_fail(tmp_path):
    """12 declared poses, one 0.3 deg from the elbow singularity (joint 3 = 0): at share 1 no
    design within the torque bounds carries 4 m/s^2 there; at share 0.9 (at most 1.2 poses
    may fail) the solve converges and every joint meets its requirements at >= 90 % of them."""
    rng = np.random.default_rng(5)
    poses = [[0.0, float(rng.uniform(10, 80)), float(rng.uniform(-150, -30)), float(rng.uniform(-150, 150)),
              float(rng.uniform(40, 140)), 0.0] for _ in range(11)] + [[0.0, 45.0, -0.3, 30.0, 90.0, 0.0]]
    decl = "poses_deg = [" + ", ".join("[" + ", ".join(f"{x:.6f}" for x in q) + "]" for q in poses) + "]\n"
    text = TASK.replace("n_poses = 12\n", decl)
    strict = _load(tmp_path, text, "strict")
    nlp = DesignNLP(strict)
    tr = nlp.task_requirement
    need = np.array([np.array(tr.f(q, nlp.p_of_x(nlp.hi))[0]).ravel() for q in nlp.task_poses])
    assert np.max(need[-1] / need[:-1].max(axis=0)) > 3          # the singular pose dominates some joint
    assert np.any(need[-1] > np.array([400.0, 400.0, 400.0, 100.0, 100.0, 100.0]))   # beyond the bounds
    loose = _load(tmp_path, text.replace("[task]", "[task]\nshare = 0.9"), "loose")
    res = solve(loose, progress=lambda *a: None)
    assert res.success
    met = np.array(res.metrics["task"]["share_of_task_poses_met"])
    assert np.all(met >= 0.9) and res.metrics["task"]["share"] == 0.9
    # the design says so: the joints that fail a task pose are named, with the count
    failing = [j + 1 for j, s in enumerate(met) if s < 1]
    text = [w for w in res.warnings if "not met at every task pose" in w]
    assert failing and len(text) == 1
    assert all(f"joint {j} at 1" in text[0] for j in failing) and "of the 12 task poses" in text[0]
    # independently: count the poses where each joint's rows hold, from the per-pose functions
    nl = DesignNLP(loose)
    p = nl.p_of_x(res.x)
    T, w = (np.array(v).ravel() for v in nl.task_requirement.f_design(p))
    ok = []
    for q in nl.task_poses:
        peak, cont, rate, peak_v, _ = (np.array(v).ravel() for v in nl.task_requirement.f(q, p))
        frac = np.array(nl.task_requirement.f_envelope(q, p)).ravel()
        ok.append((T >= peak - 1e-5) & (T / nl.task_requirement.OL >= cont - 1e-5)
                  & (w >= 0.5 * rate * (1 - 1e-6)) & (T * frac >= peak_v - 1e-5))
    assert np.all(np.mean(ok, axis=0) >= 0.9)


@pytest.mark.slow
def test_payload_offset_loads_joint_6(tmp_path):
    """A payload centre off the tool axis: joint 6's continuous requirement grows by the payload's
    gravity moment about the flange z axis, z6 . ((R c) x (0, 0, -m g)), from the flange pose alone."""
    com = (0.06, -0.03, 0.1)
    on = _load(tmp_path, TASK, "on")
    off = _load(tmp_path, TASK.replace("[task]", f"[task]\npayload_com_m = {list(com)}"), "off")
    assert off.task.payload_com_m == com
    nlp = DesignNLP(on)
    p = nlp.p_of_x(nlp.x_init)
    a, b = TaskRequirement(nlp.model, on.task), TaskRequirement(nlp.model, off.task)
    import casadi as ca
    flange = ca.Function("T6", [nlp.model.q, nlp.model.p], [nlp.model.frames[nlp.model.n]])
    for q in nlp.task_poses[:6]:
        T6 = np.array(flange(q, p))
        z6, R = T6[:3, 2], T6[:3, :3]
        moment = np.cross(R @ np.array(com), [0.0, 0.0, -on.task.payload_kg * 9.81])
        g_on = np.array(nlp.model.function("g", nlp.model.gravity_vector(on.task.payload_kg))(q, p)).ravel()
        g_off = g_on[5] - z6 @ moment          # joint 6's torque holds the payload: minus its moment
        assert np.array(b.f(q, p)[1]).ravel()[5] == pytest.approx(abs(g_off), rel=1e-6, abs=1e-5)
        assert np.array(a.f(q, p)[1]).ravel()[5] == pytest.approx(abs(g_on[5]), rel=1e-6, abs=1e-5)


def test_task_rows_jacobian_matches_finite_differences(tmp_path):
    """The rows' Jacobian (one callback over the task poses, explicit SX Jacobian per pose) against
    central finite differences of the numeric margins, at an interior design."""
    import casadi as ca
    prob = _load(tmp_path, TASK.replace("[task]", "[task]\npayload_com_m = [0.02, 0.01, 0.05]"), "jac")
    nlp = DesignNLP(prob)
    tr, m = nlp.task_requirement, nlp.model
    poses = nlp.task_poses[:5]
    p_sym = ca.MX.sym("p", m.n_design)
    M = tr.margins(p_sym, poses, nlp.p_of_x(nlp.x_init))
    kinds = list(M)
    F = ca.Function("m", [p_sym], [ca.vertcat(*[ca.vec(M[k]) for k in kinds])])
    Jf = ca.Function("J", [p_sym], [ca.jacobian(F(p_sym), p_sym)])
    p = np.asarray(nlp.p_of_x(nlp.x_init), dtype=float) * (1 + 0.03 * np.random.default_rng(1).normal(size=m.n_design))
    p[-1] = 0.4                                         # wrist position inside (0, 1)

    def numeric(pv):
        Mn = tr.margins(ca.DM(pv), poses, nlp.p_of_x(nlp.x_init))
        return np.concatenate([np.array(ca.vec(Mn[k])).ravel() for k in kinds])
    assert np.allclose(np.array(F(p)).ravel(), numeric(p), rtol=1e-12, atol=1e-12)
    J = np.array(Jf(p))
    for i in range(m.n_design):
        h = 1e-6 * max(1.0, abs(p[i]))
        e = np.zeros_like(p)
        e[i] = h
        fd = (numeric(p + e) - numeric(p - e)) / (2 * h)
        assert np.allclose(J[:, i], fd, rtol=1e-5, atol=1e-6), m.design_names[i]


def test_nlps_of_one_model_and_task_share_its_requirement(tmp_path):
    """A staged solve's sub-sample NLP (the full one's model, through its evaluator) reuses the full
    NLP's TaskRequirement; another task on that model, or another model, gets its own."""
    import dataclasses
    prob = _load(tmp_path, TASK, "shared")
    full = DesignNLP(prob)
    from codesign.solve.staged import subsample
    sub = DesignNLP(prob, evaluator=full.ev.for_sample(subsample(full.sample, 500)))
    assert sub.ev.n == 500
    assert sub.model is full.model and sub.task_requirement is full.task_requirement
    other = DesignNLP(dataclasses.replace(prob, task=dataclasses.replace(prob.task, payload_kg=4.0)), evaluator=full.ev)
    assert other.task_requirement is not full.task_requirement
    assert other.task_requirement.theta_values[0] == 4.0 and full.task_requirement.theta_values[0] == 5.0
    assert DesignNLP(prob).task_requirement is not full.task_requirement      # a model of its own


@pytest.mark.parametrize("share", [1.0, 0.8])
def test_rows_of_a_moved_task_equal_a_new_requirements(tmp_path, share):
    """row_values(task=...) (the prices' rows: the same expressions with the task's numbers as
    inputs) against a TaskRequirement built for the moved task (its numbers substituted when it is
    built), every requirement moved and at an off-start design; a task of other kinds of rows is refused."""
    import dataclasses
    text = TASK.replace("[task]", f"[task]\nshare = {share}\npayload_com_m = [0.02, 0.01, 0.05]")
    nlp = DesignNLP(_load(tmp_path, text, "moved"))
    req, task, p_init = nlp.task_requirement, nlp.problem.task, nlp.p_of_x(nlp.x_init)
    p = np.asarray(p_init, dtype=float) * 1.04
    moved = dataclasses.replace(task, payload_kg=6.5, acceleration_m_s2=3.1, speed_m_s=0.62,
                                payload_com_m=(0.0, 0.03, 0.08))
    got = req.row_values(p, nlp.task_poses, p_init, moved)
    want = TaskRequirement(nlp.model, moved).row_values(p, nlp.task_poses, p_init)
    assert np.allclose(got, want, rtol=1e-12, atol=1e-12)
    assert not np.allclose(got, req.row_values(p, nlp.task_poses, p_init), atol=1e-6)   # the move shows
    with pytest.raises(ValueError, match="other kinds"):
        req.row_values(p, nlp.task_poses, p_init, dataclasses.replace(task, speed_m_s=None))


@pytest.mark.slow
@pytest.mark.parametrize("field,old,new", [("payload_kg", "5.0", "5.2"), ("acceleration_m_s2", "4.0", "4.2"),
                                           ("speed_m_s", "0.5", "0.52")])
def test_requirement_price_predicts_a_resolve(tmp_path, field, old, new):
    """What a requirement costs (envelope theorem on the task rows) against re-solving with the
    requirement raised: the objective (M_gm, kg) moves by price x change, within 5 %."""
    a = solve(_load(tmp_path, TASK, "a"), progress=lambda *a: None)
    b = solve(_load(tmp_path, TASK.replace(f"{field} = {old}", f"{field} = {new}"), "b"), progress=lambda *a: None)
    assert a.success and b.success
    price = {r["requirement"]: r for r in a.explanation["requirement_prices"]}[f"task.{field}"]
    words = {"payload_kg": "payload", "acceleration_m_s2": "tool acceleration", "speed_m_s": "tool speed"}[field]
    assert price["price_unit"] == f"kg of M_gm per {price['unit']} of {words}" and price["value"] == float(old)
    predicted = price["price_per_unit"] * (float(new) - float(old))
    assert predicted > 0                                   # a harder task never makes M_gm smaller here
    assert b.fun - a.fun == pytest.approx(predicted, rel=0.05)


@pytest.mark.slow
def test_pareto_point_falls_back_to_cold_starts(tmp_path, monkeypatch):
    """A warm-started front point that does not converge is solved again from the problem's own
    starts, and the front records that result."""
    import codesign.study.pareto as pareto
    from codesign.study.pareto import trace
    real, calls = pareto.solve, []

    def flaky(prob, out, **kw):
        res = real(prob, out, **kw)
        calls.append(prob.solver.multistart)
        if len(calls) == 2:                                  # the first warm start: report it stalled
            import dataclasses
            res = dataclasses.replace(res, status="Maximum_Iterations_Exceeded", success=False)
        return res
    monkeypatch.setattr(pareto, "solve", flaky)                 # the name the front calls
    prob = _load(tmp_path, TASK, "fallback")
    lines = []
    rows = trace(prob, "payload_kg", [4.0, 5.0], tmp_path / "front", progress=lines.append)
    assert calls == [prob.solver.multistart, 1, prob.solver.multistart]
    assert [r["status"] for r in rows] == ["converged", "converged"]
    assert any("cold starts" in ln for ln in lines)


@pytest.mark.parametrize("staged", [False, True])
def test_pareto_points_start_from_the_last_points_primal_dual_solution(tmp_path, monkeypatch, staged):
    """Along a front each point after the first starts from the one before's IPOPT solution, its
    multipliers included (SolveResult.warm_state): its first stage takes fewer iterations than the
    same point started from the design alone, and it ends at the cold solve's optimum."""
    import codesign.study.pareto as pareto
    head = HEAD.replace("n_raw = 3000", "n_raw = 6000") + f"presolve_poses = {1000 if staged else 0}\n"
    path = tmp_path / "warm.toml"
    path.write_text(head + TASK)
    prob = load_problem(path)
    real, seen = pareto.solve, []

    def recording(problem, *a, **k):
        res = real(problem, *a, **k)
        seen.append((k.get("warm"), res))
        return res
    monkeypatch.setattr(pareto, "solve", recording)
    rows = pareto.trace(prob, "payload_kg", [4.0, 5.0], tmp_path / "front", progress=lambda *a: None, figures=False)
    assert [r["status"] for r in rows] == ["converged", "converged"]
    (w0, first), (w1, second) = seen
    assert w0 is None and w1 is not None and w1 is first.warm_state()
    assert second.solver["path"]["warm_start"] and second.solver["path"]["kind"] == ("staged" if staged else "full")
    stage = "presolve" if staged else "full"
    warm_start = [s for s in second.starts if s.stage == stage]
    assert len(warm_start) == 1 and warm_start[0].status == "converged"
    # the same point from the first point's design alone (as the front did before), and cold
    x_prev = pareto._design_vector(rows[0])
    design_only = real(pareto._with_value(prob, "payload_kg", 5.0, x_prev, 1), progress=lambda *a: None)
    cold = real(pareto._with_value(prob, "payload_kg", 5.0), progress=lambda *a: None)
    first_stage = [s for s in design_only.starts if s.stage == stage][0]
    # (whole, this small NLP converges in as few from the design alone: no worse)
    assert warm_start[0].iterations < first_stage.iterations if staged else \
        warm_start[0].iterations <= first_stage.iterations
    assert rows[1]["objective"] == pytest.approx(cold.fun, rel=1e-4)
    assert rows[1]["objective"] == pytest.approx(design_only.fun, rel=1e-5)


def test_a_warm_state_of_another_layout_leaves_the_starts_cold(tmp_path):
    """A warm state whose sizes are not the NLP's (another problem's) is not used: the solve says so
    and runs its own starts, to the same optimum."""
    prob = _load(tmp_path, TASK, "other")
    lines = []
    alien = {"x": np.zeros(3), "lam_x": np.zeros(3), "lam_g": np.zeros(2)}
    res = solve(prob, progress=lines.append, warm=alien)
    plain = solve(prob, progress=lambda *a: None)
    assert any("does not fit" in ln for ln in lines)
    assert res.status == "converged" and res.fun == pytest.approx(plain.fun, rel=1e-9)
    assert [s.stage for s in res.starts] == [s.stage for s in plain.starts]


def test_a_warm_start_that_fails_leaves_the_starts_cold(tmp_path):
    """A warm state of the right layout whose start does not converge (here: not a number in its
    multipliers) is followed by the problem's own cold starts, which give the plain solve's optimum;
    the solve's own warm state is then the cold start's."""
    path = tmp_path / "fails.toml"
    path.write_text(HEAD.replace("n_raw = 3000", "n_raw = 6000") + "presolve_poses = 1000\n" + TASK)
    prob = load_problem(path)
    plain = solve(prob, progress=lambda *a: None)
    state = {k: np.array(v, dtype=float) for k, v in plain.warm_state().items()}
    state["lam_g"][:] = np.nan
    lines = []
    res = solve(prob, progress=lines.append, warm=state)
    assert any("warm start ended" in ln and "cold starts" in ln for ln in lines)
    assert [s.stage for s in res.starts][0] == "presolve" and res.starts[0].status != "converged"
    assert res.status == "converged" and res.fun == pytest.approx(plain.fun, rel=1e-9)
    assert res.warm_state() is not None and np.all(np.isfinite(res.warm_state()["lam_g"]))
