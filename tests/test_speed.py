"""Reachable and achievable safe speed under motor speed limits, against numpy baselines."""
import numpy as np
import pytest

from codesign.records.catalogue import default_catalogue
from codesign.model.safety import safe_speed

region = default_catalogue().region
from codesign.metric.evaluator import WorkspaceEvaluator
from codesign.model import ArmModel
from codesign.model.speed_limits import joint_speed_limit
from codesign.records.catalogue import default_catalogue as _cat


def default_motors():
    return _cat().motors
from codesign.records.readings import Readings


def _numpy_reach(model, q, p, limits):
    A = np.array(model.f_A(q, p))
    Jv = np.array(model.f_Jv(q, p))
    J = np.array(model.f_J(q, p))
    Lam = np.linalg.inv(Jv @ np.linalg.solve(A, Jv.T))
    ev, V = np.linalg.eigh(Lam)
    u = V[:, -1]
    if model.readings.motion == "translation":
        rates = np.linalg.solve(J, np.concatenate([u, np.zeros(3)]))
    else:
        rates = np.linalg.pinv(Jv) @ u
    with np.errstate(divide="ignore"):       # a joint the direction does not move (rate 0) limits nothing: inf
        return ev[-1], np.min(limits / np.abs(rates))


@pytest.mark.parametrize("techs,motion", [("gen2", "translation"), ("hd", "translation"),
                                          (("gen3", "gen2", "hd", "gen1", "gen3", "gen2"), "min_norm")])
def test_reachable_speed_against_numpy(techs, motion, small_sample):
    model = ArmModel(technologies=techs, readings=Readings(motion=motion))
    reg = region("chest")
    ev = WorkspaceEvaluator(model, small_sample, region=reg)
    rng = np.random.default_rng(4)
    p = model.design(ratios=rng.uniform(20, 160, 6), reach_scale=1.2)
    out = ev.speeds(p)
    limits = np.array([joint_speed_limit(t, p[j], model.arm.joints[j].max_speed, catalogue=model.catalogue)
                       for j, t in enumerate(model.technology_records)])
    for i in rng.choice(small_sample.n, 20, replace=False):
        m, v = _numpy_reach(model, small_sample.q[i], p, limits)
        assert out["m_max"][i] == pytest.approx(m, rel=1e-10)
        assert out["v_reach"][i] == pytest.approx(v, rel=1e-8)
        assert out["v_safe"][i] == pytest.approx(float(safe_speed(m, reg, model.readings)), rel=1e-10)
        assert out["achievable"][i] == pytest.approx(min(v, out["v_safe"][i]), rel=1e-8)
        # the smooth forms are conservative
        assert out["v_reach_smooth"][i] <= out["v_reach"][i] * (1 + 1e-12)
        assert out["achievable_smooth"][i] <= out["achievable"][i] * (1 + 1e-12)


def test_joint_speed_limits_follow_the_motor_and_cap():
    cat = default_catalogue()
    motors = default_motors()
    gen2, hd = cat.get("gen2"), cat.get("hd")
    w = joint_speed_limit(gen2, 57.0, np.pi, catalogue=cat)
    assert w == pytest.approx(motors[gen2.motor].max_speed / (gen2.mass["r_p"] * 57.0))
    assert joint_speed_limit(hd, 100.0, np.pi, catalogue=cat) == pytest.approx(min(motors[hd.motor].max_speed / 100.0, np.pi))
    assert joint_speed_limit(hd, 100.0, np.pi, "none", catalogue=cat) == pytest.approx(motors[hd.motor].max_speed / 100.0)
    # higher gearing, lower joint speed
    assert joint_speed_limit(gen2, 150.0, np.pi, catalogue=cat) < joint_speed_limit(gen2, 50.0, np.pi, catalogue=cat)


@pytest.mark.parametrize("metric", ["achievable_safe_speed", "reachable_fraction", "safe_speed"])
def test_speed_objective_gradients(metric, small_sample):
    model = ArmModel(technologies="gen2", wrist_delocalised=True)
    ev = WorkspaceEvaluator(model, small_sample, region=region("hands_and_fingers"), smoothing=0.05)
    p = model.design(ratios=[150, 160, 140, 120, 130, 170], reach_scale=1.0, wrist_position=0.5)
    f0, g = ev.objective(p, metric, eps=0.05)
    assert np.isfinite(f0) and np.all(np.isfinite(g)) and np.any(g != 0)
    for k in [0, 2, 4, 6, 12, 13]:
        h = 1e-6 * max(1.0, abs(p[k]))
        pp, pm = p.copy(), p.copy()
        pp[k] += h
        pm[k] -= h
        fd = (ev.objective(pp, metric, eps=0.05)[0] - ev.objective(pm, metric, eps=0.05)[0]) / (2 * h)
        assert fd == pytest.approx(g[k], rel=2e-4, abs=1e-9), model.design_names[k]


def test_high_gearing_loses_reachability(small_sample):
    model = ArmModel(technologies="gen2")
    ev = WorkspaceEvaluator(model, small_sample, region=region("hands_and_fingers"))
    low = ev.speeds(model.design(ratio=20))
    high = ev.speeds(model.design(ratio=200))
    frac = lambda o: np.mean(o["v_reach"] >= o["v_safe"])
    assert frac(high) < frac(low)
    assert np.median(high["v_reach"]) < np.median(low["v_reach"])


@pytest.mark.parametrize("techs", ["gen2", ("gen3", "gen2", "hd", "gen1", "gen3", "hd")])
def test_reachable_speed_on_the_motor_envelope_against_numpy(techs, small_sample):
    """Reading speed_envelope = "continuous_torque": each joint's limit is the motor speed up to
    which the torque-speed envelope (full torque to base_speed, then the line to zero at
    max_speed) still gives the continuous share 1/OL of the rated torque, over r_p i."""
    from codesign.model.motor_envelope import motor_speed, torque_fraction
    cat = default_catalogue()
    model = ArmModel(technologies=techs, readings=Readings(speed_envelope="continuous_torque"))
    ev = WorkspaceEvaluator(model, small_sample, region=region("chest"))
    rng = np.random.default_rng(7)
    p = model.design(ratios=rng.uniform(10, 120, 6))
    limits = []
    for j, t in enumerate(model.technology_records):
        mot = cat.motor_of(t)
        OL = max(t.mass["OL_m"], t.mass["OL_g"])
        w_motor = mot.base_speed + (mot.max_speed - mot.base_speed) * (1.0 - 1.0 / OL)   # line at torque 1/OL
        w = w_motor / ((t.mass["r_p"] if t.is_mr else 1.0) * p[j])
        if not t.is_mr:
            w = min(w, model.arm.joints[j].max_speed)                                  # speed_cap "conventional"
        limits.append(w)
        # at that joint speed the envelope gives the continuous share (when the arm cap does not bind)
        if t.is_mr or w < model.arm.joints[j].max_speed:
            assert float(torque_fraction(mot, motor_speed(t, p[j], w), softness=0)) == pytest.approx(1.0 / OL)
    limits = np.array(limits)
    no_load = WorkspaceEvaluator(ArmModel(technologies=techs), small_sample, region=region("chest")).speeds(p)
    out = ev.speeds(p)
    for i in rng.choice(small_sample.n, 15, replace=False):
        _, v = _numpy_reach(model, small_sample.q[i], p, limits)
        assert out["v_reach"][i] == pytest.approx(v, rel=1e-8)
        assert out["v_reach"][i] <= no_load["v_reach"][i] * (1 + 1e-12)     # never above the no-load speed
