"""Independent baseline: the same bodies assembled in Pinocchio (CRBA and frame Jacobians).

Only the body list (`ArmModel.numeric_bodies`), the actuator output inertias and the DH
table of the arm file are taken from codesign; the kinematic tree, the composite-rigid-body
mass matrix and the Jacobians are Pinocchio's.
"""
from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pytestmark = pytest.mark.pinocchio

from codesign.model import ArmModel  # noqa: E402

N_POSES = 20
TECHS = ("hd", "gen1", "gen2", "gen3")
RTOL = 1e-9


def _dh_fixed(joint, scale):
    """Tz(d) Tx(a) Rx(alpha) of one DH row, lengths scaled (the q-independent part)."""
    ca_, sa = np.cos(joint.alpha), np.sin(joint.alpha)
    R = np.array([[1.0, 0.0, 0.0], [0.0, ca_, -sa], [0.0, sa, ca_]])
    return pin.SE3(R, np.array([joint.a * scale, 0.0, joint.d * scale]))


def build_pinocchio(model: ArmModel, p):
    """Pinocchio model of `model` at numeric design p, plus the flange frame id."""
    p = np.asarray(p, dtype=float)
    scale = float(p[2 * model.n])
    joints = model.arm.joints
    fixed = [_dh_fixed(j, scale) for j in joints]
    pm = pin.Model()
    parent = 0
    ids = []
    for l in range(1, model.n + 1):
        placement = pin.SE3.Identity() if l == 1 else fixed[l - 2]
        parent = pm.addJoint(parent, pin.JointModelRZ(), placement, f"joint_{l}")
        ids.append(parent)
    for label, link, mass, com, inertia in model.numeric_bodies(p):
        assert 1 <= link <= model.n, label
        body = pin.Inertia(mass, np.asarray(com, dtype=float), np.asarray(inertia, dtype=float))
        pm.appendBodyToJoint(ids[link - 1], body, fixed[link - 1])
    pm.armature = np.array([float(x) for x in model.actuator_inertias(p)])
    fid = pm.addFrame(pin.Frame("flange", ids[-1], 0, fixed[-1], pin.FrameType.OP_FRAME))
    return pm, fid


def random_design(model: ArmModel, rng, reach_scale=1.0, wrist_position=None):
    ratios = rng.uniform(5.0, 200.0, model.n)
    torques = np.array(model.arm.rated_torques) * rng.uniform(0.5, 2.0, model.n)
    return model.design(ratios=ratios, torques=torques, reach_scale=reach_scale, wrist_position=wrist_position)


