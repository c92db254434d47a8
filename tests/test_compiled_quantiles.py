"""The compiled smooth quantiles of the task rows (codesign.metric.compiled_quantiles, codegen/c/quantile.c).

Baselines: the numpy search it ports (smoothing.smooth_quantile_rows), the one-row smooth_quantile,
the defining equation sum_k K((t - y_k) / h) = share n, the count bound, and central finite
differences of the compiled t for its gradient.
"""
import numpy as np
import pytest

from codesign.codegen import build
from codesign.metric import compiled_quantiles as cq
from codesign.metric.smoothing import K, smooth_quantile, smooth_quantile_rows

pytestmark = pytest.mark.skipif(not cq.available(), reason="needs a C compiler")


def _rows(rng, R, n):
    Y = rng.normal(size=(R, n)) * np.exp(rng.normal(size=(R, n)))     # any sign, heavy tails
    if R > 3 and n > 3:
        Y[1] = np.r_[np.zeros(n // 2), np.ones(n - n // 2)]            # two clusters far apart
        Y[2] = np.round(Y[2], 1)                                      # ties
        Y[3, 0] = -1e9                                                # a near-singular pose's margin
    return Y


@pytest.mark.parametrize("share,n", [(0.15, 32), (0.05, 32), (0.5, 33), (0.2, 10), (0.15, 1), (0.3, 3)])
def test_the_compiled_search_is_the_numpy_search(share, n):
    """Where share n is not an integer, the count crosses it with a slope and both searches find the
    same root to their tolerance. (0.2, 10): an integer count, where the count is flat over a
    stretch around the root (K' vanishes at the band's ends, or the root is an interval): there any
    point of it solves the equation, and the two searches, whose sums differ in the last bits,
    may stop at different points of it; both must solve it."""
    rng = np.random.default_rng(11)
    integer = float(share * n).is_integer()
    for trial in range(20):
        Y, h = _rows(rng, 9, n), [0.02, 0.05, 0.5][trial % 3]
        t, G = cq.smooth_quantile_rows(Y, share, h, compiled=True)
        t_np, G_np = smooth_quantile_rows(Y, share, h)
        if not integer:
            assert np.allclose(t, t_np, rtol=1e-13, atol=1e-13)
            assert np.allclose(G, G_np, rtol=1e-10, atol=1e-13)
        else:
            assert np.all(np.abs(t - t_np) < 2 * h)
        for r in range(Y.shape[0]):
            if not integer:
                assert t[r] == pytest.approx(smooth_quantile(Y[r], share, h)[0], rel=1e-13, abs=1e-13)
            if G[r].any() and np.any(np.abs(t[r] - Y[r]) < h):          # the defining equation
                assert np.sum(K((t[r] - Y[r]) / h)) == pytest.approx(share * n, abs=1e-9)
            assert np.count_nonzero(Y[r] < t[r] - h) <= share * n <= np.count_nonzero(Y[r] <= t[r] + h)
            assert G[r].sum() == pytest.approx(1.0) and np.all(G[r] >= 0)


def test_the_compiled_gradient_is_the_derivative_of_the_compiled_root():
    rng = np.random.default_rng(5)
    Y, h, share = _rows(rng, 6, 32), 0.05, 0.15
    t, G = cq.smooth_quantile_rows(Y, share, h, compiled=True)
    r = 0
    for i in np.flatnonzero(G[r]):
        d = 1e-7
        Yp, Ym = Y.copy(), Y.copy()
        Yp[r, i] += d
        Ym[r, i] -= d
        fd = (cq.smooth_quantile_rows(Yp, share, h)[0][r] - cq.smooth_quantile_rows(Ym, share, h)[0][r]) / (2 * d)
        assert fd == pytest.approx(G[r, i], rel=1e-5, abs=1e-9)


def test_the_compiled_search_refuses_what_the_reference_refuses():
    for bad in (np.ones(4), np.ones((2, 0)), np.array([[1.0, np.nan]])):
        with pytest.raises(Exception) as exc:
            cq.smooth_quantile_rows(bad, 0.1, 0.02, compiled=True)
        assert "smooth quantile" in str(exc.value)
    with pytest.raises(Exception, match="share"):
        cq.smooth_quantile_rows(np.ones((2, 3)), 1.0, 0.02, compiled=True)
    with pytest.raises(Exception, match="bandwidth"):
        cq.smooth_quantile_rows(np.ones((2, 3)), 0.5, 0.0, compiled=True)


def test_without_a_compiler_the_numpy_reference_runs(monkeypatch):
    """No compiler on PATH: the numpy search, bit for bit, and compiled=True refuses."""
    monkeypatch.setattr(cq, "_LIB", {})
    monkeypatch.setenv("CC", "codesign-no-such-compiler")
    assert not cq.available()
    Y = _rows(np.random.default_rng(2), 5, 32)
    t, G = cq.smooth_quantile_rows(Y, 0.15, 0.02)
    t_np, G_np = smooth_quantile_rows(Y, 0.15, 0.02)
    assert np.array_equal(t, t_np) and np.array_equal(G, G_np)
    with pytest.raises(build.CompilerError):
        cq.smooth_quantile_rows(Y, 0.15, 0.02, compiled=True)
