"""Reading speed_envelope = "pose_torque": per-pose joint speed limits on the motor envelope.

Baselines: the gravity torques of the direct symbolic ArmModel (and Pinocchio's
computeGeneralizedGravity on the same bodies plus the payload), the envelope line and the
reachable speed in numpy here, and central finite differences for the gradient.
"""
import casadi as ca
import numpy as np
from pathlib import Path
import pytest

from codesign.errors import InputError
from codesign.metric.evaluator import WorkspaceEvaluator
from codesign.model import ArmModel
from codesign.model.speed_limits import joint_speed_limit
from codesign.records.catalogue import default_catalogue
from codesign.records.readings import Readings
from test_speed import _numpy_reach

POSE = Readings(speed_envelope="pose_torque")
MIXED = ("gen3", "gen2", "hd", "gen1", "gen3", "hd")
region = default_catalogue().region


def _gravity(model, payload_kg=0.0, payload_com=None):
    """g(q, p) (N m) of the direct symbolic model, as a CasADi Function."""
    return ca.Function("g", [model.q, model.p], [model.gravity_vector(payload_kg, payload_com=payload_com)])


def _numpy_limits(model, g, p, fraction=None):
    """Joint speed limits (rad/s) from the envelope line, in numpy: share f = min(1, |g| / T)
    (or the given fraction), motor speed w_max - f (w_max - w_base), over r_p i, capped for HD."""
    cat = default_catalogue()
    n = model.n
    ratios, torques = p[:n], p[n:2 * n]
    out = []
    for j, t in enumerate(model.technology_records):
        mot = cat.motor_of(t)
        f = min(1.0, np.sqrt(g[j] ** 2 + 1e-12) / torques[j]) if fraction is None else fraction
        w = (mot.max_speed - f * (mot.max_speed - mot.base_speed)) / ((t.mass["r_p"] if t.is_mr else 1.0) * ratios[j])
        if not t.is_mr:
            w = min(w, model.arm.joints[j].max_speed)       # speed_cap "conventional"
        out.append(w)
    return np.array(out)


def _design(model, rng, wrist=None):
    torques = np.array(model.arm.rated_torques) * rng.uniform(0.3, 1.5, model.n)
    return model.design(ratios=rng.uniform(20, 160, model.n), torques=torques, reach_scale=rng.uniform(0.8, 1.2),
                        wrist_position=wrist)


@pytest.mark.slow
@pytest.mark.parametrize("techs,payload,com", [("gen2", 0.0, None), (MIXED, 4.0, (0.02, -0.03, 0.08))])
def test_pose_limits_and_reach_against_direct_model(techs, payload, com, small_sample):
    model = ArmModel(technologies=techs, readings=POSE)
    ev = WorkspaceEvaluator(model, small_sample, region=region("chest"), payload_kg=payload, payload_com=com)
    rng = np.random.default_rng(11)
    p = _design(model, rng)
    out = ev.speeds(p)
    W = ev.joint_speed_limits(p)
    g_of = _gravity(model, payload, com)
    shares = []
    for i in rng.choice(small_sample.n, 25, replace=False):
        q = small_sample.q[i]
        g = np.array(g_of(q, p)).ravel()
        shares.append(np.abs(g) / p[6:12])
        limits = _numpy_limits(model, g, p)
        np.testing.assert_allclose(W[i], limits, rtol=1e-10)
        m, v = _numpy_reach(model, q, p, limits)
        assert out["m_max"][i] == pytest.approx(m, rel=1e-10)
        assert out["v_reach"][i] == pytest.approx(v, rel=1e-8)
        assert out["achievable"][i] == pytest.approx(min(v, out["v_safe"][i]), rel=1e-8)
    shares = np.array(shares)
    # the baseline exercised the envelope line, not only its ends
    assert np.any((shares[:, 1:] > 0.05) & (shares[:, 1:] < 0.95))


@pytest.mark.pinocchio
@pytest.mark.parametrize("tech,wrist", [("gen2", None), ("gen3", 0.6)])
def test_gravity_matches_pinocchio_with_payload(tech, wrist):
    """The gravity torque the reading uses (ArmModel.gravity_vector with a payload off the tool
    point) against Pinocchio's computeGeneralizedGravity on the same bodies plus the payload."""
    pin = pytest.importorskip("pinocchio")
    from test_pinocchio_baseline import build_pinocchio, random_design
    rng = np.random.default_rng(5)
    model = ArmModel(None, tech, readings=POSE, wrist_delocalised=wrist is not None)
    p = random_design(model, rng, reach_scale=rng.uniform(0.7, 1.2), wrist_position=wrist)
    m_pl, com = 3.5, np.array([0.03, 0.01, 0.12])
    pm, fid = build_pinocchio(model, p)
    frame = pm.frames[fid]
    tool = np.zeros(3) if model.arm.tool is None else np.asarray(model.arm.tool) * p[2 * model.n]
    pm.appendBodyToJoint(frame.parentJoint, pin.Inertia(m_pl, tool + com, np.zeros((3, 3))), frame.placement)
    data = pm.createData()
    g_of = _gravity(model, m_pl, tuple(com))
    for _ in range(8):
        q = rng.uniform(-np.pi, np.pi, model.n)
        g_pin = pin.computeGeneralizedGravity(pm, data, q)
        np.testing.assert_allclose(np.array(g_of(q, p)).ravel(), g_pin, rtol=1e-9, atol=1e-9 * np.abs(g_pin).max())


