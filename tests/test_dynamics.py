"""Task torques (codesign.model.dynamics) against Pinocchio's RNEA on the same bodies plus a payload.

Pinocchio builds the kinematic tree, the payload body and the flange Jacobian itself; only
the body list and the DH table come from codesign (as in test_pinocchio_baseline)."""
import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from codesign.model import ArmModel  # noqa: E402
from codesign.model.dynamics import Dynamics  # noqa: E402
from test_pinocchio_baseline import build_pinocchio, random_design  # noqa: E402

N_POSES = 12


def _with_payload(pm, fid, mass, inertia):
    """Append the payload (centre at the flange origin, inertia in flange axes) to the last joint."""
    frame = pm.frames[fid]
    pm.appendBodyToJoint(frame.parentJoint, pin.Inertia(mass, np.zeros(3), inertia), frame.placement)
    return pm


def _rnea(pm, data, q, qdd):
    # Pinocchio's RNEA at rest: M qdd + g; the actuators' output inertias (armature) added explicitly
    # if this Pinocchio version's RNEA leaves them out, checked against CRBA.
    tau = pin.rnea(pm, data, q, np.zeros(pm.nv), qdd)
    M = pin.crba(pm, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    g = pin.computeGeneralizedGravity(pm, data, q)
    if not np.allclose(tau, M @ qdd + g, rtol=1e-9, atol=1e-9):
        tau = tau + pm.armature * qdd
    return tau


@pytest.mark.parametrize("tech,wrist", [("gen2", None), ("hd", None), ("gen3", 0.6)])
def test_task_torque_matches_rnea(tech, wrist):
    rng = np.random.default_rng(7)
    model = ArmModel(None, tech, wrist_delocalised=wrist is not None)
    dyn = Dynamics(model)
    p = random_design(model, rng, reach_scale=rng.uniform(0.7, 1.2), wrist_position=wrist)
    m_pl = 4.0
    L = rng.normal(size=(3, 3))
    I_pl = 0.01 * (L @ L.T + np.eye(3))
    pm, fid = build_pinocchio(model, p)
    pm = _with_payload(pm, fid, m_pl, I_pl)
    data = pm.createData()
    a = 3.0
    checked = 0
    while checked < N_POSES:
        q = rng.uniform(-np.pi, np.pi, model.n)
        pin.computeJointJacobians(pm, data, q)
        pin.updateFramePlacements(pm, data)
        J = pin.getFrameJacobian(pm, data, fid, pin.LOCAL_WORLD_ALIGNED)
        if abs(np.linalg.det(J)) < 1e-3:
            continue
        checked += 1
        # inverse dynamics at a random joint acceleration
        qdd = rng.normal(size=model.n)
        tau_c = np.array(dyn.f_inverse_dynamics(q, p, qdd, m_pl, I_pl)).ravel()
        tau_p = _rnea(pm, data, q, qdd)
        assert np.allclose(tau_c, tau_p, rtol=1e-8, atol=1e-8 * np.abs(tau_p).max())
        # task torque: the worst direction's RNEA torque equals it; random directions never exceed it
        req, grav, _ = (np.array(v) for v in dyn.f_task_torque(q, p, a, m_pl, I_pl))
        req, grav = req.ravel(), grav.ravel()
        g = pin.computeGeneralizedGravity(pm, data, q)
        assert np.allclose(grav, np.abs(g), atol=1e-5)
        G = np.linalg.solve(J, np.eye(6)[:, :3])
        for j in range(model.n):
            Mq = pin.crba(pm, data, q)
            Mq = np.triu(Mq) + np.triu(Mq, 1).T + np.diag(0 * pm.armature)
            u = _worst_direction(pm, data, q, G, j, g[j])
            tau_worst = _rnea(pm, data, q, G @ (a * u))
            assert abs(tau_worst[j]) == pytest.approx(req[j], rel=1e-7, abs=1e-5)
        U = rng.normal(size=(200, 3))
        U /= np.linalg.norm(U, axis=1, keepdims=True)
        taus = np.array([_rnea(pm, data, q, G @ (a * u)) for u in U])
        assert np.all(np.abs(taus) <= req + 1e-6)


def _worst_direction(pm, data, q, G, j, g_j):
    """The direction that loads joint j most, from Pinocchio's own torque map: tau_j(u) = c . u + g_j
    is affine in u, c found from three RNEA calls."""
    base = _rnea(pm, data, q, np.zeros(pm.nv))[j]
    c = np.array([_rnea(pm, data, q, G[:, k])[j] - base for k in range(3)])
    return np.sign(g_j if g_j != 0 else 1.0) * c / np.linalg.norm(c)
