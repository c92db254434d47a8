"""The exact Jacobian and Lagrangian Hessian of the TOPP NLP (codesign.path.topp), from its intervals'.

Every row of the solved NLP is a sum of interval terms: an interval's paired torque rows and its
increments inc = (sum tau_j^2 dt / T_j^2 (n), dt) depend on its two path speeds (c_k, c_k+1) alone; the
objective sums the dt; a block row R_b - sum_{k in b} inc_k is linear in R; the RMS rows are linear in
R. CasADi's generic route (nlpsol deriving the whole expanded graph) seeds it once per colour of the
whole Jacobian, and the block sums of about sqrt(K) consecutive points need that many colours: 5.4 s
for the shipped cycle's layout at 2N (6 segments of 100 intervals), most of the NLP's build. Here the
derivatives of one interval's terms in (c_k, c_k+1) are CasADi's own, of the same interval function,
mapped over the grid and placed (summed where two intervals share a point) into the NLP's sparse
Jacobian and Hessian: the same values, the NLP built in 2.3 s instead of 5.4 s at 2N and in 1.1 s
instead of 2.2 s at N (`python benchmarks/bench_path.py --topp-build`, docs/path.md).
tests/test_path_topp_rows.py checks them against CasADi's derivatives of the whole NLP.
"""
from __future__ import annotations

import casadi as ca
import numpy as np


def interval_derivatives(fi, n, inc_of):
    """The derivatives of one interval, from its row function fi (topp._interval_function):
    (c0, c1, y0, y1, D, ds, w_pair (2n), w_inc (n+1)) -> (d paired / d(c0, c1) (2n x 2),
    d inc / d(c0, c1) (n+1 x 2), the Hessian of w_pair . paired + w_inc . inc in (c0, c1) as
    (h00, h01, h11)). inc_of(sq, dt, D): the interval's increments (the NLP's own expression)."""
    c0, c1, ds = ca.SX.sym("c0"), ca.SX.sym("c1"), ca.SX.sym("ds")
    y0, y1 = ca.SX.sym("y0", fi.size1_in(2)), ca.SX.sym("y1", fi.size1_in(3))
    D = ca.SX.sym("D", fi.size1_in(4))
    w_pair, w_inc = ca.SX.sym("w_pair", 2 * n), ca.SX.sym("w_inc", n + 1)
    _, dt, sq, paired = fi(c0, c1, y0, y1, D, ds)
    inc = inc_of(sq, dt, D)
    cc = ca.vertcat(c0, c1)
    H = ca.hessian(ca.dot(w_pair, paired) + ca.dot(w_inc, inc), cc)[0]
    return ca.Function("topp_interval_derivatives", [c0, c1, y0, y1, D, ds, w_pair, w_inc],
                       [ca.jacobian(paired, cc), ca.jacobian(inc, cc), ca.vertcat(H[0, 0], H[0, 1], H[1, 1])])