@pytest.mark.slow
def test_achievable_speed_gradient_under_pose_torque(small_sample):
    model = ArmModel(technologies="gen2", readings=POSE, wrist_delocalised=True)
    ev = WorkspaceEvaluator(model, small_sample, region=region("hands_and_fingers"), smoothing=0.05, payload_kg=3.0)
    p = model.design(ratios=[150, 160, 140, 120, 130, 170], torques=[120, 140, 90, 20, 25, 15],
                     reach_scale=1.0, wrist_position=0.5)
    f0, g = ev.objective(p, "achievable_safe_speed", eps=0.05)
    assert np.isfinite(f0) and np.all(np.isfinite(g))
    assert np.any(g[6:12] != 0)        # the rated torques now move the reachable speed
    for k in [0, 2, 4, 7, 8, 10, 12, 13]:
        h = 1e-6 * max(1.0, abs(p[k]))
        pp, pm = p.copy(), p.copy()
        pp[k] += h
        pm[k] -= h
        fd = (ev.objective(pp, "achievable_safe_speed", eps=0.05)[0]
              - ev.objective(pm, "achievable_safe_speed", eps=0.05)[0]) / (2 * h)
        assert fd == pytest.approx(g[k], rel=2e-4, abs=1e-9), model.design_names[k]


@pytest.mark.slow
@pytest.mark.parametrize("techs", ["gen1", MIXED])
def test_pose_torque_between_base_and_no_load_speeds(techs, small_sample):
    reg = region("chest")
    rng = np.random.default_rng(3)
    pose_model = ArmModel(technologies=techs, readings=POSE)
    p = _design(pose_model, rng)
    pose = WorkspaceEvaluator(pose_model, small_sample, reg, payload_kg=2.0).speeds(p)["v_reach"]
    no_load = WorkspaceEvaluator(ArmModel(technologies=techs), small_sample, reg).speeds(p)["v_reach"]
    assert np.all(pose <= no_load * (1 + 1e-12))
    assert np.any(pose < no_load * (1 - 1e-3))                     # the torque a pose needs costs speed
    if techs == "gen1":     # OL = 1: continuous_torque is the base speed, at every pose
        base = WorkspaceEvaluator(ArmModel(technologies=techs, readings=Readings(speed_envelope="continuous_torque")),
                                  small_sample, reg).speeds(p)["v_reach"]
        assert np.all(pose >= base * (1 - 1e-12))
        assert np.any(pose > base * (1 + 1e-3))
    else:
        base_limits = _numpy_limits(pose_model, None, p, fraction=1.0)
        for i in rng.choice(small_sample.n, 20, replace=False):
            assert pose[i] >= _numpy_reach(pose_model, small_sample.q[i], p, base_limits)[1] * (1 - 1e-10)


@pytest.mark.slow
def test_heavier_payload_lowers_the_reachable_fraction(small_sample):
    model = ArmModel(technologies="gen2", readings=POSE)
    reg = region("hands_and_fingers")
    p = model.design(ratio=40)
    fracs, medians, libs = [], [], set()
    for m_pl in (0.0, 2.5, 5.0, 10.0):
        ev = WorkspaceEvaluator(model, small_sample, reg, payload_kg=m_pl)
        libs.add(str(ev.lib_path))
        sp = ev.speeds(p)
        fracs.append(np.mean(sp["v_reach"] >= sp["v_safe"]))
        medians.append(np.median(sp["v_reach"]))
    assert len(libs) == 4                      # each payload compiles its own library (source holds it)
    assert all(a >= b for a, b in zip(fracs, fracs[1:])), fracs
    assert all(a >= b for a, b in zip(medians, medians[1:])), medians
    assert fracs[-1] < fracs[0] and medians[-1] < medians[0]


