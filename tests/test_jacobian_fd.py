"""f_Jv against finite differences of the flange position; reflected masses against numpy.

Baselines: central differences of the forward kinematics (frame n origin), and
numpy.linalg.eigvalsh / solve on the f_A and f_Jv matrices.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest


TECHS = ("hd", "gen1", "gen2", "gen3")
RTOL = 1e-9
N_POSES = 60

from models import get_model  # noqa: E402


def random_design(model, rng, reach_scale=1.0):
    ratios = rng.uniform(5.0, 200.0, model.n)
    torques = np.array(model.arm.rated_torques) * rng.uniform(0.5, 2.0, model.n)
    return model.design(ratios=ratios, torques=torques, reach_scale=reach_scale)


def random_pose(rng, n, model, p, min_sigma=1e-2):
    """A random pose away from translational singularities (smallest singular value of Jv)."""
    while True:
        q = rng.uniform(-np.pi, np.pi, n)
        if np.linalg.svd(np.array(model.f_Jv(q, p)), compute_uv=False)[-1] > min_sigma:
            return q


def numpy_W(model, q, p):
    A = np.array(model.f_A(q, p))
    Jv = np.array(model.f_Jv(q, p))
    return Jv @ np.linalg.solve(A, Jv.T), A, Jv


def m_max_numpy(W):
    W = (W + W.T) / 2
    return 1.0 / np.linalg.eigvalsh(W)[0]


# ---- Jacobian vs finite differences ---------------------------------------------

@pytest.mark.parametrize("scale", [1.0, 0.7, 1.4])
def test_jv_matches_central_differences(scale):
    model = get_model("gen2")
    pos = ca.Function("flange", [model.q, model.p], [model.frames[model.n][:3, 3]])
    rng = np.random.default_rng(11)
    h = 1e-5
    worst = 0.0
    for _ in range(30):
        p = random_design(model, rng, reach_scale=scale)
        q = rng.uniform(-np.pi, np.pi, model.n)
        Jv = np.array(model.f_Jv(q, p))
        fd = np.zeros((3, model.n))
        for j in range(model.n):
            e = np.zeros(model.n)
            e[j] = h
            # 4th-order central difference: truncation ~ h^4, round-off ~ eps/h
            fd[:, j] = (-np.array(pos(q + 2 * e, p)).ravel() + 8 * np.array(pos(q + e, p)).ravel()
                        - 8 * np.array(pos(q - e, p)).ravel() + np.array(pos(q - 2 * e, p)).ravel()) / (12 * h)
        worst = max(worst, np.abs(Jv - fd).max())
        np.testing.assert_allclose(Jv, fd, rtol=0, atol=1e-9)
    assert worst < 1e-9


def test_jv_of_last_joint_is_zero_and_flange_on_axis():
    """The flange is the origin of frame n, on joint n's axis: column n of Jv vanishes."""
    model = get_model("hd")
    rng = np.random.default_rng(12)
    for _ in range(20):
        p = random_design(model, rng)
        q = rng.uniform(-np.pi, np.pi, model.n)
        Jv = np.array(model.f_Jv(q, p))
        assert np.abs(Jv[:, -1]).max() < 1e-14
        assert np.abs(Jv[:, :-1]).max() > 0.05


# ---- maximal reflected mass vs numpy eigvalsh -------------------------------------

@pytest.mark.parametrize("tech", TECHS)
def test_m_max_matches_eigvalsh(tech):
    model = get_model(tech)
    rng = np.random.default_rng(20 + TECHS.index(tech))
    worst = 0.0
    for k in range(N_POSES):
        p = model.design(ratio=100.0) if k == 0 else random_design(model, rng, reach_scale=rng.uniform(0.6, 1.5))
        q = random_pose(rng, model.n, model, p)
        W, _, _ = numpy_W(model, q, p)
        ref = m_max_numpy(W)
        got = float(model.f_m_max(q, p))
        worst = max(worst, abs(got - ref) / ref)
    assert worst < RTOL, f"{tech}: worst relative error {worst:.3e}"


@pytest.mark.parametrize("techs", [("hd", "gen2", "gen3", "gen1", "gen2", "hd")])
def test_m_max_mixed_and_delocalised(techs):
    rng = np.random.default_rng(30)
    for model in (get_model(techs), get_model("gen3", wrist_delocalised=True)):
        for _ in range(30):
            p = random_design(model, rng)
            if model.wrist_delocalised:
                p[-1] = rng.uniform(0.0, 1.0)
            q = random_pose(rng, model.n, model, p)
            W, _, _ = numpy_W(model, q, p)
            ref = m_max_numpy(W)
            assert abs(float(model.f_m_max(q, p)) - ref) <= RTOL * ref


@pytest.mark.parametrize("tech", TECHS)
def test_structure_only_and_actuator_only(tech):
    model = get_model(tech)
    f_s = ca.Function("m_s", [model.q, model.p], [model.max_reflected_mass_of(model.A_s)])
    f_a = ca.Function("m_a", [model.q, model.p], [model.max_reflected_mass_of(model.A_a)])
    rng = np.random.default_rng(40 + TECHS.index(tech))
    for _ in range(30):
        p = random_design(model, rng)
        q = random_pose(rng, model.n, model, p)
        A = np.array(model.f_A(q, p))
        Jv = np.array(model.f_Jv(q, p))
        I_a = np.array([float(x) for x in model.actuator_inertias(p)])
        A_a = np.diag(I_a)
        A_s = A - A_a
        # A_s alone must be symmetric positive definite (it is a sum of link inertias)
        assert np.linalg.eigvalsh(A_s)[0] > 0
        for f, M in ((f_s, A_s), (f_a, A_a)):
            ref = m_max_numpy(Jv @ np.linalg.solve(M, Jv.T))
            got = float(f(q, p))
            assert abs(got - ref) <= RTOL * ref, (got, ref)
        # adding inertia can only increase the maximal reflected mass (Loewner order)
        m_tot = float(model.f_m_max(q, p))
        assert m_tot >= max(float(f_s(q, p)), float(f_a(q, p))) * (1 - 1e-12)


# ---- directional reflected mass ------------------------------------------------------

@pytest.mark.parametrize("tech", TECHS)
def test_m_dir_matches_quadratic_form(tech):
    model = get_model(tech)
    rng = np.random.default_rng(50 + TECHS.index(tech))
    worst = 0.0
    for _ in range(40):
        p = random_design(model, rng)
        q = random_pose(rng, model.n, model, p)
        W, _, _ = numpy_W(model, q, p)
        u = rng.normal(size=3) * rng.uniform(0.1, 10.0)        # not normalised on purpose
        uh = u / np.linalg.norm(u)
        ref = 1.0 / (uh @ W @ uh)
        got = float(model.f_m_dir(q, p, u))
        worst = max(worst, abs(got - ref) / ref)
        # every directional mass is bounded by the maximal one
        assert got <= float(model.f_m_max(q, p)) * (1 + 1e-12)
    assert worst < RTOL


def test_m_dir_along_principal_axis_equals_m_max():
    model = get_model("gen1")
    rng = np.random.default_rng(60)
    for _ in range(20):
        p = random_design(model, rng)
        q = random_pose(rng, model.n, model, p)
        W, _, _ = numpy_W(model, q, p)
        w, V = np.linalg.eigh((W + W.T) / 2)
        got = float(model.f_m_dir(q, p, V[:, 0]))
        ref = 1.0 / w[0]
        assert abs(got - ref) <= RTOL * ref
        assert abs(float(model.f_m_max(q, p)) - ref) <= RTOL * ref
