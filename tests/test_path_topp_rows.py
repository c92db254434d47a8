"""The solved form of the time-optimal NLP (codesign.path.topp) against the full row list it stands
for: speed-type rows as bounds on c, paired torque rows, block-summed RMS rows. Baselines: the
per-point caps recomputed from the documented layout of Y and D, the full-row NLP (every row of
f_rows, lifted running sums, as IPOPT solved it before) solved here, and finite differences."""
import casadi as ca
import numpy as np
import pytest

from codesign.model import ArmModel
from codesign.path.cycle import PathCycle
from codesign.path.profile import point_limits
from codesign.path.spec import PathSpec, Segment

QA = np.radians([-30.0, -100.0, 100.0, -90.0, -90.0, 0.0])
QB = np.radians([60.0, -70.0, 80.0, -100.0, -80.0, 40.0])
PAYLOAD = (2.0, (0.004, 0.004, 0.002), (0.0, 0.0, 0.05))
N_JOINTS = 6
# (permissible speed factor, joint speed limit factor, continuous torque factor): which rows limit
# (joint speed limits a little below the envelope's zero-torque speed w_0, so that a step up stays below it)
CASES = {"safety": (1.0, 0.99, 1.0), "torque": (10.0, 0.99, 1.0), "safety_and_speed": (2.0, 0.5, 1.0),
         "rms": (10.0, 0.99, 0.35)}


@pytest.fixture(scope="module")
def cycle():
    model = ArmModel(None, "gen2")
    p = model.design(ratio=40.0)
    spec = PathSpec(tuple(QA), (Segment(tuple(QB), (), False, "chest", 0.3),
                                Segment(tuple(QA), (), False, "chest", 0.2)), 24, *PAYLOAD, None, 0.01)
    cyc = PathCycle(model, spec, p)
    return cyc, *cyc.program.values(p)


def _case(cycle, name):
    cyc, Y, D = cycle
    kv, kw, kc = CASES[name]
    n = N_JOINTS
    Y, D = Y.copy(), D.copy()
    Y[3 * n + 2] *= kv
    D[2 * n:3 * n] *= kw
    D[n:2 * n] *= kc
    return cyc.nlp, Y, D