def test_default_reading_unchanged(small_sample):
    """no_load keeps its program inputs (one speed limit per joint, no q or p riding along), its
    library does not depend on a payload, and its speeds match the direct ArmModel evaluation."""
    model = ArmModel(technologies=MIXED)
    reg = region("chest")
    ev = WorkspaceEvaluator(model, small_sample, reg)
    heavy = WorkspaceEvaluator(model, small_sample, reg, payload_kg=7.0)
    assert ev.lib_path == heavy.lib_path
    assert ev.Y.shape[1] == ev.factored.n_y + 3 * model.n
    p = _design(model, np.random.default_rng(2))
    c, dc = ev.coefficients(p, speed=True)
    assert c.size == ev.factored.n_c + model.n and dc.shape == (c.size, model.n_design)
    out, out_heavy = ev.speeds(p), heavy.speeds(p)
    np.testing.assert_array_equal(out["v_reach"], out_heavy["v_reach"])
    limits = np.array([joint_speed_limit(t, p[j], model.arm.joints[j].max_speed, catalogue=model.catalogue)
                       for j, t in enumerate(model.technology_records)])
    np.testing.assert_allclose(ev.joint_speed_limits(p), np.broadcast_to(limits, (ev.n, model.n)), rtol=1e-14)
    rng = np.random.default_rng(8)
    for i in rng.choice(small_sample.n, 15, replace=False):
        m, v = _numpy_reach(model, small_sample.q[i], p, limits)
        assert out["m_max"][i] == pytest.approx(m, rel=1e-10)
        assert out["v_reach"][i] == pytest.approx(v, rel=1e-8)


def test_pose_torque_needs_the_pose_share_and_checks_the_payload(small_sample):
    gen2 = default_catalogue().get("gen2")
    with pytest.raises(InputError, match="pose_torque"):
        joint_speed_limit(gen2, 50.0, np.pi, catalogue=default_catalogue(), speed_envelope="pose_torque")
    mot = default_catalogue().motor_of(gen2)
    w = joint_speed_limit(gen2, 50.0, np.pi, catalogue=default_catalogue(), speed_envelope="pose_torque", fraction=0.5)
    assert w == pytest.approx((mot.max_speed + mot.base_speed) / 2 / (gen2.mass["r_p"] * 50.0))
    with pytest.raises(InputError, match="speed_envelope"):
        Readings(speed_envelope="pose")
    model = ArmModel(technologies="gen2", readings=POSE)
    with pytest.raises(InputError, match="payload_kg"):
        WorkspaceEvaluator(model, small_sample, region("chest"), payload_kg=-1.0)
    with pytest.raises(InputError, match="payload_com"):
        WorkspaceEvaluator(model, small_sample, region("chest"), payload_kg=1.0, payload_com=(0.0, 0.1))


@pytest.mark.slow
def test_pose_torque_task_speed_rows_use_each_poses_limit(tmp_path):
    """With a [task], the reading pose_torque gives each task pose its own joint speed limit: the
    envelope speed at the share of T_j that holds the arm and the task's payload (off-axis centre)
    there, checked against the direct model's gravity and numpy envelope arithmetic; a solve
    meets the speed at those limits."""
    import dataclasses
    import sys
    sys.path.insert(0, str(Path(__file__).parent))
    from test_task import HEAD, TASK
    from codesign.problem.loader import load_problem
    from codesign.solve import solve
    from codesign.solve.nlp import DesignNLP
    path = tmp_path / "pt.toml"
    path.write_text(HEAD + TASK.replace("[task]", "[task]\npayload_com_m = [0.03, 0.0, 0.05]"))
    prob = load_problem(path)
    prob = dataclasses.replace(prob, readings=prob.readings.replace(speed_envelope="pose_torque"))
    nlp = DesignNLP(prob)
    tr, m = nlp.task_requirement, nlp.model
    p = nlp.p_of_x(nlp.x_init)
    grav = ca.Function("g", [m.q, m.p], [m.gravity_vector(prob.task.payload_kg, payload_com=prob.task.payload_com_m)])
    ratios, torques = np.asarray(p[:m.n]), np.asarray(p[m.n:2 * m.n])
    S = tr.stacked(ca.DM(p), nlp.task_poses)
    for k, q in enumerate(nlp.task_poses):
        g = np.array(grav(q, p)).ravel()
        frac = np.minimum(1.0, np.sqrt(g ** 2 + 1e-12) / torques)
        w = []
        for j, t in enumerate(m.technology_records):
            mot = m.catalogue.motor_of(t)
            w.append((mot.max_speed - frac[j] * (mot.max_speed - mot.base_speed)) / (t.mass["r_p"] * ratios[j]))
        assert np.allclose(np.array(S[tr._w_index][:, k]).ravel(), w, rtol=1e-12)
    res = solve(prob, progress=lambda *a: None)
    assert res.success
    t = res.metrics["task"]
    pr = nlp.p_of_x(res.x)
    S = tr.stacked(ca.DM(pr), nlp.task_poses)
    margin = np.array(S[tr._w_index]) - prob.task.speed_m_s * np.array(S[2])     # per joint and pose, rad/s
    assert np.all(margin >= -1e-6 * np.abs(np.array(S[tr._w_index])))          # every task pose (12 < 20)
    assert np.allclose(t["joint_speed_margin_min_rad_s"], margin.min(axis=1))
    # the pose limits bind somewhere below the no-load limit: the reading changed the design's rows
    assert np.any(np.array(S[tr._w_index]) < np.array(tr.f_design(pr)[1]) * (1 - 1e-3))