def _placed(nrow, ncol, rows, cols, values):
    """The (nrow x ncol) SX matrix with values[i] (an SX column) at (rows[i], cols[i]), repeated
    positions summed."""
    rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
    key = cols * nrow + rows                       # CasADi's column-major order of the nonzeros
    unique, slot = np.unique(key, return_inverse=True)
    sp = ca.Sparsity.triplet(nrow, ncol, (unique % nrow).tolist(), (unique // nrow).tolist())
    # each entry to its nonzero: a 0/1 matrix (nnz x entries), so repeats add up in one sparse product
    gather = ca.DM(ca.Sparsity.triplet(len(unique), len(key), slot.tolist(), list(range(len(key)))), 1.0)
    return ca.SX(sp, ca.mtimes(gather, values))


def exact_derivatives(layout, fi, inc_of, c, R, P, J_rms):
    """(jac_g, hess_lag) Functions of the solved TOPP NLP, in nlpsol's signatures (its options of
    those names): jac_g (x, p) -> (g, dg/dx), hess_lag (x, p, lam_f, lam_g) -> the upper triangle of
    the Lagrangian's Hessian. layout: the NLP (its n, sizes, segment_slices, solved_rows, block starts
    and width); c, R, P: its SX symbols (x = (c, vec(R)); P = (the per-point values, column by column,
    then the design's)); J_rms: the RMS rows' Jacobian in the summed increments (n x n+1, SX in P)."""
    n, K = layout.n, layout.K
    rows = fi.size1_in(2)
    Y, D = ca.reshape(P[:rows * K], rows, K), P[rows * K:]
    starts, width = layout.block_starts, layout.block_width
    nb = len(starts)
    nx = K + (n + 1) * nb
    g = layout.solved_rows
    ng = g.shape[0]
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", ng)
    n_pair = 2 * n * sum(layout.sizes)
    lam_block = ca.reshape(lam_g[n_pair + n:], n + 1, nb)
    fd = interval_derivatives(fi, n, inc_of)
    jr, jc, jv = [], [], []          # the Jacobian's entries: rows, columns, values (SX pieces)
    hr, hc, hv = [], [], []          # the Hessian's (upper triangle)
    m0 = 0                           # intervals before this segment
    for N, sl in zip(layout.sizes, layout.segment_slices):
        k = np.arange(sl.start, sl.stop - 1)                    # each interval's first grid point
        block = k // width
        # an interval's increments enter the objective (dt) and its block's row R_b - sum inc
        w_inc = -lam_block[:, block.tolist()] + ca.vertcat(ca.DM.zeros(n, 1), lam_f)
        w_pair = ca.reshape(lam_g[2 * n * m0:2 * n * (m0 + N)], 2 * n, N)
        cs, Ys = c[sl.start:sl.stop], Y[:, sl.start:sl.stop]
        Jp, Ji, H = fd.map(N)(cs[:-1].T, cs[1:].T, Ys[:, :-1], Ys[:, 1:], ca.repmat(D, 1, N), 1.0 / N, w_pair, w_inc)
        # paired rows of interval m: 2n rows from 2n m, in (c_k, c_k+1); Jp is (2n, 2N), interval by interval
        rows_p = 2 * n * (m0 + np.arange(N))[:, None] + np.arange(2 * n)[None, :]      # (N, 2n)
        for e in (0, 1):
            jr.append(rows_p.ravel())
            jc.append(np.repeat(k + e, 2 * n))
            jv.append(ca.vec(Jp[:, e::2]))
        # block rows: - d inc / dc of every interval of the block, at (c_k, c_k+1)
        rows_b = n_pair + n + (n + 1) * block[:, None] + np.arange(n + 1)[None, :]    # (N, n+1)
        for e in (0, 1):
            jr.append(rows_b.ravel())
            jc.append(np.repeat(k + e, n + 1))
            jv.append(-ca.vec(Ji[:, e::2]))
        for (a, b), i in (((0, 0), 0), ((0, 1), 1), ((1, 1), 2)):
            hr.append(k + a)
            hc.append(k + b)
            hv.append(H[i, :].T)
        m0 += N
    # the RMS rows in R (J_rms in every block's sums) and the block rows' identity in R
    cols_R = K + np.arange((n + 1) * nb).reshape(nb, n + 1)
    jr.append(np.tile(np.repeat(n_pair + np.arange(n), n + 1), nb))
    jc.append(np.tile(cols_R, (1, n)).ravel())             # per block: row j of J_rms at its n+1 sums
    jv.append(ca.repmat(ca.vec(J_rms.T), nb, 1))
    jr.append(n_pair + n + np.arange((n + 1) * nb))
    jc.append(cols_R.ravel())
    jv.append(ca.DM.ones((n + 1) * nb, 1))
    J = _placed(ng, nx, np.concatenate(jr), np.concatenate(jc), ca.vertcat(*jv))
    Hm = _placed(nx, nx, np.concatenate(hr), np.concatenate(hc), ca.vertcat(*hv))
    x = ca.vertcat(c, ca.vec(R))
    jac_g = ca.Function("nlp_jac_g", [x, P], [g, J], ["x", "p"], ["g", "jac_g_x"])
    hess_lag = ca.Function("nlp_hess_l", [x, P, lam_f, lam_g], [Hm], ["x", "p", "lam_f", "lam_g"],
                           ["triu_hess_gamma_x_x"])
    return jac_g, hess_lag
