"""The time-optimal speed profile along a gridded path: transcription and IPOPT solve.

Transcription (docs/path.md; after Verscheure et al., IEEE TAC 2009, and the collocation of
TOPP-RA, Pham & Pham 2018). Each segment's parameter s in [0, 1] is cut into N intervals of
width ds = 1/N. The decision variables are the path speeds c_k = s_dot >= 0 at the grid points
(c = 0 at both ends of every segment: rest); b_k = c_k^2 and, on interval k, the constant
acceleration a_k = (b_{k+1} - b_k) / (2 ds) (b is linear in s on the interval). Rows, all <= 0:

* torque at both ends of every interval, with its a_k: +-tau - T_j f(w), f the motor's
  torque-speed envelope (codesign.model.motor_envelope: full torque to the base speed, then the
  voltage-limited line (w_0 - w) / (w_0 - w_base), joined by its soft minimum, never above the
  exact one), w = |q'_j| c the joint rate;
* motor speed at every point: |q'_j| c - w_j (the gearing's joint speed limit);
* safety at every point: |p'| c - v_perm, the tool-point speed within the permissible speed of
  the segment's region at the reflected mass in the direction of motion;
* continuous torque over the whole cycle, one row per joint: the RMS torque (trapezoid over
  each interval's end values, gravity during the dwells) within T_j / OL_j:
  sum tau^2 dt + sum g^2 t_dwell - (T_j / OL_j)^2 T_cycle.

What IPOPT solves is smaller than this row list, as the linear algebra of its iterations, not
the function evaluations, was the cost (a KKT system of 15k dimensions on 200 intervals): the
motor-speed and safety rows are linear in c, so they enter as upper bounds on c (at each point
the smallest of c <= -row(0) / (d row / dc), derived from the rows themselves); a joint's two
torque rows at an interval end, |tau| <= lim, are one row tau^2 <= lim^2 (the same set where
lim >= 0, which the joint speed bound keeps: it is at most the envelope's zero-torque speed);
the RMS rows sum over blocks of about sqrt(K) increments (a row over the whole grid fills MUMPS's
factor and costs a Jacobian sweep per grid point to build). `f_rows` still gives every row in the
family layout above, with lifted running sums r of the RMS sums (the `lift` rows, 0 at
`lifted`), for the per-point report; the multipliers are mapped back to those rows and the
bounds' are folded into dT/dP. The solver's Jacobian and Hessian are assembled from one interval's
derivatives (codesign.path.topp_derivatives): nlpsol's own, of the whole graph, took most of the
NLP's build.

Objective: the cycle time T = sum_k 2 ds / (c_k + c_{k+1}) + the dwells. In b the problem is
Verscheure's convex one except the RMS row; the speed variable c keeps the time's derivatives
finite at rest (c = 0) where sqrt(b) has none. The per-point and design quantities enter as the
NLP's parameters P (codesign.path.pointwise): the same NLP serves any design, the IPOPT
solution's parameter multipliers give dT/dP exactly (envelope theorem) and so, with dP/dp,
dT/dp for the co-design (codesign.path.cycle).
"""
from __future__ import annotations

import copy
import time
from dataclasses import dataclass
from types import SimpleNamespace

import casadi as ca
import numpy as np

from codesign.model.motor_envelope import torque_fraction
from codesign.path.pointwise import design_size, point_size
from codesign.path.topp_derivatives import exact_derivatives
import codesign.solve.ipopt as ipopt

RMS_TIME_SCALE_S = 1.0     # s, scale of the RMS rows (sum tau^2 dt in units of T_j^2 x 1 s)
# re-solving near the last solution: keep its point and multipliers, start the barrier small
WARM_OPTIONS = {"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-7, "ipopt.warm_start_bound_push": 1e-9,
                "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.warm_start_slack_bound_push": 1e-9,
                "ipopt.warm_start_bound_frac": 1e-9, "ipopt.warm_start_slack_bound_frac": 1e-9}
FAMILIES = ("torque", "motor_speed", "safety")   # per-point constraint families, and "rms"
# MUMPS without its matrix scaling: the rows are already relative (the same iterations and
# optimum, 15-25 % less time per factorisation on the test_path_topp_rows cases)
IPOPT_OPTIONS = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
                 "ipopt.acceptable_tol": 1e-8, "ipopt.max_iter": 3000, "ipopt.mumps_scaling": 0,
                 "ipopt.mumps_permuting_scaling": 0}