def _full_row_time(nlp, Y, D):
    """The cycle time of the NLP over every row of f_rows (x = c and the running sums r)."""
    P = nlp.parameters(Y, D)
    x, p = ca.SX.sym("x", nlp.nx), ca.SX.sym("p", nlp.nP)
    c = x[:nlp.K]
    T = nlp.f_time(c, p)[0]
    solver = ca.nlpsol("full", "ipopt", {"x": x, "p": p, "f": T, "g": nlp.f_rows(x, p)},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-10})
    lbx, ubx = np.zeros(nlp.nx), np.full(nlp.nx, np.inf)
    lbx[nlp.K:] = -np.inf
    for sl in nlp.segment_slices:
        ubx[sl.start] = ubx[sl.stop - 1] = 0.0
    lbx[nlp.K:nlp.K + N_JOINTS + 1] = ubx[nlp.K:nlp.K + N_JOINTS + 1] = 0.0
    lbg, ubg = np.full(nlp.ng, -np.inf), np.zeros(nlp.ng)
    lbg[nlp.family_slices["lift"]] = 0.0
    sol = solver(x0=nlp.lifted(nlp.initial_guess(Y, D), P), p=P, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    assert solver.stats()["return_status"] == "Solve_Succeeded"
    return float(sol["f"])


def test_speed_bounds_are_the_speed_rows_limits(cycle):
    """c's upper bound at every inner point is the smallest of w_j / |q'_j| and v_perm / |p'|
    (Y: |p'| at row 3n, v_perm at 3n+2, |q'| from 3n+4; D: joint speed limits at 2n..3n)."""
    nlp, Y, D = _case(cycle, "safety_and_speed")
    n = N_JOINTS
    ub, _, _ = nlp.bounds(nlp.parameters(Y, D))
    with np.errstate(divide="ignore"):
        expect = np.minimum(np.min(D[2 * n:3 * n, None] / Y[3 * n + 4:], axis=0), Y[3 * n + 2] / Y[3 * n])
    inner = np.ones(nlp.K, bool)
    for sl in nlp.segment_slices:
        inner[sl.start] = inner[sl.stop - 1] = False
    assert np.allclose(ub[inner], expect[inner], rtol=1e-12)
    assert np.all(ub[~inner] == 0.0)


@pytest.mark.parametrize("name", list(CASES))
def test_optimum_is_the_full_row_nlps(cycle, name):
    """The solved form finds the full-row NLP's optimum; its rows hold, its multipliers are
    non-negative and complementary, and the case's family limits the profile."""
    nlp, Y, D = _case(cycle, name)
    sol = nlp.solve(Y, D, warm=False)
    assert sol.converged
    assert sol.time_s == pytest.approx(_full_row_time(nlp, Y, D), rel=1e-7)
    lift = np.zeros(nlp.ng, bool)
    lift[nlp.family_slices["lift"]] = True
    g, lam = sol.g[~lift], sol.lam_g[~lift]
    assert np.max(g) < 1e-7                     # IPOPT relaxes its bounds by 1e-8 (bound_relax_factor)
    assert np.max(np.abs(sol.g[lift])) < 1e-9
    assert np.min(lam) > -1e-9
    assert np.all(g[lam > 1e-6] > -1e-6)        # a row with a multiplier is active,
    assert np.max(lam[g < -1e-3], initial=0.0) < 1e-6     # a row well inside its limit has none
    labels = {lab.split()[0] for lab in point_limits(nlp, sol)[0]}
    expect = {"safety": {"safety"}, "torque": {"torque"}, "safety_and_speed": {"safety", "motor_speed"},
              "rms": {"rms"}}[name]
    assert expect <= labels
    if name == "rms":
        assert np.max(sol.g[nlp.family_slices["rms"]]) > -1e-6


@pytest.mark.parametrize("name", ["safety_and_speed", "torque", "rms"])
def test_dT_dP_of_the_limits_matches_finite_differences(cycle, name):
    """dT/dP (the bound multipliers folded in) against central differences of the re-solved time,
    for +-1e-5 relative steps of every point's permissible speed, of each joint speed limit, rated
    and continuous torque."""
    nlp, Y, D = _case(cycle, name)
    n = N_JOINTS
    sol = nlp.solve(Y, D, warm=False)
    dY, dD = nlp.sensitivity(sol)
    h = 1e-5

    def time_at(Yi, Di):
        s = nlp.solve(Yi, Di, warm=False)
        assert s.converged
        return s.time_s

    Yu, Yd = Y.copy(), Y.copy()
    Yu[3 * n + 2] *= 1 + h
    Yd[3 * n + 2] *= 1 - h
    fd = (time_at(Yu, D) - time_at(Yd, D)) / (2 * h)
    assert np.sum(dY[3 * n + 2] * Y[3 * n + 2]) == pytest.approx(fd, rel=1e-4, abs=1e-8)
    for i in list(range(0, n)) + list(range(n, 2 * n)) + list(range(2 * n, 3 * n)):
        Du, Dd = D.copy(), D.copy()
        Du[i] *= 1 + h
        Dd[i] *= 1 - h
        fd = (time_at(Y, Du) - time_at(Y, Dd)) / (2 * h)
        assert dD[i] * D[i] == pytest.approx(fd, rel=1e-4, abs=1e-8), i


@pytest.mark.parametrize("n, sizes, dwells", [(2, (3, 4), (0.3, 0.0)), (6, (7, 1, 12), (0.0, 0.5, 0.2))])
def test_assembled_derivatives_are_casadis_own(n, sizes, dwells):
    """The solver's Jacobian and Lagrangian Hessian, assembled from one interval's derivatives
    (codesign.path.topp_derivatives), against nlpsol's own derivatives of the whole NLP graph, at
    random points, parameters and multipliers: the same values (blocks of the RMS sums that cut
    through intervals and segments; a one-interval segment)."""
    from codesign.path.topp import DERIVATIVES, IPOPT_OPTIONS, ToppNLP
    nlp = ToppNLP(n, sizes, dwells)
    assert any(sl.start % nlp.block_width for sl in nlp.segment_slices)    # a block spans two segments
    ref = ca.nlpsol("ref", "ipopt", nlp._nlp, dict(IPOPT_OPTIONS))        # nlpsol derives them itself
    mine = {k: nlp.solver.get_function(v) for k, v in DERIVATIVES.items()}
    theirs = {k: ref.get_function(v) for k, v in DERIVATIVES.items()}
    rng = np.random.default_rng(3)
    nx, n_par, ng = nlp._nlp.size1_in(0), nlp._nlp.size1_in(1), nlp._nlp.size1_out(1)
    for _ in range(3):
        x, p = rng.uniform(0.1, 2.0, nx), rng.uniform(0.5, 2.0, n_par)
        lam_f, lam_g = rng.uniform(0.1, 2.0), rng.normal(size=ng)
        (g1, J1), (g2, J2) = mine["jac_g"](x, p), theirs["jac_g"](x, p)
        np.testing.assert_array_equal(np.array(g1), np.array(g2))
        J1, J2 = np.array(ca.densify(J1)), np.array(ca.densify(J2))
        assert np.abs(J2).max() > 0 and np.count_nonzero(J2[:, :nlp.K]) > nlp.K
        np.testing.assert_allclose(J1, J2, rtol=1e-12, atol=1e-12 * np.abs(J2).max())
        H1 = np.array(ca.densify(mine["hess_lag"](x, p, lam_f, lam_g)))
        H2 = np.array(ca.densify(theirs["hess_lag"](x, p, lam_f, lam_g)))
        assert np.count_nonzero(np.diag(H2)) >= nlp.K - 2 * len(sizes) and np.count_nonzero(np.triu(H2, 1))
        np.testing.assert_allclose(H1, H2, rtol=1e-12, atol=1e-12 * np.abs(H2).max())


@pytest.mark.parametrize("name", list(CASES))
def test_the_check_at_2N_from_the_profile_at_N_is_the_cold_solve_at_2N(cycle, name):
    """The grid-convergence check's profile at 2N started from the one at N (ToppNLP.refined_start):
    the cold start's optimum, its dT/dP, in fewer iterations; a layout that is not twice as fine is
    refused."""
    cyc, Y0, D0 = cycle
    nlp, Y, D = _case(cycle, name)
    fine_cycle = PathCycle(cyc.model, cyc.spec, cyc.model.design(ratio=40.0), 2 * cyc.N)
    kv, kw, kc = CASES[name]
    Yf, Df = fine_cycle.program.values(cyc.model.design(ratio=40.0))
    Yf, Df = Yf.copy(), Df.copy()
    Yf[3 * N_JOINTS + 2] *= kv
    Df[2 * N_JOINTS:3 * N_JOINTS] *= kw
    Df[N_JOINTS:2 * N_JOINTS] *= kc
    coarse = nlp.solve(Y, D, warm=False)
    cold = fine_cycle.nlp.solve(Yf, Df, warm=False)
    fine_cycle.nlp._warm = None
    start = fine_cycle.nlp.refined_start(nlp, coarse, Yf, Df)
    refined = fine_cycle.nlp.solve(Yf, Df, warm=False, start=start)
    assert cold.converged and refined.converged
    assert refined.time_s == pytest.approx(cold.time_s, rel=1e-7)
    assert refined.iterations < cold.iterations
    assert np.allclose(-refined.lam_p, -cold.lam_p, rtol=1e-3, atol=1e-6 * np.max(np.abs(cold.lam_p)))
    with pytest.raises(ValueError, match="half the intervals"):
        nlp.refined_start(nlp, coarse, Y, D)
