"""The time-optimal profile (codesign.path) against independent baselines: toppra with Pinocchio's
RNEA, the analytic rest-to-rest time 2 sqrt(L/a), an independent check of every constraint on a
grid four times finer, and finite differences of the cycle time in the design."""
import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pytestmark = [pytest.mark.pinocchio, pytest.mark.xdist_group("path_toppra")]
toppra = pytest.importorskip("toppra")

from codesign.model import ArmModel  # noqa: E402
from codesign.path.cycle import PathCycle  # noqa: E402
from codesign.path.geometry import spline_segment  # noqa: E402
from codesign.path.spec import PathSpec, Segment  # noqa: E402
from test_dynamics import _rnea, _with_payload  # noqa: E402
from test_pinocchio_baseline import build_pinocchio  # noqa: E402

PAYLOAD = (2.0, (0.004, 0.004, 0.002), (0.0, 0.0, 0.05))
QA = np.radians([-30.0, -100.0, 100.0, -90.0, -90.0, 0.0])
QB = np.radians([60.0, -70.0, 80.0, -100.0, -80.0, 40.0])


def _spec(qa, qb, region, N, dwell=0.0, payload=PAYLOAD, via=()):
    return PathSpec(tuple(qa), (Segment(tuple(qb), tuple(map(tuple, via)), False, region, dwell),), N,
                    payload[0], payload[1], payload[2], None, 0.01)


def _pin(model, p, payload=PAYLOAD):
    pm, fid = build_pinocchio(model, p)
    pm = _with_payload(pm, fid, payload[0], np.diag(payload[1]), np.asarray(payload[2]))
    return pm, fid, pm.createData()


