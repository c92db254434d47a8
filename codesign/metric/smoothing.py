"""Smooth surrogate of the sample median with exact derivatives.

The surrogate t_eps of values m_i > 0 is exp(tau), where tau solves

    sum_i K((tau - log m_i) / eps) = n / 2,

K being the C^2 quintic smoothstep CDF on [-1, 1]. Working in log m makes eps a
relative bandwidth (eps = 0.02: a +-2% band). As eps -> 0, t_eps -> the median (for
even n, a value between the two middle order statistics). By the implicit function
theorem, d tau / d m_i = w_i / (m_i sum_j w_j) with w_i = K'((tau - log m_i)/eps):
only the poses inside the band carry gradient.
"""
from __future__ import annotations

import bisect
import math

import numpy as np

from codesign.errors import InputError


def K(x):
    x = np.clip(x, -1.0, 1.0)
    return 0.5 + x * (15.0 - 10.0 * x * x + 3.0 * x ** 4) / 16.0


def dK(x):
    inside = np.abs(x) < 1.0
    return np.where(inside, 15.0 / 16.0 * (1.0 - x * x) ** 2, 0.0)


def _newton_in_bracket(count, lo, hi, t, tol):
    """The root of a monotone count in (lo, hi) by Newton steps kept inside a shrinking bracket
    (bisection where Newton would leave it). count(t) -> (count - target at t, a function giving
    its slope there, called only when a step needs it); tol: on |count - target|."""
    for _ in range(200):
        f, slope = count(t)
        if abs(f) < tol:
            break
        if f > 0:
            hi = t
        else:
            lo = t
        d = slope()
        step = t - f / d if d > 0 else 0.5 * (lo + hi)
        t = step if lo < step < hi else 0.5 * (lo + hi)
        if hi - lo < 1e-15 * max(1.0, abs(t)):
            break
    return t


def kernel_count_root(x, h, target, lo, hi, t, tol):
    """The t in (lo, hi) where the smooth count sum_i K((t - x_i) / h) equals target, by Newton
    steps kept inside a shrinking bracket (bisection where Newton would leave it); the count
    is monotone in t, with count(lo) < target < count(hi). tol: on |count - target|."""
    def count(t):
        u = (t - x) / h
        return K(u).sum() - target, lambda: dK(u).sum() / h
    return _newton_in_bracket(count, lo, hi, t, tol)


def _sorted_count_root(x, h, target, lo, hi, t, tol):
    """kernel_count_root's root for the smooth median: the same Newton steps in a bracket, each
    evaluating the kernel on the values inside its support only (K is 0 below it and 1 above; the
    band of a smooth median holds a few times more values than that support), with K's powers as
    products (numpy's power is a pow() call per value). With _median, a smooth median of 115,232
    values (eps 0.02) takes 2.0 to 2.4 ms against 4.1 to 4.6 ms, the same value (AMD EPYC, load 1.3).
    The quantile rows keep kernel_count_root, whose steps their compiled twin repeats (where the
    count is flat at the target, both land on one point of the interval)."""
    x = np.sort(np.asarray(x, dtype=float))

    def count(t):
        # support of K((t - x)/h): t - h < x < t + h, a slice of the sorted values
        a, b = np.searchsorted(x, t - h, side="right"), np.searchsorted(x, t + h, side="left")
        u = (t - x[a:b]) / h
        u2 = u * u
        f = a + float(np.sum(0.5 + u * (15.0 - 10.0 * u2 + 3.0 * u2 * u2) / 16.0)) - target
        return f, lambda: float(np.sum(15.0 / 16.0 * (1.0 - u2) * (1.0 - u2))) / h
    return _newton_in_bracket(count, lo, hi, t, tol)


def smooth_median(m, eps):
    """(t, dt/dm): surrogate median of positive values m (kg) and its gradient (per value)."""
    m = np.asarray(m, dtype=float)
    if not eps > 0:
        raise InputError(f"smoothing eps: expected > 0, got {eps}")
    bad = ~(np.isfinite(m) & (m > 0))
    if bad.any():
        raise InputError(f"smooth median: expected finite values > 0, got {int(bad.sum())} others "
                         f"(first at index {int(np.flatnonzero(bad)[0])})")
    z = np.log(m)
    n = z.size
    # Since 1[z < tau - eps] <= K((tau - z)/eps) <= 1[z < tau + eps], the root lies within
    # eps of the exact median, so only values within 2 eps of it need the kernel.
    z_med = _median(z)
    band = np.flatnonzero(np.abs(z - z_med) < 2 * eps)
    zb = z[band]
    below = np.count_nonzero(z <= z_med - 2 * eps)
    target = n / 2.0 - below
    tau = _sorted_count_root(zb, eps, target, z_med - eps, z_med + eps, z_med, 1e-12 * n)
    w = dK((tau - zb) / eps)
    if not w.sum() > 0:
        # eps below the gap between the middle order statistics: the surrogate is the median.
        return median_with_gradient(m)
    grad = np.zeros(n)
    t = float(np.exp(tau))
    # dt/dm_i = t * (w_i / sum w) / m_i  (implicit function theorem, z = log m)
    grad[band] = t * w / (w.sum() * m[band])
    return t, grad


