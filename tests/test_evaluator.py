"""The factored, compiled workspace evaluator against the direct symbolic model."""
import numpy as np
import pytest

import codesign.metric.evaluator as evaluator_module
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
    # within a process, evaluators of the same poses and pose functions share one read-only array
    # (without reading the cache again); once none is alive, it is gone
    other = WorkspaceEvaluator(ArmModel(technologies="hd"), small_sample, region)
    assert np.shares_memory(other.Y, ev.Y) and not other.Y.flags.writeable
    import gc
    few = PoseSample(small_sample.q[:50].copy(), small_sample.spec, 75, small_sample.det[:50].copy())
    alone = WorkspaceEvaluator(model, few, region)
    few_key = alone._pose_data_key(np.ascontiguousarray(few.q))
    assert few_key in evaluator_module._LIVE_POSE_DATA
    del alone
    gc.collect()
    assert few_key not in evaluator_module._LIVE_POSE_DATA
    # a damaged entry is reported and recomputed, never trusted (in a new process: nothing shared)
    entry.write_bytes(b"not an npz")
    evaluator_module._LIVE_POSE_DATA.clear()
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


@pytest.mark.parametrize("case", [dict(technologies="gen2"), dict(technologies="gen2", wrist_delocalised=True)],
                         ids=["gen2", "gen2-wrist"])
def test_narrowed_pose_data_keeps_every_regressor_and_the_direct_models_metrics(case, small_sample):
    """The pose data keeps only the distinct regressors that are not zero: every dropped one, put back
    by FactoredModel.expand, is the full regressor bit for bit, and the evaluator's metrics and
    gradients over a few poses are those of the direct symbolic model (no factorisation)."""
    import casadi as ca
    from codesign.metric.sampling import PoseSample
    model = ArmModel(**case)
    ev = WorkspaceEvaluator(model, small_sample)
    F = ev.factored
    assert ev.Y.shape[1] == F.n_y < 0.85 * F.n_y_full                 # at least 15 % narrower
    q = small_sample.q[:6]
    full = ca.Function("full", [model.q], [ca.vertcat(*F.regressors)])
    y = ca.SX.sym("y", F.n_y)
    put_back = ca.Function("put_back", [y], [ca.vertcat(*F.expand(y))])
    for i, qi in enumerate(q):
        yi = np.asarray(F.f_pose_data(qi), dtype=float).ravel()
        np.testing.assert_array_equal(np.asarray(put_back(yi)).ravel(), np.asarray(full(qi)).ravel())
        np.testing.assert_allclose(ev.Y[i], yi, rtol=1e-14, atol=1e-300)      # the compiled row map
    sub = ev.for_sample(PoseSample(q, small_sample.spec, q.shape[0], small_sample.det[:6]))
    from codesign.model.linalg import mean_reflected_mass
    direct = ca.Function("direct", [model.q, model.p], [ca.vertcat(model.m_max, mean_reflected_mass(model.Lambda_v))])
    g_direct = ca.Function("g", [model.q, model.p], [ca.jacobian(direct(model.q, model.p), model.p)])
    rng = np.random.default_rng(5)
    for _ in range(2):
        p = model.design(ratios=rng.uniform(5, 200, 6), reach_scale=rng.uniform(0.6, 1.5),
                         wrist_position=rng.uniform(0, 1) if model.wrist_delocalised else None)
        vals = np.array([np.asarray(direct(qi, p)).ravel() for qi in q])
        grads = np.array([np.asarray(g_direct(qi, p)) for qi in q])
        for k, metric in enumerate(("mean_max_reflected_mass", "MRM")):
            val, grad = sub.objective(p, metric)
            assert val == pytest.approx(vals[:, k].mean(), rel=1e-12)
            np.testing.assert_allclose(grad, grads[:, k].mean(axis=0), rtol=1e-10,
                                       atol=1e-12 * np.abs(grads[:, k]).max())


def test_a_pose_data_entry_of_another_width_is_recomputed(small_sample, tmp_path, monkeypatch):
    """An entry under the pose data's key with another column count (the layout before the pose
    data were narrowed, say) is never read as Y: it is recomputed."""
    from codesign.infra.cache import cached_arrays
    model = ArmModel(technologies="gen2")
    ev = WorkspaceEvaluator(model, small_sample)
    monkeypatch.setenv("CODESIGN_CACHE", str(tmp_path))          # the planted entry in a cache of its own
    q = np.ascontiguousarray(small_sample.q)
    planted = cached_arrays("pose_data", ev._pose_data_key(q), lambda: {"Y": np.zeros((q.shape[0], ev.factored.n_y_full))},
                            large=True)
    assert planted["Y"].shape[1] != ev.n_y
    evaluator_module._LIVE_POSE_DATA.clear()     # as in a new process: the pose data comes from the cache
    again = WorkspaceEvaluator(model, small_sample)               # the library is found again by its record
    assert not np.shares_memory(again.Y, ev.Y)
    assert again.Y.shape == (q.shape[0], ev.n_y)
    assert np.array_equal(again.Y, ev.Y)


