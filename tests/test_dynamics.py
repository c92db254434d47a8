"""Task torques (codesign.model.dynamics) against Pinocchio's RNEA on the same bodies plus a payload.

Pinocchio builds the kinematic tree, the payload body and the flange Jacobian itself; only
the body list and the DH table come from codesign (as in test_pinocchio_baseline)."""
import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pytestmark = pytest.mark.pinocchio

from codesign.model import ArmModel  # noqa: E402
from codesign.model.dynamics import Dynamics  # noqa: E402
from test_pinocchio_baseline import build_pinocchio, random_design  # noqa: E402

N_POSES = 12


def _with_payload(pm, fid, mass, inertia, com=np.zeros(3)):
    """Append the payload (centre at com in flange axes, inertia about it) to the last joint."""
    frame = pm.frames[fid]
    pm.appendBodyToJoint(frame.parentJoint, pin.Inertia(mass, np.asarray(com, float), inertia), frame.placement)
    return pm


def _rnea(pm, data, q, qdd, qd=None):
    # Pinocchio's RNEA: M qdd + c(q, qd) + g; the actuators' output inertias (armature) added
    # explicitly if this Pinocchio version's RNEA leaves them out, checked against CRBA.
    qd = np.zeros(pm.nv) if qd is None else qd
    tau = pin.rnea(pm, data, q, qd, qdd)
    M = pin.crba(pm, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    nle = pin.nonLinearEffects(pm, data, q, qd)
    if not np.allclose(tau, M @ qdd + nle, rtol=1e-9, atol=1e-9):
        tau = tau + pm.armature * qdd
    return tau


def _setup(tech, wrist, seed, com):
    rng = np.random.default_rng(seed)
    model = ArmModel(None, tech, wrist_delocalised=wrist is not None)
    dyn = Dynamics(model)
    p = random_design(model, rng, reach_scale=rng.uniform(0.7, 1.2), wrist_position=wrist)
    L = rng.normal(size=(3, 3))
    payload = (4.0, 0.01 * (L @ L.T + np.eye(3)), np.asarray(com, float))
    pm, fid = build_pinocchio(model, p)
    pm = _with_payload(pm, fid, *payload)
    return rng, model, dyn, p, payload, pm, fid, pm.createData()


def _poses(rng, pm, data, fid, n, count):
    """Random poses away from singularities, with Pinocchio's flange Jacobian and its time variation."""
    while count:
        q = rng.uniform(-np.pi, np.pi, n)
        pin.computeJointJacobians(pm, data, q)
        pin.updateFramePlacements(pm, data)
        J = pin.getFrameJacobian(pm, data, fid, pin.LOCAL_WORLD_ALIGNED)
        if abs(np.linalg.det(J)) < 1e-3:
            continue
        count -= 1
        yield q, J


def _pin_drift(pm, data, fid, q, qd):
    """Jdot qd of the flange from Pinocchio: its classical acceleration at qdd = 0 (world axes)."""
    pin.forwardKinematics(pm, data, q, qd, np.zeros(pm.nv))
    pin.updateFramePlacements(pm, data)
    acc = pin.getFrameClassicalAcceleration(pm, data, fid, pin.LOCAL_WORLD_ALIGNED)
    return np.concatenate([acc.linear, acc.angular])


@pytest.mark.parametrize("tech,wrist,com", [("gen2", None, (0.0, 0.0, 0.0)), ("hd", None, (0.03, -0.02, 0.08)),
                                            ("gen3", 0.6, (0.05, 0.04, 0.1))])
def test_inverse_dynamics_with_velocity_matches_rnea(tech, wrist, com):
    """tau = A_t qdd + c(q, qd) + g against Pinocchio's RNEA at random (q, qd, qdd), the payload off
    the flange; and Jdot qd against Pinocchio's classical acceleration and a finite difference of J."""
    rng, model, dyn, p, (m_pl, I_pl, c_pl), pm, fid, data = _setup(tech, wrist, 3, com)
    f_J = model.f_J
    for q, J in _poses(rng, pm, data, fid, model.n, N_POSES):
        qd, qdd = rng.normal(size=model.n), rng.normal(size=model.n)
        tau_c = np.array(dyn.f_inverse_dynamics(q, p, qd, qdd, m_pl, I_pl, c_pl)).ravel()
        tau_p = _rnea(pm, data, q, qdd, qd)
        assert np.allclose(tau_c, tau_p, rtol=1e-8, atol=1e-8 * np.abs(tau_p).max())
        drift = np.array(dyn.f_jacobian_drift(q, p, qd)).ravel()
        assert np.allclose(drift, _pin_drift(pm, data, fid, q, qd), rtol=1e-8, atol=1e-9)
        h = 1e-6
        fd = (np.array(f_J(q + h * qd, p)) - np.array(f_J(q - h * qd, p))) / (2 * h) @ qd
        assert np.allclose(drift, fd, rtol=1e-5, atol=1e-6)


def _pin_forms(pm, data, fid, q, J):
    """Pinocchio's own torque map of the held-orientation task: tau(u_a, u_v) =
    a r . u_a + v^2 u_v^T Q u_v + g, with r (n x 3) and Q (n x 3 x 3) found by RNEA calls."""
    n = pm.nv
    Jinv = np.linalg.pinv(J)                      # J^-1, or the minimum-norm motion of a redundant arm
    G = Jinv[:, :3]
    g = pin.computeGeneralizedGravity(pm, data, q)
    r = np.stack([_rnea(pm, data, q, G[:, k]) - g for k in range(3)], axis=1)

    def h(x):                                    # velocity part at qd = G x, orientation held
        qd = G @ x
        return _rnea(pm, data, q, -Jinv @ _pin_drift(pm, data, fid, q, qd), qd) - g
    E = np.eye(3)
    Q = np.zeros((n, 3, 3))
    for k in range(3):
        Q[:, k, k] = h(E[k])
    for k, l in ((0, 1), (0, 2), (1, 2)):
        Q[:, k, l] = Q[:, l, k] = (h(E[k] + E[l]) - Q[:, k, k] - Q[:, l, l]) / 2
    return G, g, r, Q


@pytest.mark.parametrize("tech,wrist,com", [("gen2", None, (0.0, 0.0, 0.0)), ("hd", None, (0.04, 0.03, 0.06)),
                                            ("gen3", 0.6, (0.0, -0.05, 0.12))])
@pytest.mark.parametrize("v", [0.0, 1.5])
def test_task_torque_matches_rnea(tech, wrist, com, v):
    """The worst-direction task torque equals Pinocchio's RNEA torque at its own worst pair of
    directions (from Pinocchio's torque map), and no random pair of directions exceeds it."""
    rng, model, dyn, p, (m_pl, I_pl, c_pl), pm, fid, data = _setup(tech, wrist, 7, com)
    a = 3.0
    for q, J in _poses(rng, pm, data, fid, model.n, N_POSES // 2):
        check_task_torque(dyn, pm, data, fid, q, J, p, a, v, (m_pl, I_pl, c_pl), rng)


def check_task_torque(dyn, pm, data, fid, q, J, p, a, v, payload, rng):
    """At pose q: codesign's worst-pair task torque against Pinocchio's torque map (r, Q, g)."""
    req, grav, r_c, Q_c = (np.array(o) for o in dyn.f_task_torque(q, p, a, v, *payload))
    req, grav = req.ravel(), grav.ravel()
    G, g, r, Q = _pin_forms(pm, data, fid, q, J)
    assert np.allclose(grav, np.abs(g), atol=1e-5)
    assert np.allclose(r_c, r, rtol=1e-7, atol=1e-7 * np.abs(r).max())
    assert np.allclose(Q_c.reshape(-1, 3, 3), Q, rtol=1e-6, atol=1e-7 * np.abs(Q).max())
    Jinv = np.linalg.pinv(J)

    def tau_pin(u_a, u_v):
        qd = v * G @ u_v
        qdd = a * G @ u_a - Jinv @ _pin_drift(pm, data, fid, q, qd)
        return _rnea(pm, data, q, qdd, qd)
    for j in range(pm.nv):
        lam, vec = np.linalg.eigh(Q[j])
        # worst pair: u_a along r_j, u_v along the eigenvector that pushes g_j + v^2 l furthest
        cands = [(abs(g[j] + v * v * lam[i]), vec[:, i]) for i in (0, 2)]
        _, u_v = max(cands, key=lambda c: c[0])
        t0 = tau_pin(np.zeros(3), u_v)[j]
        u_a = np.sign(t0 if t0 != 0 else 1.0) * r[j] / np.linalg.norm(r[j])
        assert abs(tau_pin(u_a, u_v)[j]) == pytest.approx(req[j], rel=1e-6, abs=1e-5)
    U = rng.normal(size=(100, 2, 3))
    U /= np.linalg.norm(U, axis=2, keepdims=True)
    taus = np.array([tau_pin(ua, uv) for ua, uv in U])
    assert np.all(np.abs(taus) <= req + 1e-6)


def test_extreme_eigenvalues_against_numpy_and_finite_at_degenerate_matrices():
    """sym3_extreme_eigs: the largest and smallest eigenvalue against numpy's eigvalsh, and a
    finite gradient at the matrices where the plain trigonometric formula's derivative is not
    (zero, isotropic, rank one, two equal eigenvalues)."""
    import casadi as ca
    from codesign.model.linalg import sym3_extreme_eigs
    M = ca.SX.sym("M", 3, 3)
    S = (M + M.T) / 2
    hi, lo = sym3_extreme_eigs(S)
    f = ca.Function("e", [M], [hi, lo, ca.jacobian(ca.vertcat(hi, lo), ca.vec(M))])
    rng = np.random.default_rng(4)
    for _ in range(50):
        A = rng.normal(size=(3, 3)) * 10 ** rng.uniform(-3, 3)
        A = (A + A.T) / 2
        h, l, _ = f(A)
        w = np.linalg.eigvalsh(A)
        scale = np.abs(w).max()
        assert float(h) == pytest.approx(w[-1], abs=1e-9 * scale + 4e-9)
        assert float(l) == pytest.approx(w[0], abs=1e-9 * scale + 4e-9)
    v = np.array([1.0, 2.0, -0.5])
    for A in (np.zeros((3, 3)), 2.5 * np.eye(3), np.outer(v, v), np.diag([1.0, 1.0, 3.0])):
        h, l, J = f(A)
        w = np.linalg.eigvalsh(A)
        tol = 1e-6 * max(1.0, np.abs(w).max())          # the arccos clamp's cost at repeated eigenvalues
        assert float(h) == pytest.approx(w[-1], abs=tol) and float(l) == pytest.approx(w[0], abs=tol)
        assert np.all(np.isfinite(np.array(J)))