def _median(z) -> float:
    """np.median(z) of finite values (the same number): one partition at n // 2 and the largest
    value below it (numpy's partition at two places at once took 7 times longer, 0.8 ms at
    115,232 values against 0.12 ms)."""
    n = z.size
    p = np.partition(z, n // 2)
    if n % 2:
        return float(p[n // 2])
    return float(0.5 * (p[:n // 2].max() + p[n // 2]))


def median_with_gradient(m):
    """Exact sample median and a subgradient (weights on the middle order statistic(s))."""
    m = np.asarray(m, dtype=float)
    n = m.size
    order = np.argpartition(m, n // 2)
    grad = np.zeros(n)
    j = order[n // 2]
    # the middle order statistics: (n - 1) // 2 is n // 2 for odd n, else the largest value below it
    i = j if n % 2 else order[:n // 2][np.argmax(m[order[:n // 2]])]
    grad[i] += 0.5
    grad[j] += 0.5
    return 0.5 * (m[i] + m[j]), grad


def _check_quantile_inputs(values, share, h):
    """The smooth quantile's inputs: a bandwidth h > 0, a share in (0, 1), finite values."""
    if not h > 0:
        raise InputError(f"smooth quantile bandwidth: expected > 0, got {h}")
    if not 0 < share < 1:
        raise InputError(f"smooth quantile share: expected in (0, 1), got {share}")
    if not np.all(np.isfinite(values)):
        raise InputError("smooth quantile: expected finite values")


def quantile_rows_input(Y, share, h) -> np.ndarray:
    """The rows of smooth_quantile_rows (and of its compiled twin) after checks: a 2-D float array
    of finite values with at least one column, a share in (0, 1), a bandwidth h > 0."""
    Y = np.asarray(Y, dtype=float)
    if Y.ndim != 2 or Y.shape[1] < 1:
        raise InputError(f"smooth quantile rows: expected a 2-D array with at least one column, got shape {Y.shape}")
    _check_quantile_inputs(Y, share, h)
    return Y


def smooth_quantile(y, share, h):
    """(t, dt/dy): smooth lower `share`-quantile of real values y, absolute bandwidth h (y's unit).

    t solves sum_i K((t - y_i) / h) = share * n, with K the quintic smoothstep CDF above:
    a smooth count of the values below t. Since 1[y_i < t - h] <= K((t - y_i)/h) <= 1[y_i < t + h],
    t lies within h of the exact share-quantile (the value with share * n of the y_i below
    it). By the implicit function theorem dt/dy_i = w_i / sum_j w_j, w_i = K'((t - y_i)/h),
    a weighted average of the values inside the band. When share * n is not an integer,
    some value is strictly inside the band, so the weights never all vanish; at an integer
    the root may be an interval (values h apart on both sides), and t is then its middle
    with the gradient shared by the values at its two ends. Bound used by the task rows:
    at most share * n of the y_i lie below t - h.
    """
    y = np.asarray(y, dtype=float).ravel()
    _check_quantile_inputs(y, share, h)
    n = y.size
    target = share * n
    lo, hi = float(y.min()) - h, float(y.max()) + h       # count(lo) - target < 0 < count(hi) - target
    t = float(np.quantile(y, share))
    t = kernel_count_root(y, h, target, lo, hi, t if lo < t < hi else 0.5 * (lo + hi), 1e-13 * n)
    w = dK((t - y) / h)
    grad = np.zeros(n)
    if w.sum() > 0:
        grad = w / w.sum()
        return t, grad
    # root interval [a, b] (no value inside the band): its middle, the gradient on its ends
    below = y[y <= t - h]
    above = y[y >= t + h]
    a, b = below.max() + h, above.min() - h
    grad[np.flatnonzero(y == below.max())[0]] += 0.5
    grad[np.flatnonzero(y == above.min())[0]] += 0.5
    return 0.5 * (a + b), grad


def flat_steps(ys, t, lo, hi, h, target, tol):
    """smooth_quantile_rows' steps on one row while no value lies within h of the point t: there
    every K((t - y) / h) is exactly 0 or 1 (|u| >= 1), the count an integer, dK zero, and the step
    the bracket's midpoint, so the same steps are computed exactly with Python floats and a binary
    search in the sorted row ys (a list), instead of one array pass each (near-singular task
    poses put margins of -1e9 in a row: some 30 midpoint steps before the band is reached).
    Returns (t, lo, hi, steps taken, done: converged or out of steps)."""
    for k in range(200):
        below = bisect.bisect_left(ys, t - 2.0 * h)          # u > 2: K = 1
        for yv in ys[below:bisect.bisect_right(ys, t + 2.0 * h)]:
            u = (t - yv) / h
            if -1.0 < u < 1.0:
                return t, lo, hi, k, False                     # a value in the band: the array steps
            below += u >= 1.0
        f = below - target
        if abs(f) < tol:
            return t, lo, hi, k, True
        if f > 0:
            hi = t
        else:
            lo = t
        t = 0.5 * (lo + hi)
        if hi - lo < 1e-15 * max(1.0, abs(t)):
            return t, lo, hi, k + 1, True
    return t, lo, hi, 200, True


def _linear_quantile(S, share):
    """np.quantile(Y, share, axis=1) from the rows S of Y already sorted, bit for bit: numpy's
    'linear' method (virtual index (n - 1) share, its interpolation from the nearer end), from the
    sort that flat_steps needs anyway, without np.quantile's own partition and general machinery."""
    n = S.shape[1]
    vi = (n - 1) * share
    if vi >= n - 1:
        return S[:, -1].copy()
    j = math.floor(vi)
    g = vi - j
    a, b = S[:, j], S[:, j + 1]
    diff = b - a
    return b - diff * (1 - g) if g >= 0.5 else a + diff * g


def smooth_quantile_rows(Y, share, h):
    """(t (R,), dt/dY (R, K)): smooth_quantile of each row of Y (R x K) at once, the same root
    search (Newton steps in a shrinking bracket) vectorised over the rows: the task rows of an
    NLP need R of these per design, and one pass of array operations costs what one row did.
    A row whose root is an interval (no weight inside the band) takes smooth_quantile's path."""
    Y = quantile_rows_input(Y, share, h)
    n = Y.shape[1]
    target, tol = share * n, 1e-13 * n
    # the bracket and the start of smooth_quantile, so that each row takes its very steps: where
    # target is an integer the count may be flat over an interval, and another search would stop
    # at another point of it
    S = np.sort(Y, axis=1)
    lo, hi = S[:, 0] - h, S[:, -1] + h
    t = _linear_quantile(S, share)
    t = np.where((lo < t) & (t < hi), t, 0.5 * (lo + hi))
    # first each row's steps while no value lies within h of its point (flat_steps: exact, in scalar
    # arithmetic), then the rows still searching together, kept compact (idx: their rows in Y, left:
    # their iterations left of 200), so that an iteration costs a fixed number of array operations
    lo, hi = lo.copy(), hi.copy()
    left = np.full(len(t), 200)
    for r, ys in enumerate(S.tolist()):
        t[r], lo[r], hi[r], used, done = flat_steps(ys, float(t[r]), float(lo[r]), float(hi[r]), h, target, tol)
        left[r] = 0 if done else 200 - used
    idx = np.flatnonzero(left > 0)
    y, tl, lo_l, hi_l, left = Y[idx], t[idx], lo[idx], hi[idx], left[idx]
    while idx.size:
        x = np.minimum(np.maximum((tl[:, None] - y) / h, -1.0), 1.0)     # K's clip, bit for bit
        f = (0.5 + x * (15.0 - 10.0 * x * x + 3.0 * x ** 4) / 16.0).sum(axis=1) - target
        done = np.abs(f) < tol
        if done.any():
            t[idx[done]] = tl[done]
            go = ~done
            idx, y, x, f, tl, lo_l, hi_l, left = idx[go], y[go], x[go], f[go], tl[go], lo_l[go], hi_l[go], left[go]
            if not idx.size:
                break
        up = f > 0
        hi_l = np.where(up, tl, hi_l)
        lo_l = np.where(up, lo_l, tl)
        d = (15.0 / 16.0 * (1.0 - x * x) ** 2).sum(axis=1) / h         # dK: 0 where |u| >= 1 (x = +-1)
        mid = 0.5 * (lo_l + hi_l)
        pos = d > 0
        step = np.where(pos, tl - f / np.where(pos, d, 1.0), mid)
        tl = np.where((lo_l < step) & (step < hi_l), step, mid)
        t[idx] = tl
        left = left - 1
        stop = (hi_l - lo_l < 1e-15 * np.maximum(1.0, np.abs(tl))) | (left <= 0)
        if stop.any():
            go = ~stop
            idx, y, tl, lo_l, hi_l, left = idx[go], y[go], tl[go], lo_l[go], hi_l[go], left[go]
    W = dK((t[:, None] - Y) / h)
    s = W.sum(axis=1)
    G = np.divide(W, s[:, None], out=np.zeros_like(W), where=s[:, None] > 0)
    for r in np.flatnonzero(~(s > 0)):          # rare: values h apart on both sides of the root
        t[r], G[r] = smooth_quantile(Y[r], share, h)
    return t, G
