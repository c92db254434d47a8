import numpy as np
import pytest

from codesign.metric.smoothing import median_with_gradient, smooth_median


@pytest.mark.parametrize("n", [1001, 20000, 20001])
def test_surrogate_converges_to_median(n):
    rng = np.random.default_rng(n)
    m = np.exp(rng.normal(1.5, 0.4, size=n))
    med = np.median(m)
    errs = [abs(smooth_median(m, eps)[0] - med) / med for eps in (0.1, 0.03, 0.01, 0.003, 0.001, 1e-4, 1e-6)]
    assert errs[-1] < 1e-6 + (np.sort(m)[n // 2] - np.sort(m)[(n - 1) // 2]) / med
    # error shrinks (weakly) as the smoothing goes to zero, from a visible one
    assert errs[0] > 10 * errs[-1]
    assert all(b <= a + 1e-4 for a, b in zip(errs, errs[1:]))


def test_surrogate_gradient_matches_finite_differences():
    rng = np.random.default_rng(0)
    m = np.exp(rng.normal(size=5001))
    t, g = smooth_median(m, 0.05)
    assert g.sum() > 0 and np.count_nonzero(g) < m.size
    for i in np.flatnonzero(g)[:10]:
        h = 1e-7 * m[i]
        mp = m.copy()
        mp[i] += h
        mm = m.copy()
        mm[i] -= h
        fd = (smooth_median(mp, 0.05)[0] - smooth_median(mm, 0.05)[0]) / (2 * h)
        assert fd == pytest.approx(g[i], rel=1e-5)


def test_exact_median_gradient_weights_middle_values():
    m = np.array([5.0, 1.0, 3.0, 4.0])
    v, g = median_with_gradient(m)
    assert v == 3.5
    assert g.tolist() == [0.0, 0.0, 0.5, 0.5]


@pytest.mark.parametrize("n,share", [(32, 0.05), (32, 0.5), (200, 0.1), (7, 0.3)])
def test_smooth_quantile_brackets_the_count_and_has_exact_gradient(n, share):
    from codesign.metric.smoothing import K, smooth_quantile
    rng = np.random.default_rng(n)
    y = rng.normal(size=n) * np.exp(rng.normal(size=n))       # any sign, heavy tails
    h = 0.05
    t, g = smooth_quantile(y, share, h)
    # the defining equation, and the count bound the task rows rely on
    assert np.sum(K((t - y) / h)) == pytest.approx(share * n, abs=1e-9)
    assert np.count_nonzero(y < t - h) <= share * n <= np.count_nonzero(y < t + h)
    assert g.sum() == pytest.approx(1.0) and np.all(g >= 0)
    for i in np.flatnonzero(g):
        d = 1e-7
        yp, ym = y.copy(), y.copy()
        yp[i] += d
        ym[i] -= d
        fd = (smooth_quantile(yp, share, h)[0] - smooth_quantile(ym, share, h)[0]) / (2 * d)
        assert fd == pytest.approx(g[i], rel=1e-5, abs=1e-9)


def test_smooth_quantile_ignores_one_outlier():
    from codesign.metric.smoothing import smooth_quantile
    y = np.linspace(1.0, 2.0, 32)
    t0, _ = smooth_quantile(y, 0.05, 0.02)
    y[0] = -1e6                       # one pose far off (a near-singular pose's margin)
    t1, g = smooth_quantile(y, 0.05, 0.02)
    assert t1 == pytest.approx(t0, abs=0.05) and g[0] == 0.0


def test_the_medians_one_partition_is_numpys_median():
    """_median and median_with_gradient (one partition at n // 2 and the largest value below it)
    against numpy's median, odd and even sizes, with ties; the gradient on the middle order
    statistics only."""
    import numpy as np
    from codesign.metric.smoothing import _median
    rng = np.random.default_rng(1)
    for n in (1, 2, 3, 4, 5, 10, 11, 1000, 1001):
        for trial in range(12):
            m = rng.uniform(0.5, 5, n)
            if trial % 3 == 0:
                m = np.round(m, 1)                       # ties
            assert _median(np.log(m)) == np.median(np.log(m))
            v, g = median_with_gradient(m)
            srt = np.sort(m)
            assert v == np.median(m) and abs(g.sum() - 1) < 1e-15
            assert set(m[g > 0]) <= {srt[(n - 1) // 2], srt[n // 2]}
