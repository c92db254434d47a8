"""The factored, compiled workspace evaluator against the direct symbolic model."""
import numpy as np
import pytest

from codesign.metric.evaluator import WorkspaceEvaluator
from codesign.model import ArmModel

CASES = [
    dict(technologies="hd"),
    dict(technologies="gen1"),
    dict(technologies="gen2"),
    dict(technologies="gen3"),
    dict(technologies=("hd", "gen2", "gen3", "gen1", "gen2", "hd")),
    dict(technologies="gen2", wrist_delocalised=True),
]


def _direct_max_mass(model, part, q, p):
    import casadi as ca
    A = {"total": model.A, "structure": model.A_s, "actuator": model.A_a}[part]
    f = ca.Function("f", [model.q, model.p], [model.max_reflected_mass_of(A)])
    return np.array([float(f(qi, p)) for qi in q])


@pytest.mark.parametrize("case", CASES, ids=lambda c: str(c))
def test_compiled_masses_equal_direct_model(case, small_sample):
    model = ArmModel(**case)
    ev = WorkspaceEvaluator(model, small_sample)
    rng = np.random.default_rng(3)
    for _ in range(2):
        p = model.design(ratios=rng.uniform(5, 200, 6), torques=rng.uniform(10, 200, 6),
                         reach_scale=rng.uniform(0.6, 1.5),
                         wrist_position=rng.uniform(0, 1) if model.wrist_delocalised else 0.0)
        idx = rng.choice(small_sample.n, 25, replace=False)
        for part in ("total", "structure", "actuator"):
            fast = ev.masses(p, part)[idx]
            direct = _direct_max_mass(model, part, small_sample.q[idx], p)
            np.testing.assert_allclose(fast, direct, rtol=1e-12)


@pytest.mark.parametrize("metric", ["median_smooth", "mean", "mrm"])
def test_objective_gradient_matches_finite_differences(metric, small_sample):
    model = ArmModel(technologies="gen2", wrist_delocalised=True)
    ev = WorkspaceEvaluator(model, small_sample)
    p = model.design(ratios=[40, 60, 80, 50, 70, 30], reach_scale=0.9, wrist_position=0.4)
    f0, g = ev.objective(p, metric, eps=0.05)
    assert np.all(np.isfinite(g))
    for k in range(model.n_design):
        h = 1e-6 * max(1.0, abs(p[k]))
        pp, pm = p.copy(), p.copy()
        pp[k] += h
        pm[k] -= h
        fd = (ev.objective(pp, metric, eps=0.05)[0] - ev.objective(pm, metric, eps=0.05)[0]) / (2 * h)
        assert fd == pytest.approx(g[k], rel=1e-4, abs=1e-7 * abs(f0)), model.design_names[k]


def test_mrm_against_monte_carlo_over_directions(small_sample):
    model = ArmModel(technologies="gen3")
    ev = WorkspaceEvaluator(model, small_sample)
    p = model.design(ratio=114)
    _, mrm = ev.masses_and_mrm(p)
    rng = np.random.default_rng(0)
    u = rng.normal(size=(200000, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    for i in (0, 7, 123):
        A = np.array(model.f_A(small_sample.q[i], p))
        J = np.array(model.f_Jv(small_sample.q[i], p))
        W = J @ np.linalg.solve(A, J.T)
        mc = 1.0 / np.einsum("ij,jk,ik->i", u, W, u)
        assert mrm[i] == pytest.approx(mc.mean(), abs=4 * mc.std() / np.sqrt(u.shape[0]))


def test_mass_matrix_parts_reassemble(small_sample):
    """A_s-only and A_a-only masses bracket nothing in particular, but the total uses both:
    the total maximal mass differs from either part alone for a geared HD arm."""
    model = ArmModel(technologies="hd")
    ev = WorkspaceEvaluator(model, small_sample)
    p = model.design(ratio=100)
    tot, st, ac = (np.median(ev.masses(p, k)) for k in ("total", "structure", "actuator"))
    assert st < tot and ac < tot


def test_pose_data_is_cached_by_content_and_recomputed_when_damaged(small_sample, capsys):
    from codesign.infra.cache import cache_root
    from codesign.metric.sampling import PoseSample
    from codesign.records.catalogue import default_catalogue
    model = ArmModel(technologies="gen2")
    region = default_catalogue().region("chest")
    ev = WorkspaceEvaluator(model, small_sample, region)
    fresh = ev._pose_data(np.ascontiguousarray(small_sample.q))          # computed, not read back
    assert np.array_equal(ev.Y, fresh)
    key = ev._pose_data_key(np.ascontiguousarray(small_sample.q))
    entry = cache_root() / "pose_data" / f"{key}.npz"
    assert entry.exists()
    # another technology: the same pose functions, the same entry; other poses: another key
    assert WorkspaceEvaluator(ArmModel(technologies="hd"), small_sample, region)._pose_data_key(
        np.ascontiguousarray(small_sample.q)) == key
    q2 = small_sample.q.copy()
    q2[0, 1] += 1e-9
    assert ev._pose_data_key(q2) != key
    # a damaged entry is reported and recomputed, never trusted
    entry.write_bytes(b"not an npz")
    again = WorkspaceEvaluator(model, small_sample, region)
    assert "unreadable" in capsys.readouterr().err
    assert np.array_equal(again.Y, fresh)
    # a sub-sample of the first poses shares the rows (no copy) and equals its own computation
    sub = ev.for_sample(PoseSample(small_sample.q[:200], small_sample.spec, 300, small_sample.det[:200]))
    assert np.shares_memory(sub.Y, ev.Y)
    assert np.array_equal(sub.Y, ev._pose_data(np.ascontiguousarray(small_sample.q[:200])))
    p = model.design(ratio=57.0)
    assert sub.objective(p, "achievable_safe_speed", 0.05)[0] == pytest.approx(
        float(np.median(sub.speeds(p)["achievable_smooth"])), rel=0.05)
