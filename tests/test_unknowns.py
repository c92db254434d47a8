"""The paper's unknowns as readings: structure share, calibration actuator mass, reading (g).

Baselines are independent of the code under test: the published link data of the arm file,
the actuator laws evaluated on their own, Pinocchio's CRBA and frame Jacobian with
Lambda(x) = J^-T A J^-1 formed in numpy.
"""
from __future__ import annotations

import numpy as np
import pytest

from codesign.errors import InputError
from codesign.metric.evaluator import WorkspaceEvaluator
from codesign.model import ArmModel
from codesign.model import actuator_laws as act
from codesign.records.readings import Readings

HELD = Readings(reflected_mass="orientation_held")


def _published(model):
    return [(lk.mass, np.array(lk.com)) for lk in model.arm.links]


def _hd_law_masses(model, readings=Readings()):
    """HD actuator masses at the calibration design straight from the actuator law (kg)."""
    tech = model.catalogue.get(model.arm.calibration_technology)
    return np.array([float(act.actuator_mass(tech, model.arm.calibration_ratio, act.indicated_torque(t, readings),
                                             readings, model.catalogue.laws)) for t in model.arm.rated_torques])


def _structure(model):
    return {b[0]: b for b in model.numeric_bodies(model.design())}


@pytest.mark.parametrize("k", [0.6, 1.25])
def test_calibration_actuator_mass_scale_keeps_published_links_exact(k):
    base = ArmModel(technologies="hd")
    m = ArmModel(technologies="hd", readings=Readings(calibration_actuator_mass_scale=k))
    p = m.design()
    law = _hd_law_masses(m)
    np.testing.assert_allclose(m.actuator_masses(p), k * law, rtol=1e-12)
    for (M, c), (mt, ct) in zip(_published(m), m.link_totals(p)):
        assert mt == pytest.approx(M, rel=1e-12)
        np.testing.assert_allclose(ct, c, atol=1e-12)
    # the structure is what the scaled actuators leave: published - k x carried law masses
    for l, link in enumerate(m.arm.links, start=1):
        carried = sum(law[j] for j, a in enumerate(m.arm.actuators) if a.link == l)
        assert _structure(m)[f"structure_{l}"][2] == pytest.approx(link.mass - k * carried, rel=1e-12)
    # MR actuators are not the calibration technology: their masses do not change
    g = ArmModel(technologies="gen2", readings=Readings(calibration_actuator_mass_scale=k))
    g0 = ArmModel(technologies="gen2")
    np.testing.assert_allclose(g.actuator_masses(g.design(ratio=57)), g0.actuator_masses(g0.design(ratio=57)),
                               rtol=1e-15)
    assert base.calibration.masses != m.calibration.masses


@pytest.mark.parametrize("share", [0.5, (1.0, 0.3, 0.6, 0.9, 1.0, 0.8)])
def test_structure_share_scales_the_residual_only(share):
    m = ArmModel(technologies="hd", readings=Readings(structure_share=share))
    p = m.design()
    law = _hd_law_masses(m)
    shares = np.broadcast_to(np.asarray(share, dtype=float), (6,))
    for l, ((M, c), link) in enumerate(zip(_published(m), m.arm.links), start=1):
        carried = [(law[j], np.array(a.position)) for j, a in enumerate(m.arm.actuators) if a.link == l]
        mc = sum(x for x, _ in carried)
        resid = M - mc
        c_res = (M * c - sum((x * r for x, r in carried), np.zeros(3))) / resid
        st = _structure(m)[f"structure_{l}"]
        assert st[2] == pytest.approx(shares[l - 1] * resid, rel=1e-12)
        np.testing.assert_allclose(st[3], c_res, atol=1e-12)
        mt, _ = m.link_totals(p)[l - 1]
        assert mt == pytest.approx(mc + shares[l - 1] * resid, rel=1e-12)