def _pin_v_perm(model, pm, data, fid, q, dq, region):
    """Permissible tool speed (m/s) from Pinocchio's mass matrix (CRBA + armature + payload) and
    Jacobian: m_u = (u^T J_v M^-1 J_v^T u)^-1, ISO reduced mass, the region's transient force."""
    M = pin.crba(pm, data, q)                     # this Pinocchio's CRBA includes the armature
    M = np.triu(M) + np.triu(M, 1).T
    J = pin.computeFrameJacobian(pm, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
    v = J @ dq
    u = v / np.linalg.norm(v)
    m_u = 1.0 / (u @ J @ np.linalg.solve(M, J.T) @ u)
    mu = m_u * region.m_H / (m_u + region.m_H)
    return region.force_limit("transient") / np.sqrt(region.k * mu), np.linalg.norm(v)


def _toppra_time(pm, data, grid, T, vlim_of_s, N):
    """toppra's time over the same joint path (linear spline) on N intervals."""
    path = toppra.SplineInterpolator([0.0, 1.0], np.vstack([grid.q[0], grid.q[-1]]))

    def inv_dyn(q, qd, qdd):
        return _rnea(pm, data, q, qdd, qd)
    tau = toppra.constraint.JointTorqueConstraint(inv_dyn, np.vstack([-T, T]).T, np.zeros(len(T)))
    vel = toppra.constraint.JointVelocityConstraintVarying(vlim_of_s)
    alg = toppra.algorithm.TOPPRA([vel, tau], path, gridpoints=np.linspace(0, 1, N + 1), parametrizer="ParametrizeConstAccel")
    sdd, sd, v, K = alg.compute_parameterization(0, 0, return_data=True)
    assert sd is not None
    ds = 1.0 / N
    return float(np.sum(2 * ds / (sd[:-1] + sd[1:])))


@pytest.fixture(scope="module")
def hd_case():
    model = ArmModel(None, "hd")
    p = model.design(ratio=100.0)
    spec = _spec(QA, QB, "chest", 100)
    cyc = PathCycle(model, spec, p)
    sol, Y, D = cyc.solve(p, warm=False)
    assert sol.converged
    return model, p, spec, cyc, sol, Y, D


def test_rms_not_active_in_the_toppra_case(hd_case):
    # toppra has no RMS constraint: the comparison is only fair where it does not bind
    _, _, _, cyc, sol, _, _ = hd_case
    assert np.max(sol.g[cyc.nlp.family_slices["rms"]]) < -1e-3


def test_permissible_speed_matches_pinocchio(hd_case):
    model, p, spec, cyc, sol, Y, D = hd_case
    pm, fid, data = _pin(model, p)
    region = model.catalogue.region("chest")
    gr = cyc.grids[0]
    for k in range(1, len(gr.s) - 1, 7):
        v_pin, pn = _pin_v_perm(model, pm, data, fid, gr.q[k], gr.dq[k], region)
        assert Y[3 * 6 + 2, k] == pytest.approx(v_pin, rel=1e-8)
        assert Y[3 * 6, k] == pytest.approx(pn, rel=1e-10)


def test_time_matches_toppra_with_pinocchio_rnea(hd_case):
    """Same path, joint speed and torque limits, same per-point speed bound: within 1 %."""
    model, p, spec, cyc, sol, Y, D = hd_case
    n = model.n
    pm, fid, data = _pin(model, p)
    gr = cyc.grids[0]
    T, w = D[:n], D[2 * n:3 * n]
    beta = Y[3 * n + 2] / Y[3 * n]                          # s_dot bound of the safety row, per grid point

    def vlim(s):
        b = np.interp(s, gr.s, beta)
        lim = np.minimum(w, np.abs(gr.dq[0]) * b)
        return np.vstack([-lim, lim]).T
    t_fine = _toppra_time(pm, data, gr, T, vlim, 400)
    t_same = _toppra_time(pm, data, gr, T, vlim, 100)
    # toppra's own discretisation error at 100 intervals, for the record
    assert abs(t_same - t_fine) / t_fine < 0.01
    assert abs(sol.time_s - t_fine) / t_fine < 0.01


def test_constraints_hold_on_a_four_times_finer_grid(hd_case):
    """b = s_dot^2 linear on each interval (the transcription's own profile), evaluated on 4x as
    many points with Pinocchio: torque within 1 % of the rating, joint speeds within the limit,
    tool speed within 0.5 % of the permissible speed computed from Pinocchio's mass matrix."""
    model, p, spec, cyc, sol, Y, D = hd_case
    n = model.n
    pm, fid, data = _pin(model, p)
    region = model.catalogue.region("chest")
    N = cyc.N
    c = sol.c
    b = c * c
    fine = spline_segment([QA, QB], 4 * N)
    T, w = D[:n], D[2 * n:3 * n]
    worst_tau, worst_v, worst_w = 0.0, 0.0, 0.0
    for i, s in enumerate(fine.s):
        k = min(int(np.floor(s * N + 1e-12)), N - 1)
        a = (b[k + 1] - b[k]) * N / 2
        bs = b[k] + 2 * a * (s - k / N)
        q, dq, ddq = fine.q[i], fine.dq[i], fine.ddq[i]
        qd, qdd = dq * np.sqrt(max(bs, 0.0)), dq * a + ddq * bs
        tau = _rnea(pm, data, q, qdd, qd)
        worst_tau = max(worst_tau, np.max(np.abs(tau) / T))
        worst_w = max(worst_w, np.max(np.abs(qd) / w))
        if 0 < i < 4 * N:
            v_perm, pn = _pin_v_perm(model, pm, data, fid, q, dq, region)
            worst_v = max(worst_v, pn * np.sqrt(bs) / v_perm)
    assert worst_tau <= 1.01
    assert worst_w <= 1.0 + 1e-6
    assert worst_v <= 1.005
    assert worst_v > 0.99              # the safety limit is active somewhere: the check has teeth


def test_single_joint_rest_to_rest_is_two_sqrt_L_over_a():
    """Joint 6 alone (the tool point on its axis: no safety row), torque-bound: the time is
    2 sqrt(L / alpha), alpha = T_6 / M_66 with M from Pinocchio (CRBA + armature + payload)."""
    model = ArmModel(None, "hd")
    p = model.design(ratio=100.0, torques=[150, 150, 150, 100, 100, 28])
    payload = (0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    qa = np.radians([0.0, -90.0, 0.0, -90.0, 0.0, 0.0])
    L = 0.01                                        # rad
    qb = qa + np.array([0, 0, 0, 0, 0, L])
    dwell = 20.0                                    # keeps the RMS row inactive
    cyc = PathCycle(model, _spec(qa, qb, "hands_and_fingers", 40, dwell, payload), p)
    sol, Y, D = cyc.solve(p, warm=False)
    assert sol.converged
    pm, fid, data = _pin(model, p, payload)
    M = pin.crba(pm, data, qa)
    alpha = 28.0 / M[5, 5]                          # CRBA with the armature
    assert np.sqrt(L * alpha) < D[2 * 6 + 5]        # the joint speed limit is not reached
    assert sol.time_s - dwell == pytest.approx(2 * np.sqrt(L / alpha), rel=1e-6)


@pytest.mark.slow
def test_cycle_time_gradient_matches_finite_differences():
    model = ArmModel(None, "gen2", wrist_delocalised=True)
    spec = PathSpec(tuple(QA), (Segment(tuple(QB), (), False, "hands_and_fingers", 0.2),
                                Segment(tuple(QA), (), False, "chest", 0.2)), 30, *PAYLOAD, None, 0.01)
    p = model.design(ratios=[40, 35, 30, 25, 20, 15], torques=[120, 140, 90, 25, 20, 15], reach=0.8,
                     wrist_position=0.4)
    cyc = PathCycle(model, spec, p)
    T, g = cyc.time_and_gradient(p)
    assert np.linalg.norm(g) > 0
    for i in range(model.n_design):
        h = 1e-5 * max(1.0, abs(p[i]))
        up, dn = p.copy(), p.copy()
        up[i] += h
        dn[i] -= h
        fd = (cyc.solve(up)[0].time_s - cyc.solve(dn)[0].time_s) / (2 * h)
        assert g[i] == pytest.approx(fd, rel=1e-4, abs=1e-7 * T), model.design_names[i]