@dataclass
class ToppSolution:
    c: np.ndarray                 # (K,) path speed s_dot at every grid point (1/s)
    time_s: float                 # cycle time (s), dwells included
    segment_times_s: np.ndarray   # traversal time of each segment (s), dwells excluded
    status: str                   # IPOPT's return status
    converged: bool
    lam_p: np.ndarray             # parameter multipliers, the bounds' included (ToppNLP.sensitivity: dT/dP)
    lam_g: np.ndarray             # multipliers of the rows of f_rows (ToppNLP.family_slices layout)
    g: np.ndarray                 # the rows of f_rows at the solution (family_slices layout)
    iterations: int
    seconds: float
    state: tuple | None = None    # (x, lam_x, lam_g) of the solved NLP where converged: a warm start's point


def _interval_function(n):
    """Rows of one interval (torque within the motor envelope at both ends, 4n), its time dt and its
    share of sum tau^2 dt (n), from (c_k, c_k+1, y_k, y_k+1, D, ds)."""
    rows = point_size(n)
    c0, c1, ds = ca.SX.sym("c0"), ca.SX.sym("c1"), ca.SX.sym("ds")
    y0, y1, D = ca.SX.sym("y0", rows), ca.SX.sym("y1", rows), ca.SX.sym("D", design_size(n))
    T, w0, wb = D[0:n], D[3 * n:4 * n], D[4 * n:5 * n]
    T_ref = ca.fmax(T, 1e-6)
    a = (c1 * c1 - c0 * c0) / (2 * ds)
    dt = 2 * ds / (c0 + c1)
    # the motor envelope (codesign.model.motor_envelope, its soft minimum) in joint rates: the line
    # (w_0 - w) / (w_0 - w_base) is the same whether read in motor or in joint speeds
    joint_envelope = SimpleNamespace(max_speed=w0, base_speed=wb)
    torque, paired, sq = [], [], 0
    for c, y in ((c0, y0), (c1, y1)):
        tau = y[0:n] * a + y[n:2 * n] * c * c + y[2 * n:3 * n]
        lim = T * torque_fraction(joint_envelope, y[3 * n + 4:4 * n + 4] * c)
        for sign in (1, -1):
            torque.append((sign * tau - lim) / T_ref)
        # both signs in one row, |tau| <= lim as tau^2 <= lim^2: the same set wherever lim >= 0,
        # which the joint speed bound keeps (it is at most the envelope's zero-torque speed w_0)
        paired.append((tau * tau - lim * lim) / (T_ref * T_ref))
        sq = sq + tau * tau * dt / 2                   # trapezoid: half at each end
    return ca.Function("topp_interval", [c0, c1, y0, y1, D, ds],
                       [ca.vertcat(*torque), dt, sq, ca.vertcat(*paired)])


def _point_function(n):
    """Rows of one grid point: motor speed (n) and safety (1), from (c, y, D)."""
    c, y, D = ca.SX.sym("c"), ca.SX.sym("y", point_size(n)), ca.SX.sym("D", design_size(n))
    w_lim = D[2 * n:3 * n]
    speed = (y[3 * n + 4:4 * n + 4] * c - w_lim) / w_lim
    vp = y[3 * n + 2]
    safety = (y[3 * n] * c - vp) / ca.fmax(vp, 1e-6)
    return ca.Function("topp_point", [c, y, D], [speed, safety])


def _increments(n):
    """inc_of(sq, dt, D): the RMS sums' increments of intervals (columns), (sum tau_j^2 dt / T_j^2 (n), dt)."""
    def inc_of(sq, dt, D):
        T_ref = ca.fmax(D[0:n], 1e-6)
        return ca.vertcat(sq / ca.repmat(T_ref ** 2, 1, sq.shape[1]), dt)
    return inc_of