@pytest.mark.parametrize("kw,needle", [
    (dict(structure_share=0.0), "structure_share"),
    (dict(structure_share=1.2), "structure_share"),
    (dict(structure_share=[0.5, "a"]), "structure_share"),
    (dict(calibration_actuator_mass_scale=0.0), "calibration_actuator_mass_scale"),
    (dict(calibration_actuator_mass_scale=11.0), "calibration_actuator_mass_scale"),
    (dict(reflected_mass="eigvec"), "reflected_mass"),
])
def test_bad_unknowns_are_rejected(kw, needle):
    with pytest.raises(InputError, match=needle):
        Readings(**kw)


def test_structure_share_needs_one_value_per_link():
    with pytest.raises(InputError, match="one per link"):
        ArmModel(readings=Readings(structure_share=[0.5, 0.5]))


def _pin_lambda6(model, p, q):
    """Lambda(x) = J^-T A J^-1 (6x6) with A and J from Pinocchio."""
    import importlib
    pin = pytest.importorskip("pinocchio")
    base = importlib.import_module("test_pinocchio_baseline")
    pm, fid = base.build_pinocchio(model, p)
    data = pm.createData()
    M = pin.crba(pm, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    J = pin.computeFrameJacobian(pm, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    Ji = np.linalg.inv(J)
    return Ji.T @ M @ Ji, M, J


@pytest.mark.parametrize("tech,scale", [("hd", 1.0), ("gen3", 1.3), ("gen1", 0.7)])
def test_orientation_held_is_the_translational_block_of_lambda6(tech, scale):
    m = ArmModel(technologies=tech, readings=HELD)
    free = ArmModel(technologies=tech)
    rng = np.random.default_rng(11)
    p = m.design(ratios=rng.uniform(20, 160, 6), reach_scale=scale)
    for _ in range(8):
        q = rng.uniform(-np.pi, np.pi, 6)
        L6, M, J = _pin_lambda6(m, p, q)
        Ltt = L6[:3, :3]
        assert float(m.f_m_max(q, p)) == pytest.approx(np.linalg.eigvalsh(Ltt).max(), rel=1e-8)
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        assert float(m.f_m_dir(q, p, u)) == pytest.approx(1 / (u @ np.linalg.solve(Ltt, u)), rel=1e-8)
        # Eq 13's Lambda_v from the same Pinocchio matrices; holding orientation adds mass
        Lv = np.linalg.inv(J[:3] @ np.linalg.solve(M, J[:3].T))
        assert float(free.f_m_max(q, p)) == pytest.approx(np.linalg.eigvalsh(Lv).max(), rel=1e-8)
        assert np.linalg.eigvalsh(Ltt - Lv).min() > -1e-9 * np.abs(Ltt).max()


@pytest.mark.slow
@pytest.mark.parametrize("case", [dict(technologies="gen2"), dict(technologies="hd", wrist_delocalised=True)],
                         ids=str)
def test_orientation_held_compiled_equals_direct(case, small_sample):
    m = ArmModel(readings=HELD, **case)
    ev = WorkspaceEvaluator(m, small_sample)
    rng = np.random.default_rng(5)
    p = m.design(ratios=rng.uniform(5, 200, 6), reach_scale=1.25,
                 wrist_position=0.6 if m.wrist_delocalised else 0.0)
    idx = rng.choice(small_sample.n, 20, replace=False)
    import casadi as ca
    for part, A in (("total", m.A), ("structure", m.A_s), ("actuator", m.A_a)):
        f = ca.Function("f", [m.q, m.p], [m.max_reflected_mass_of(A)])
        direct = np.array([float(f(q, p)) for q in small_sample.q[idx]])
        np.testing.assert_allclose(ev.masses(p, part)[idx], direct, rtol=1e-10)
    # and the reading changes the metric (else the test above would not tell the readings apart)
    ev0 = WorkspaceEvaluator(ArmModel(**case), small_sample)
    assert np.median(ev.masses(p)) > 1.01 * np.median(ev0.masses(p))