@pytest.mark.parametrize("reflected_mass", ["orientation_free", "orientation_held"])
def test_narrowed_programs_do_the_arithmetic_of_the_full_regressors(reflected_mass, small_sample, monkeypatch):
    """The per-pose mass program on the narrowed pose data against the same program on every
    regressor (each its own input, nothing substituted): within 1e-13 relative, values and
    gradients wrt c. Substituting the angular Jacobian's 1s instead changed mrm by 1.2e-12 under
    orientation_held (CasADi's simplifications reorder the arithmetic)."""
    import casadi as ca
    from codesign.model import factored
    from codesign.records.readings import DEFAULT_READINGS
    model = ArmModel(technologies="hd", readings=DEFAULT_READINGS.replace(reflected_mass=reflected_mass))
    q = small_sample.q[:300].T
    narrow = factored.FactoredModel(model)
    monkeypatch.setattr(factored, "_columns", lambda full: (list(range(len(full))), list(range(len(full)))))
    wide = factored.FactoredModel(model)
    assert narrow.n_y < 0.85 * wide.n_y == 0.85 * narrow.n_y_full
    c = np.asarray(narrow.f_coef(model.design(ratios=[40, 60, 80, 50, 70, 30], reach_scale=0.9)), dtype=float)
    out = {}
    for name, F in (("narrow", narrow), ("wide", wide)):
        Y = F.f_pose_data.map(q.shape[1])(q)
        out[name] = [np.asarray(x) for x in F.f_pose_mass_grad.map(q.shape[1])(Y, ca.repmat(c, 1, q.shape[1]))]
    for a, b in zip(out["narrow"], out["wide"]):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13 * np.abs(b).max())


def test_value_alone_is_the_objectives_value_and_skips_the_reverse_pass(small_sample, monkeypatch):
    """objective_value: objective()'s value bit for bit without the weighted reverse pass; the kept
    pass, coefficients and reduction are per design, metric and band (a changed one is
    recomputed), and the gradient at the kept design costs one reverse pass and no pose pass."""
    model = ArmModel(technologies="gen2", wrist_delocalised=True)
    ev = WorkspaceEvaluator(model, small_sample)
    calls = {"pass": 0, "wsum": 0}
    run, wsum = ev._run_uncached, ev._wsum
    monkeypatch.setattr(ev, "_run_uncached", lambda *a: (calls.__setitem__("pass", calls["pass"] + 1), run(*a))[1])
    monkeypatch.setattr(ev, "_wsum", lambda *a: (calls.__setitem__("wsum", calls["wsum"] + 1), wsum(*a))[1])
    p = model.design(ratios=[40, 60, 80, 50, 70, 30], reach_scale=0.9, wrist_position=0.4)
    v = ev.objective_value(p, "median_smooth", eps=0.05)
    assert calls == {"pass": 1, "wsum": 0}
    f, g = ev.objective(p, "median_smooth", eps=0.05)
    assert calls == {"pass": 1, "wsum": 1} and f == v
    q = p.copy()
    q[0] *= 1.01                                                   # another design: a new pass
    assert ev.objective_value(q, "median_smooth", eps=0.05) != v and calls["pass"] == 2
    # another band or metric at the same design: its own reduction of the kept pass
    assert ev.objective_value(q, "median_smooth", eps=0.02) != ev.objective_value(q, "mean", eps=0.05)
    fresh = WorkspaceEvaluator(model, small_sample)
    for metric, eps in (("median_smooth", 0.02), ("mean", 0.05), ("median_smooth", 0.05)):
        assert ev.objective_value(q, metric, eps) == fresh.objective(q, metric, eps)[0]
    np.testing.assert_array_equal(ev.objective(p, "median_smooth", eps=0.05)[1], g)


def test_ipopt_gets_values_without_gradients_at_rejected_points(small_sample, monkeypatch):
    """In a solve, the objective's reverse pass runs once per point where IPOPT asks for the
    gradient (an accepted iterate), not at every trial point of its line search; the start ends
    at the same point as with value and gradient computed together."""
    from pathlib import Path
    from codesign.problem.loader import load_problem
    from codesign.solve.nlp import DesignNLP
    problem = load_problem(Path(__file__).resolve().parent.parent / "problems" / "ur5e_per_joint_gen2.toml")
    opts = {"ipopt.print_level": 0, "ipopt.max_iter": 25, "ipopt.mu_strategy": "monotone"}
    nlp = DesignNLP(problem, sample=small_sample)
    nlp.build(None, options=opts)
    wsums = []
    wsum = nlp.ev._wsum
    monkeypatch.setattr(nlp.ev, "_wsum", lambda *a: (wsums.append(1), wsum(*a))[1])
    z0 = np.full(nlp.nx, 0.5)          # a start whose line search rejects some trial points
    st = nlp.solve_from(0, z0)
    parts = nlp.built.objective.cached
    values, gradients = parts.calls, parts.gradient_calls                # distinct points of each
    assert len(wsums) == gradients < values, (len(wsums), gradients, values)   # rejected points: no gradient
    together = DesignNLP(problem, sample=small_sample)
    together.metric_value_only = lambda x, metric=None, eps=None: together.metric_value(x, metric, eps)[0]
    together.build(None, options=opts)
    assert together.solve_from(0, z0).x == st.x