# The cold solver's Jacobian and Hessian assembled from the intervals' own (codesign.path.topp_derivatives),
# not derived by nlpsol from the whole graph: benchmarks/bench_path.py --topp-build turns it off to time both.
DERIVATIVES_FROM_INTERVALS = True
# nlpsol's options for given derivatives, and the names its solver keeps them under (get_function)
DERIVATIVES = {"jac_g": "nlp_jac_g", "hess_lag": "nlp_hess_l", "grad_f": "nlp_grad_f"}
SHARED_FUNCTIONS = ("nlp_grad",)   # nlpsol's own functions a warm solver takes from the cold one (its `cache`)
SHARED_LAYOUTS = 8          # ToppNLP.shared: built layouts kept per process
_SHARED = {}                # layout key -> its built ToppNLP


class ToppNLP:
    """The parametric time-optimal NLP of one path layout (segments, grid sizes, dwells)."""

    def __init__(self, n, sizes, dwells, options=None):
        """n joints; sizes: grid intervals N of each segment; dwells: s at rest after each segment."""
        self.n, self.sizes, self.dwells = n, list(sizes), np.asarray(dwells, dtype=float)
        K = sum(N + 1 for N in sizes)
        self.K = K
        rows, nd = point_size(n), design_size(n)
        fi, fp = _interval_function(n), _point_function(n)
        inc_of = _increments(n)
        c = ca.SX.sym("c", K)
        # lifted running sums r[:, k] = (sum (tau_j/T_j)^2 dt (n), elapsed time) up to point k: only for
        # the family layout of f_rows (the solved NLP sums over the grid directly)
        r = ca.SX.sym("r", n + 1, K)
        P = ca.SX.sym("P", rows * K + nd)
        Y = ca.reshape(P[:rows * K], rows, K)
        D = P[rows * K:]
        Tc, T_ref = D[n:2 * n], ca.fmax(D[0:n], 1e-6)
        blocks = {f: [] for f in FAMILIES}
        self.index = {f: [] for f in FAMILIES}        # per row: (joint 0-based or -1, grid point k)
        incs, seg_times, self.segment_slices, paired = [], [], [], []
        i0 = 0
        for si, N in enumerate(sizes):
            ks = np.arange(i0, i0 + N + 1)
            self.segment_slices.append(slice(i0, i0 + N + 1))
            cs = c[i0:i0 + N + 1]
            Ys = Y[:, i0:i0 + N + 1]
            tq, dt, sqs, pq = fi.map(N)(cs[:-1].T, cs[1:].T, Ys[:, :-1], Ys[:, 1:], ca.repmat(D, 1, N), 1.0 / N)
            blocks["torque"].append(ca.vec(tq))       # per interval: start +, start -, end +, end - (n each)
            paired.append(ca.vec(pq))                 # per interval: start, end (n each)
            self.index["torque"] += [(j, int(ks[i] + e)) for i in range(N) for e in (0, 0, 1, 1) for j in range(n)]
            seg_times.append(ca.sum2(dt))
            incs.append(inc_of(sqs, dt, D))
            # the dwell at rest after the segment: holding torque g at its end pose
            incs.append(ca.vertcat((Ys[2 * n:3 * n, N] / T_ref) ** 2, 1.0) * float(self.dwells[si]))
            sp, sf = fp.map(N + 1)(cs.T, Ys, ca.repmat(D, 1, N + 1))
            blocks["motor_speed"].append(ca.vec(sp))
            self.index["motor_speed"] += [(j, int(k)) for k in ks for j in range(n)]
            blocks["safety"].append(sf.T)
            self.index["safety"] += [(-1, int(k)) for k in ks]
            i0 += N + 1
        T_cycle = sum(seg_times) + float(self.dwells.sum())
        inc = ca.horzcat(*incs)                          # (n+1, K): K-1 steps, then the last dwell

        def rms_rows(total):
            # sum (tau/T)^2 dt - (T_j/OL_j / T_j)^2 T_cycle <= 0: the RMS torque over the cycle within T_j/OL_j
            return (total[:n] - (Tc / T_ref) ** 2 * total[n]) / RMS_TIME_SCALE_S

        lift = ca.vec(r[:, 1:] - r[:, :-1] - inc[:, :-1])
        rms = rms_rows(r[:, -1] + inc[:, -1])
        parts, self.family_slices, pos = [], {}, 0
        for f in FAMILIES:
            e = ca.vertcat(*blocks[f])
            parts.append(e)
            self.family_slices[f] = slice(pos, pos + e.shape[0])
            pos += e.shape[0]
        parts.append(rms)
        self.family_slices["rms"] = slice(pos, pos + n)
        self.index["rms"] = [(j, -1) for j in range(n)]
        pos += n
        parts.append(lift)
        self.family_slices["lift"] = slice(pos, pos + lift.shape[0])
        self.ng = pos + lift.shape[0]
        self.nP = rows * K + nd
        self._Ysize = rows * K
        x = ca.vertcat(c, ca.vec(r))
        self.nx = x.shape[0]
        self.f_time = ca.Function("topp_time", [c, P], [T_cycle, ca.vertcat(*seg_times)])
        self.f_lift = ca.Function("topp_lift", [c, P], [ca.cumsum(inc[:, :-1].T).T])
        self.f_rows = ca.Function("rows", [x, P], [ca.vertcat(*parts)])

        # The solved NLP: the paired torque rows, and the RMS rows over block sums R_b = the sum of the
        # increments of about sqrt(K) consecutive columns (equality rows R_b - sum = 0): few variables
        # and rows (the 1400 lifted sums of 200 intervals cost MUMPS more), yet no row over the whole
        # grid (one made the factor denser: 0.6 s a solve against 0.34 s, and slower to build).
        width = max(1, int(np.ceil(np.sqrt(K))))
        starts = list(range(0, K, width))
        self.block_starts, self.block_width = starts, width
        blocks_sum = ca.horzcat(*[ca.sum2(inc[:, b:min(b + width, K)]) for b in starts])
        R = ca.SX.sym("R", n + 1, len(starts))
        self.f_blocks = ca.Function("topp_blocks", [c, P], [blocks_sum])
        g = ca.vertcat(*paired, rms_rows(ca.sum2(R)), ca.vec(R - blocks_sum))
        self._n_block_rows = R.numel()
        self.solved_rows = g                  # the solver's g (paired torque rows, RMS rows, block rows)
        # the speed-type rows (linear in c, as index["motor_speed"] then index["safety"]) as upper
        # bounds on c: row = slope c + row(0) <= 0, so c <= -row(0) / slope where slope > 0
        speed_rows = ca.vertcat(parts[1], parts[2])
        pts = np.array([k for _, k in self.index["motor_speed"] + self.index["safety"]])
        self._speed_points = pts
        jac = ca.jacobian(speed_rows, c)                 # one nonzero per row, at its point
        slope = ca.mtimes(jac, ca.DM.ones(K))
        row0 = ca.substitute(speed_rows, c, ca.DM.zeros(K))
        cap = -row0 / slope                              # inf where the row does not depend on c
        self.f_caps = ca.Function("topp_caps", [P], [cap, slope])
        self.f_caps_jac = ca.Function("topp_caps_jac", [P], [ca.jacobian(cap, P)])
        t_sum = ca.SX.sym("total", n + 1)
        J_rms = ca.jacobian(rms_rows(t_sum), t_sum)          # in P alone: the rows are linear in the sums
        self.f_rms_total = ca.Function("topp_rms_total", [P], [J_rms])
        # one Function for both solvers (cold and warm): CasADi keeps its derivatives on it
        self._nlp = ca.Function("topp_nlp", [ca.vertcat(c, ca.vec(R)), P], [T_cycle, g], ["x", "p"], ["f", "g"])
        self._opts = dict(IPOPT_OPTIONS)
        self._opts.update(options or {})
        given = {}
        if DERIVATIVES_FROM_INTERVALS:     # the same values as nlpsol's own, built in a fraction of the time
            given = dict(zip(("jac_g", "hess_lag"), exact_derivatives(self, fi, inc_of, c, R, P, J_rms)))
        self.solver = ipopt.nlpsol("topp", self._nlp, {**self._opts, **given})
        self._shared = {"warm_solver": None}           # built on the first warm start, shared by copies
        self._rest = np.zeros(K, bool)
        for sl in self.segment_slices:
            self._rest[sl.start] = self._rest[sl.stop - 1] = True         # rest at both ends of every segment
        self.lbg = np.full(g.shape[0], -np.inf)
        self.ubg = np.zeros(g.shape[0])
        self.lbg[g.shape[0] - self._n_block_rows:] = 0.0                  # the block sums: equalities
        self._warm = None

    @classmethod
    def shared(cls, n, sizes, dwells, options=None) -> "ToppNLP":
        """A ToppNLP of this layout whose symbolic NLP and IPOPT solvers are built once per process
        (1.1 s for the shipped cycle's 6 segments of 50 intervals) and shared by every PathCycle of
        the layout, whatever its model or design (those are parameters P); each gets its own warm
        start. The last SHARED_LAYOUTS layouts are kept."""
        key = (int(n), tuple(int(N) for N in sizes), tuple(float(d) for d in dwells), repr(sorted((options or {}).items())))
        base = _SHARED.pop(key, None) or cls(n, sizes, dwells, options)
        _SHARED[key] = base                                   # most recently used last
        while len(_SHARED) > SHARED_LAYOUTS:
            _SHARED.pop(next(iter(_SHARED)))
        own = copy.copy(base)
        own._warm = None
        return own

    def lifted(self, c, P):
        """x = (c, the running sums of c's profile): a consistent start point."""
        r = np.hstack([np.zeros((self.n + 1, 1)), np.array(self.f_lift(c, P))])
        return np.concatenate([c, r.ravel(order="F")])

    def parameters(self, Y, D):
        return np.concatenate([np.asarray(Y).ravel(order="F"), np.asarray(D).ravel()])

    def initial_guess(self, Y, D, point_caps=None):
        """A slow profile below the speed-type bounds: 30 % of the smallest of the motor-speed and
        safety speeds at each point (the bounds of `bounds`), tapered to rest at the segment ends.
        point_caps: those smallest caps if already computed (_point_caps)."""
        cap = self._point_caps(self.parameters(Y, D))[0] if point_caps is None else point_caps
        c0 = np.zeros(self.K)
        for sl in self.segment_slices:
            s = np.linspace(0, 1, sl.stop - sl.start)
            c0[sl] = 0.3 * np.minimum(cap[sl], np.min(cap[sl])) * np.sqrt(np.maximum(np.sin(np.pi * s), 0.0))
        return np.maximum(c0, 0.0)

    def _point_caps(self, P):
        """(the smallest speed-type cap of c at each point (K,; inf where no row bounds it); each
        speed-type row's cap and slope, in index["motor_speed"] then index["safety"] order, 1/s and s)."""
        cap, slope = (np.array(v).ravel() for v in self.f_caps(P))
        point = np.full(self.K, np.inf)
        np.minimum.at(point, self._speed_points, cap)
        return point, cap, slope

    def _at_rest(self, point_caps):
        """The upper bounds of c: the points' caps, 0 at the segment ends."""
        ub = point_caps.copy()
        ub[self._rest] = 0.0
        return ub

    def bounds(self, P):
        """(upper bounds of c (K,) at parameters P, 0 at the segment ends; each speed-type row's cap
        and slope, in index["motor_speed"] then index["safety"] order, 1/s and s)."""
        point, cap, slope = self._point_caps(P)
        return self._at_rest(point), cap, slope

    def warm_solver(self):
        """The IPOPT solver of a warm start (WARM_OPTIONS), with the cold solver's derivatives, not new
        ones: nlpsol derives its own otherwise (2.9 s of CPU for the shipped cycle's layout against 0.02 s;
        `python benchmarks/bench_path.py --build`)."""
        derived = {opt: self.solver.get_function(name) for opt, name in DERIVATIVES.items()}
        # and its gradient of the Lagrangian in x and p (the parameter multipliers, dT/dP), which nlpsol
        # otherwise derives anew by a reverse pass over the whole graph (1.3 s against 0.3 s at 2N)
        shared = {"cache": {name: self.solver.get_function(name) for name in SHARED_FUNCTIONS}}
        return ipopt.nlpsol("topp_warm", self._nlp, {**self._opts, **WARM_OPTIONS, **derived, **shared})

    def refined_start(self, coarse: "ToppNLP", sol: ToppSolution, Y, D) -> tuple:
        """(x0, lam_x0, lam_g0) of this layout, whose every segment has twice the intervals of
        `coarse`'s, from coarse's converged solution `sol` (the grid-convergence check at 2N from the
        profile at N; solve's `start`). The coarse grid's points are every other point here; at a
        new midpoint b = c^2 is the mean of its neighbours' (b is linear on an interval) and a
        bound's multiplier the mean of theirs. The multipliers scale with the grid: a speed bound's
        with ds (the time's derivative in c_k), a torque row's with ds^2 (its derivative in c_k
        grows as 1/ds), so they are halved and quartered; each coarse interval's torque
        multipliers serve both of its halves. The RMS rows' are the same on any grid, and every
        block row's follows from them (_row_multipliers)."""
        n = self.n
        if n != coarse.n or self.sizes != [2 * N for N in coarse.sizes] or sol.state is None:
            raise ValueError("refined_start: needs a converged solution of a layout with half the intervals")
        _, lam_x, lam_g = sol.state
        n_pair = 2 * n * sum(coarse.sizes)
        pair = lam_g[:n_pair].reshape(-1, 2 * n)
        c, lam_c, lam_pair, m0 = [], [], [], 0
        for sl, N in zip(coarse.segment_slices, coarse.sizes):
            b, lc = sol.c[sl] ** 2, lam_x[sl]
            cf, lf = np.empty(2 * N + 1), np.empty(2 * N + 1)
            cf[0::2], cf[1::2] = np.sqrt(b), np.sqrt(0.5 * (b[:-1] + b[1:]))
            lf[0::2], lf[1::2] = lc, 0.5 * (lc[:-1] + lc[1:])
            c.append(cf)
            lam_c.append(0.5 * lf)
            lam_pair.append(0.25 * np.repeat(pair[m0:m0 + N], 2, axis=0))
            m0 += N
        c = np.concatenate(c)
        P = self.parameters(Y, D)
        x0 = np.r_[c, np.array(self.f_blocks(c, P)).ravel(order="F")]
        lam_rms = lam_g[n_pair:n_pair + n]
        mu = -(lam_rms @ np.array(self.f_rms_total(P)))
        lam_g0 = np.r_[np.concatenate(lam_pair).ravel(), lam_rms, np.tile(mu, len(self.block_starts))]
        return x0, np.r_[np.concatenate(lam_c), np.zeros(x0.size - c.size)], lam_g0

    def solve(self, Y, D, warm=True, start=None) -> ToppSolution:
        """The time-optimal profile at the per-point values Y and design limits D (pointwise).
        warm: start from the last converged solution and its multipliers (a nearby design: a few
        iterations), falling back to a cold start if that does not converge; start: (x, lam_x,
        lam_g) to start from instead (refined_start), with the same fallback."""
        n = self.n
        if np.any(D[2 * n:3 * n] > D[3 * n:4 * n] * (1 + 1e-9)):
            # the paired torque rows tau^2 <= lim^2 hold |tau| <= lim only where lim >= 0
            raise ValueError("path: a joint speed limit exceeds its motor envelope's zero-torque speed w_0")
        P = self.parameters(Y, D)
        t = time.perf_counter()
        point, cap, slope = self._point_caps(P)          # once: the bounds and the cold start's guess
        ub = self._at_rest(point)
        nR = self._n_block_rows
        lbx, ubx = np.r_[np.zeros(self.K), np.full(nR, -np.inf)], np.r_[ub, np.full(nR, np.inf)]
        sol, st = None, {}
        if start is not None or (warm and self._warm is not None):
            warm_solver = self._shared["warm_solver"]
            if warm_solver is None:
                warm_solver = self._shared["warm_solver"] = self.warm_solver()
            x0, lam_x0, lam_g0 = self._warm if start is None else start
            sol = warm_solver(x0=np.minimum(x0, ubx), lam_x0=lam_x0, lam_g0=lam_g0, p=P, lbx=lbx, ubx=ubx,
                              lbg=self.lbg, ubg=self.ubg)
            st = warm_solver.stats()
            iters = int(st.get("iter_count", 0))
        if sol is None or st.get("return_status") != "Solve_Succeeded":
            iters = int(st.get("iter_count", 0)) if sol is not None else 0
            c0 = np.minimum(self.initial_guess(Y, D, point), ub)
            x0 = np.r_[c0, np.array(self.f_blocks(c0, P)).ravel(order="F")]
            sol = self.solver(x0=x0, p=P, lbx=lbx, ubx=ubx, lbg=self.lbg, ubg=self.ubg)
            st = self.solver.stats()
            iters += int(st.get("iter_count", 0))
        dt = time.perf_counter() - t
        x = np.array(sol["x"]).ravel()
        lam_x, lam_g = np.array(sol["lam_x"]).ravel(), np.array(sol["lam_g"]).ravel()
        c = np.maximum(x[:self.K], 0.0)
        status = st.get("return_status", "unknown")
        ok = status == "Solve_Succeeded"
        if ok:
            self._warm = (x.copy(), lam_x, lam_g)
        T, seg = self.f_time(c, P)
        rows = np.array(self.f_rows(self.lifted(c, P), P)).ravel()
        lam_rows, lam_p = self._row_multipliers(P, rows, lam_x, lam_g, cap, slope, np.array(sol["lam_p"]).ravel())
        return ToppSolution(c, float(T), np.array(seg).ravel(), status, ok, lam_p, lam_rows, rows, iters, dt,
                            self._warm if ok else None)

    def _row_multipliers(self, P, rows, lam_x, lam_g, cap, slope, lam_p):
        """(multipliers of f_rows' rows, lam_p) of the lifted NLP from the solved one's: a bound
        c_k <= cap of a speed-type row with multiplier nu is that row with multiplier nu / slope
        (its row is slope (c - cap)), and it adds -nu dcap/dP to dT/dP (so +nu dcap/dP to lam_p,
        which has the opposite sign); each lift row carries its sum's share of the RMS rows'."""
        out = np.zeros(self.ng)
        sl_t, sl_r = self.family_slices["torque"], self.family_slices["rms"]
        n_pair = (sl_t.stop - sl_t.start) // 2
        # a paired row h = (tau^2 - lim^2) / T^2 with multiplier lam, at tau >= 0, is the + row
        # (tau - lim) / T times (tau + lim) / T = -(the - row): lam_+ = -lam row_-; at tau < 0 the
        # mirror image. Rows (per interval, n each): +, - at the start, +, - at the end.
        lam_pair = lam_g[:n_pair].reshape(-1, 2, self.n)
        rows_t = rows[sl_t].reshape(-1, 2, 2, self.n)
        plus = rows_t[:, :, 0] >= rows_t[:, :, 1]           # tau >= 0: the + row is the closer one
        lam_t = np.zeros_like(rows_t)
        lam_t[:, :, 0] = np.where(plus, -lam_pair * rows_t[:, :, 1], 0.0)
        lam_t[:, :, 1] = np.where(plus, 0.0, -lam_pair * rows_t[:, :, 0])
        out[sl_t] = lam_t.ravel()
        lam_rms = lam_g[n_pair:n_pair + self.n]
        out[sl_r] = lam_rms
        # the lift rows r_k+1 - r_k - inc_k = 0: stationarity in r gives every row of a sum the
        # multiplier -(d rms / d total)^T lam_rms
        J = np.array(self.f_rms_total(P))
        mu = -(lam_rms @ J)
        out[self.family_slices["lift"]] = np.tile(mu, self.K - 1)
        nu = np.where(self._rest, 0.0, np.maximum(lam_x[:self.K], 0.0))
        act = np.flatnonzero(nu > 0)
        if act.size:
            # the active row of each bounded point: the one of its rows with the smallest cap
            order = np.lexsort((cap, self._speed_points))
            pts = self._speed_points[order]
            first_of = order[np.r_[True, pts[1:] != pts[:-1]]]      # per point, in point order
            idx = first_of[np.searchsorted(np.unique(pts), act)]
            out[self.family_slices["motor_speed"].start + idx] = nu[act] / slope[idx]
            dcap = self.f_caps_jac(P).sparse().tocsr()[idx, :]
            lam_p = lam_p + dcap.T @ nu[act]
        return out, lam_p

    def sensitivity(self, sol):
        """dT/dP at a solution, split as (dT/dY (rows, K), dT/dD (5n,)): minus IPOPT's parameter
        multipliers (CasADi's lam_p is the gradient of the Lagrangian with the opposite sign), the
        bound multipliers of the speed-type rows folded in (solve)."""
        rows = point_size(self.n)
        d = -np.asarray(sol.lam_p)
        return d[:self._Ysize].reshape(rows, self.K, order="F"), d[self._Ysize:]
