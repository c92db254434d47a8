"""Small symbolic linear-algebra pieces that CasADi SX lacks, written once for SX and MX-free use.

All functions take and return casadi.SX (or DM) and are differentiable where the
underlying quantity is (eigenvalues: away from repeated eigenvalues).
"""
from __future__ import annotations

import casadi as ca


# delta of the smooth torque norms (N m): gravity shares of the speed limits, task torques
SMOOTH_N_M = 1e-6


def smooth_abs(x, delta=SMOOTH_N_M):
    """sqrt(x^2 + delta^2): |x| to within delta, differentiable at 0 (elementwise; SX or float)."""
    return ca.sqrt(x * x + delta * delta)


def spd_inverse_quadratic(A, B):
    """B A^-1 B^T for symmetric positive definite A (n x n) and B (m x n), via Cholesky."""
    R = ca.chol(A)                 # A = R^T R, R upper triangular
    n = A.shape[0]
    Bt = B.T
    # Forward substitution R^T Y = B^T, row by row.
    rows = []
    for i in range(n):
        acc = Bt[i, :]
        for k in range(i):
            acc = acc - R[k, i] * rows[k]
        rows.append(acc / R[i, i])
    Y = ca.vertcat(*rows)
    return Y.T @ Y


def inv3_sym(W):
    """Inverse of a symmetric 3x3 matrix by cofactors."""
    a, b, c = W[0, 0], W[0, 1], W[0, 2]
    d, e, f = W[1, 1], W[1, 2], W[2, 2]
    c00 = d * f - e * e
    c01 = c * e - b * f
    c02 = b * e - c * d
    c11 = a * f - c * c
    c12 = b * c - a * e
    c22 = a * d - b * b
    det = a * c00 + b * c01 + c * c02
    return ca.vertcat(ca.horzcat(c00, c01, c02), ca.horzcat(c01, c11, c12), ca.horzcat(c02, c12, c22)) / det


def _sym3_trig(M):
    """(q, p, phi) of the trigonometric eigenvalue formula: eigenvalues q + 2p cos(phi + 2 pi k/3)."""
    p1 = M[0, 1] ** 2 + M[0, 2] ** 2 + M[1, 2] ** 2
    q = (M[0, 0] + M[1, 1] + M[2, 2]) / 3
    p2 = (M[0, 0] - q) ** 2 + (M[1, 1] - q) ** 2 + (M[2, 2] - q) ** 2 + 2 * p1
    p = ca.sqrt(p2 / 6)
    # an isotropic M (p = 0) has all eigenvalues q; guard the division, the result is q
    B = (M - q * ca.SX.eye(3)) / ca.fmax(p, 1e-300 + 1e-15 * ca.fabs(q))
    r = ca.fmin(ca.fmax(ca.det(B) / 2, -1), 1)
    return q, p, ca.acos(r) / 3


def sym3_eig_max(M):
    """Largest eigenvalue of a symmetric 3x3 matrix, closed form (trigonometric).

    For the largest root all terms are non-negative (cos(phi) >= 1/2): no cancellation in
    the formula itself (the accuracy of M, e.g. an inverse, is the caller's). Close to a
    repeated largest eigenvalue the derivative degrades (acos near +-1).
    """
    q, p, phi = _sym3_trig(M)
    return q + 2 * p * ca.cos(phi)


def sym3_eigvals(M):
    """All three eigenvalues (descending) of a symmetric 3x3 matrix, closed form."""
    q, p, phi = _sym3_trig(M)
    l1 = q + 2 * p * ca.cos(phi)
    l3 = q + 2 * p * ca.cos(phi + 2 * ca.pi / 3)
    return l1, 3 * q - l1 - l3, l3


def sym3_extreme_eigs(M, floor=1e-9):
    """(largest, smallest) eigenvalue of a symmetric 3x3 matrix, closed form, kept differentiable
    everywhere: the spread p is floored smoothly, sqrt(p^2 + floor^2) (so a zero or isotropic M has
    a finite derivative; each eigenvalue moves by at most 2 floor, in M's unit), and the
    arccos argument is kept inside [-1 + 1e-14, 1 - 1e-14] (repeated eigenvalues: finite slope;
    the eigenvalues then move by up to about 1e-7 of the spread p)."""
    p1 = M[0, 1] ** 2 + M[0, 2] ** 2 + M[1, 2] ** 2
    q = (M[0, 0] + M[1, 1] + M[2, 2]) / 3
    p2 = (M[0, 0] - q) ** 2 + (M[1, 1] - q) ** 2 + (M[2, 2] - q) ** 2 + 2 * p1
    p = ca.sqrt(p2 / 6 + floor * floor)
    r = ca.fmin(ca.fmax(ca.det((M - q * ca.SX.eye(3)) / p) / 2, -1 + 1e-14), 1 - 1e-14)
    phi = ca.acos(r) / 3
    return q + 2 * p * ca.cos(phi), q + 2 * p * ca.cos(phi + 2 * ca.pi / 3)


def carlson_rf(x, y, z, iterations=6):
    """Carlson's symmetric elliptic integral R_F(x, y, z) for x, y, z > 0 (duplication).

    Each duplication shrinks the relative spread of the arguments four-fold, and the
    fifth-order series leaves an error of order spread^6: six steps bring a spread of 2
    (X in (-2, 1)) to below 1e-17."""
    for _ in range(iterations):
        sx, sy, sz = ca.sqrt(x), ca.sqrt(y), ca.sqrt(z)
        lam = sx * sy + sy * sz + sz * sx
        x, y, z = (x + lam) / 4, (y + lam) / 4, (z + lam) / 4
    mu = (x + y + z) / 3
    X, Y = 1 - x / mu, 1 - y / mu
    Z = -(X + Y)
    E2 = X * Y - Z * Z
    E3 = X * Y * Z
    return (1 - E2 / 10 + E3 / 14 + E2 * E2 / 24 - 3 * E2 * E3 / 44) / ca.sqrt(mu)


def mean_reflected_mass(Lam):
    """Direction-averaged reflected mass (kg) of a 3x3 Lambda_v: the mean over unit u of
    1/(u^T Lambda^-1 u) = sqrt(det Lambda) R_F(mu_1, mu_2, mu_3), mu the eigenvalues of Lambda."""
    m1, m2, m3 = sym3_eigvals(Lam)
    return ca.sqrt(m1 * m2 * m3) * carlson_rf(m1, m2, m3)


def principal_eigvec3(M, lam):
    """Unit eigenvector of a symmetric 3x3 M for its eigenvalue lam (sign arbitrary).

    The cross product of two rows of M - lam I is parallel to the eigenvector; the pair with
    the largest cross product is used, so the result stays accurate for any orientation."""
    B = M - lam * ca.SX.eye(3)
    r0, r1, r2 = B[0, :].T, B[1, :].T, B[2, :].T
    c01, c02, c12 = ca.cross(r0, r1), ca.cross(r0, r2), ca.cross(r1, r2)
    n01, n02, n12 = ca.sumsqr(c01), ca.sumsqr(c02), ca.sumsqr(c12)
    v = ca.if_else(n01 >= ca.fmax(n02, n12), c01, ca.if_else(n02 >= n12, c02, c12))
    nv = ca.norm_2(v)
    # isotropic M: every direction is an eigenvector; return e_x rather than 0/0
    return ca.if_else(nv > 0, v / ca.fmax(nv, 1e-300), ca.DM([1.0, 0.0, 0.0]))
