"""The batched [task] rows: one callback for every task-pose row (the margins over the task poses and
their Jacobian in one mapped pass, the share rows' smooth quantiles all at once).

Baselines: the smooth quantile's defining equation and central finite differences (numpy here),
the per-row smooth_quantile, the margins recomputed pose by pose in numpy from the requirement's
separate per-pose functions (needs, envelope fraction, design torques and speed limits), and
central finite differences of the rows for their Jacobian.
"""
import casadi as ca
import numpy as np
import pytest

from codesign.metric.smoothing import K, smooth_quantile, smooth_quantile_rows
from codesign.solve import DesignNLP
from codesign.solve.task_constraints import SHARE_BANDWIDTH
from test_task import TASK, _load


def _rows_matrix(rng, R=12, n=32):
    Y = rng.normal(size=(R, n)) * np.exp(rng.normal(size=(R, n)))    # any sign, heavy tails
    Y[1] = np.r_[np.zeros(n // 2), np.ones(n // 2)]                 # two clusters far apart
    Y[2] = np.round(Y[2], 1)                                       # ties
    Y[3, 0] = -1e6                                                 # one far outlier
    return Y


@pytest.mark.parametrize("share,n", [(0.05, 32), (0.15, 32), (0.5, 32), (0.2, 10)])
def test_smooth_quantile_rows_solve_the_count_and_differentiate(share, n):
    """(0.2, 10): an integer count, where the root may be an interval: the same point as one row's."""
    rng = np.random.default_rng(7)
    Y, h = _rows_matrix(rng, n=n), 0.05
    t, G = smooth_quantile_rows(Y, share, h)
    for r in range(Y.shape[0]):
        # the defining equation where the band holds weight, and the count bound of the task rows
        if G[r].any() and np.any(np.abs(t[r] - Y[r]) < h):
            assert np.sum(K((t[r] - Y[r]) / h)) == pytest.approx(share * n, abs=1e-9)
        assert np.count_nonzero(Y[r] < t[r] - h) <= share * n <= np.count_nonzero(Y[r] <= t[r] + h)
        assert G[r].sum() == pytest.approx(1.0) and np.all(G[r] >= 0)
        a, g = smooth_quantile(Y[r], share, h)                       # the one-row search
        assert t[r] == pytest.approx(a, rel=1e-13, abs=1e-13) and np.allclose(G[r], g, rtol=1e-10, atol=1e-14)
    r = 0                                                            # a generic row: finite differences
    for i in np.flatnonzero(G[r]):
        d = 1e-7
        Yp, Ym = Y.copy(), Y.copy()
        Yp[r, i] += d
        Ym[r, i] -= d
        fd = (smooth_quantile_rows(Yp, share, h)[0][r] - smooth_quantile_rows(Ym, share, h)[0][r]) / (2 * d)
        assert fd == pytest.approx(G[r, i], rel=1e-5, abs=1e-9)


def test_the_rows_start_is_numpys_quantile_bit_for_bit():
    """The root search's start (np.quantile's linear method on the sorted rows) is np.quantile's."""
    from codesign.metric.smoothing import _linear_quantile
    rng = np.random.default_rng(4)
    for k in range(300):
        R, n = rng.integers(1, 12), rng.integers(1, 50)
        Y = rng.normal(size=(R, n)) * np.exp(3 * rng.normal(size=(R, n)))
        q = [0.15, 0.05, 0.5, 1 / 3, 0.85][k % 5] if k % 3 == 0 else rng.uniform(0.001, 0.999)
        assert np.array_equal(_linear_quantile(np.sort(Y, axis=1), q), np.quantile(Y, q, axis=1))


def test_smooth_quantile_rows_refuses_bad_input():
    from codesign.errors import InputError
    with pytest.raises(InputError, match="2-D"):
        smooth_quantile_rows(np.ones(4), 0.1, 0.02)
    with pytest.raises(InputError, match="finite"):
        smooth_quantile_rows(np.array([[1.0, np.nan]]), 0.1, 0.02)
    with pytest.raises(InputError, match="share"):
        smooth_quantile_rows(np.ones((2, 3)), 1.0, 0.02)


def _numpy_margins(tr, poses, p, p_init):
    """(kinds, n, K) normalised margins, pose by pose, from the requirement's separate functions."""
    T, w = (np.array(v).ravel() for v in tr.f_design(p))
    T_ref = np.maximum(np.array(tr.model.arm.rated_torques, dtype=float), 1.0)
    w_ref = np.array(tr.f_design(p_init)[1]).ravel()
    v = tr.task.speed_m_s
    S = tr.stacked(p, poses)                             # only for the pose_torque speed limits
    out = []
    for k, q in enumerate(poses):
        peak, cont, rate, peak_v, _ = (np.array(x).ravel() for x in tr.f(q, p))
        frac = np.array(tr.f_envelope(q, p)).ravel()
        w_k = S[tr._w_index][:, k] if tr.pose_limits else w
        out.append([(T - peak) / T_ref, (T / tr.OL - cont) / T_ref, (w_k - v * rate) / w_ref,
                    (T * frac - peak_v) / T_ref])
    return np.transpose(np.array(out), (1, 2, 0))


@pytest.mark.slow
@pytest.mark.parametrize("share,envelope", [(0.85, "no_load"), (1.0, "no_load"), (0.85, "pose_torque")])
def test_batched_rows_equal_pose_by_pose_quantiles_and_finite_differences(tmp_path, share, envelope):
    """The NLP's task rows (the one callback, MX in p) and their Jacobian (CasADi through the
    callback) against the margins recomputed pose by pose and a per-row smooth quantile of each
    requirement and joint, and against central finite differences. 0.85 of 10 poses: 1.5 poses
    below the quantile, not a whole number, where the count is flat around the root and the
    compiled and the numpy searches may stop at different points of it
    (tests/test_compiled_quantiles.py)."""
    import dataclasses
    text = TASK.replace("n_poses = 12", "n_poses = 10")
    prob = _load(tmp_path, text.replace("[task]", f"[task]\nshare = {share}"), "rows")
    prob = dataclasses.replace(prob, readings=prob.readings.replace(speed_envelope=envelope))
    nlp = DesignNLP(prob)
    tr, m, poses = nlp.task_requirement, nlp.model, nlp.task_poses
    p_init = nlp.p_of_x(nlp.x_init)
    p_sym = ca.MX.sym("p", m.n_design)
    rows, labels, _keep = tr.rows(p_sym, poses, p_init)    # the callbacks must outlive F
    F = ca.Function("rows", [p_sym], [rows, ca.jacobian(rows, p_sym)])
    p = np.asarray(p_init, dtype=float) * (1 + 0.03 * np.random.default_rng(3).normal(size=m.n_design))
    p[-1] = 0.4                                          # wrist position inside (0, 1)
    val, J = (np.array(x) for x in F(p))
    val = val.ravel()
    Mn = _numpy_margins(tr, poses, p, p_init)            # (4 kinds, n, K)
    n_task = len(labels) - 2 * m.n                       # the stretched poses' rows come last
    if share < 1:
        expect = np.array([smooth_quantile(Mn[i, j], 1 - share, SHARE_BANDWIDTH)[0] - SHARE_BANDWIDTH
                           for i in range(4) for j in range(m.n)])
        assert [lab[2] for lab in labels[:n_task]] == ["share"] * n_task
    else:
        expect = np.transpose(Mn, (2, 0, 1)).ravel()      # pose-major: pose, kind, joint
        assert labels[:n_task] == [(kind, j + 1, k) for k in range(len(poses)) for kind in tr.kinds
                                   for j in range(m.n)]
    assert n_task == expect.size
    assert np.allclose(val[:n_task], expect, rtol=1e-10, atol=1e-12)
    assert np.allclose(val, tr.row_values(p, poses, p_init), rtol=1e-12, atol=1e-14)
    for i in range(m.n_design):
        h = 1e-4 * max(1.0, abs(p[i]))       # the quantile's root search leaves ~1e-12 of noise: not smaller
        e = np.zeros_like(p)
        e[i] = h
        fd = (tr.row_values(p + e, poses, p_init) - tr.row_values(p - e, poses, p_init)) / (2 * h)
        assert np.allclose(J[:, i], fd, rtol=1e-4, atol=1e-7), m.design_names[i]


@pytest.mark.slow
def test_rows_are_one_callback_evaluated_once_per_design(tmp_path):
    """Every task-pose row comes from one callback, and IPOPT's value and Jacobian requests at one
    design cost one pass over the task poses."""
    prob = _load(tmp_path, TASK.replace("[task]", "[task]\nshare = 0.8"), "once")
    nlp = DesignNLP(prob)
    nlp.build(None, options={"ipopt.max_iter": 3, "ipopt.print_level": 0})
    cbs = nlp.transcription.callbacks          # the rows' callbacks: the task block's only
    assert len(cbs) == 1 and nlp.transcription.blocks[0].kind == "task"
    nlp.solve_from(0, np.full(nlp.nx, 0.5))
    cached = cbs[0].cached
    # distinct designs IPOPT evaluated: no more passes than objective evaluations (one per design)
    assert 1 <= cached.calls <= nlp.objective_evaluations + 1