def compare(model: ArmModel, p, rng):
    """Worst relative errors (A, Jv, J) over N_POSES random poses."""
    pm, fid = build_pinocchio(model, p)
    data = pm.createData()
    worst = np.zeros(3)
    for _ in range(N_POSES):
        q = rng.uniform(-np.pi, np.pi, model.n)
        M = pin.crba(pm, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        J_pin = pin.computeFrameJacobian(pm, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        A = np.array(model.f_A(q, p))
        Jv = np.array(model.f_Jv(q, p))
        J = np.array(model.f_J(q, p))
        assert A.shape == (model.n, model.n) and Jv.shape == (3, model.n) and J.shape == (6, model.n)
        errs = (np.linalg.norm(A - M) / np.linalg.norm(M),
                np.linalg.norm(Jv - J_pin[:3]) / np.linalg.norm(J_pin[:3]),
                np.linalg.norm(J - J_pin) / np.linalg.norm(J_pin))
        worst = np.maximum(worst, errs)
        # elementwise too, with the absolute floor scaled by the matrix size
        np.testing.assert_allclose(A, M, rtol=RTOL, atol=RTOL * np.abs(M).max())
        np.testing.assert_allclose(J, J_pin, rtol=RTOL, atol=RTOL * np.abs(J_pin).max())
    assert worst[0] < RTOL, f"mass matrix vs pin.crba: {worst[0]:.3e}"
    assert worst[1] < RTOL, f"Jv vs pin frame Jacobian: {worst[1]:.3e}"
    assert worst[2] < RTOL, f"J vs pin frame Jacobian: {worst[2]:.3e}"
    return worst


from models import get_model  # noqa: E402


def test_baseline_is_sensitive_to_armature():
    """Sanity of the baseline itself: Pinocchio's CRBA adds model.armature on the diagonal,
    and the actuator inertias are not negligible, so dropping them would be caught."""
    model = get_model("hd")
    p = model.design(ratio=100.0)
    pm, _ = build_pinocchio(model, p)
    q = np.random.default_rng(1).uniform(-np.pi, np.pi, model.n)
    with_arm = pin.crba(pm, pm.createData(), q).copy()
    arm = pm.armature.copy()
    pm.armature = np.zeros(model.n)
    without = pin.crba(pm, pm.createData(), q).copy()
    np.testing.assert_allclose(np.diag(with_arm - without), arm, rtol=1e-12)
    A = np.array(model.f_A(q, p))
    assert np.linalg.norm(A - (np.triu(without) + np.triu(without, 1).T)) > 1e-3 * np.linalg.norm(A)


@pytest.mark.parametrize("tech", TECHS)
def test_each_technology(tech):
    model = get_model(tech)
    rng = np.random.default_rng(100 + TECHS.index(tech))
    compare(model, model.design(ratio=100.0), rng)
    compare(model, random_design(model, rng), rng)


@pytest.mark.parametrize("scale", [0.7, 1.4])
@pytest.mark.parametrize("tech", TECHS)
def test_reach_scaled(tech, scale):
    model = get_model(tech)
    rng = np.random.default_rng(int(200 + 10 * scale))
    compare(model, random_design(model, rng, reach_scale=scale), rng)


@pytest.mark.parametrize("techs", [("hd", "gen2", "gen3", "gen1", "gen2", "hd"),
                                   ("gen3", "gen1", "hd", "gen2", "hd", "gen1")])
def test_mixed_technologies(techs):
    model = get_model(techs)
    rng = np.random.default_rng(300)
    compare(model, random_design(model, rng), rng)
    compare(model, random_design(model, rng, reach_scale=1.2), rng)


@pytest.mark.parametrize("wrist_position", [0.0, 0.5, 1.0])
@pytest.mark.parametrize("tech", ["hd", "gen3"])
def test_wrist_delocalised(tech, wrist_position):
    model = get_model(tech, wrist_delocalised=True)
    rng = np.random.default_rng(400 + int(10 * wrist_position))
    compare(model, random_design(model, rng, wrist_position=wrist_position), rng)
    compare(model, random_design(model, rng, reach_scale=0.8, wrist_position=wrist_position), rng)


def test_wrist_bodies_move_to_host_link():
    """Delocalising really moves actuators 4-6 onto the forearm (else the test above is weak)."""
    model = get_model("hd", wrist_delocalised=True)
    p = model.design(ratio=100.0, wrist_position=0.5)
    links = {label: link for label, link, *_ in model.numeric_bodies(p)}
    assert {links[f"actuator_{j}"] for j in (4, 5, 6)} == {model.arm.wrist.host_link}
    rng = np.random.default_rng(5)
    q = rng.uniform(-np.pi, np.pi, model.n)
    A0 = np.array(model.f_A(q, model.design(ratio=100.0, wrist_position=0.0)))
    A1 = np.array(model.f_A(q, model.design(ratio=100.0, wrist_position=1.0)))
    assert np.linalg.norm(A0 - A1) > 1e-6 * np.linalg.norm(A0)


# ---- every packaged arm (issue 10) ----------------------------------------------------
from codesign.records.fields import package_data_path  # noqa: E402

from codesign.records.urdf import is_urdf_arm  # noqa: E402

# the DH arm files; the packaged URDF arm (panda) has its own baseline in test_panda_arm.py
PACKAGED_ARMS = sorted(p.stem for p in package_data_path("arms").glob("*.toml") if not is_urdf_arm(p))


def test_several_arms_are_packaged():
    assert {"ur3e", "ur5e", "ur10e", "ur16e"} <= set(PACKAGED_ARMS)


@pytest.mark.parametrize("tech", ["hd", "gen2"])
@pytest.mark.parametrize("arm", PACKAGED_ARMS)
def test_each_packaged_arm(arm, tech):
    model = ArmModel(arm, tech)
    rng = np.random.default_rng(500 + PACKAGED_ARMS.index(arm))
    compare(model, model.design(), rng)
    compare(model, random_design(model, rng), rng)
    compare(model, random_design(model, rng, reach_scale=0.6), rng)
