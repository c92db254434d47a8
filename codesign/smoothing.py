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

import numpy as np


def K(x):
    x = np.clip(x, -1.0, 1.0)
    return 0.5 + x * (15.0 - 10.0 * x * x + 3.0 * x ** 4) / 16.0


def dK(x):
    inside = np.abs(x) < 1.0
    return np.where(inside, 15.0 / 16.0 * (1.0 - x * x) ** 2, 0.0)


def smooth_median(m, eps):
    """(t, weights): surrogate median of positive values m and dt/dm_i (weights sum to t/..)."""
    m = np.asarray(m, dtype=float)
    if eps <= 0:
        raise ValueError(f"smoothing eps: expected > 0, got {eps}")
    z = np.log(m)
    n = z.size
    target = n / 2.0
    # Bracket: the band around the exact median contains the root.
    lo, hi = np.min(z) - eps, np.max(z) + eps
    tau = float(np.median(z))
    for _ in range(100):
        F = K((tau - z) / eps).sum() - target
        if abs(F) < 1e-10 * n:
            break
        if F > 0:
            hi = tau
        else:
            lo = tau
        dF = dK((tau - z) / eps).sum() / eps
        step = tau - F / dF if dF > 0 else 0.5 * (lo + hi)
        tau = step if lo < step < hi else 0.5 * (lo + hi)
    w = dK((tau - z) / eps)
    t = float(np.exp(tau))
    # d t / d m_i = t * d tau / d z_i * d z_i / d m_i = t * (w_i / sum w) / m_i
    grad = t * w / (w.sum() * m)
    return t, grad


def median_with_gradient(m):
    """Exact sample median and a subgradient (weights on the middle order statistic(s))."""
    m = np.asarray(m, dtype=float)
    n = m.size
    order = np.argpartition(m, [(n - 1) // 2, n // 2])
    grad = np.zeros(n)
    i, j = order[(n - 1) // 2], order[n // 2]
    grad[i] += 0.5
    grad[j] += 0.5
    return 0.5 * (m[i] + m[j]), grad
