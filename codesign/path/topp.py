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
  sum tau^2 dt + sum g^2 t_dwell - (T_j / OL_j)^2 T_cycle, through lifted running sums (a row
  touching every grid point would make the Jacobian's coloring cost a sweep per grid point).

Objective: the cycle time T = sum_k 2 ds / (c_k + c_{k+1}) + the dwells. In b the problem is
Verscheure's convex one except the RMS row; the speed variable c keeps the time's derivatives
finite at rest (c = 0) where sqrt(b) has none. The per-point and design quantities enter as the
NLP's parameters P (codesign.path.pointwise): the same NLP serves any design, the IPOPT
solution's parameter multipliers give dT/dP exactly (envelope theorem) and so, with dP/dp,
dT/dp for the co-design (codesign.path.cycle).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from types import SimpleNamespace

import casadi as ca
import numpy as np

from codesign.model.motor_envelope import torque_fraction
from codesign.path.pointwise import design_size, point_size

RMS_TIME_SCALE_S = 1.0     # s, scale of the RMS rows (sum tau^2 dt in units of T_j^2 x 1 s)
# re-solving near the last solution: keep its point and multipliers, start the barrier small
WARM_OPTIONS = {"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-7, "ipopt.warm_start_bound_push": 1e-9,
                "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.warm_start_slack_bound_push": 1e-9,
                "ipopt.warm_start_bound_frac": 1e-9, "ipopt.warm_start_slack_bound_frac": 1e-9}
FAMILIES = ("torque", "motor_speed", "safety")   # per-point constraint families, and "rms"
IPOPT_OPTIONS = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
                 "ipopt.acceptable_tol": 1e-8, "ipopt.max_iter": 3000}


@dataclass
class ToppSolution:
    c: np.ndarray                 # (K,) path speed s_dot at every grid point (1/s)
    time_s: float                 # cycle time (s), dwells included
    segment_times_s: np.ndarray   # traversal time of each segment (s), dwells excluded
    status: str                   # IPOPT's return status
    converged: bool
    lam_p: np.ndarray             # IPOPT's parameter multipliers (ToppNLP.sensitivity: dT/dP)
    lam_g: np.ndarray
    g: np.ndarray                 # the rows at the solution
    iterations: int
    seconds: float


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
    torque, sq = [], 0
    for c, y in ((c0, y0), (c1, y1)):
        tau = y[0:n] * a + y[n:2 * n] * c * c + y[2 * n:3 * n]
        lim = T * torque_fraction(joint_envelope, y[3 * n + 4:4 * n + 4] * c)
        for sign in (1, -1):
            torque.append((sign * tau - lim) / T_ref)
        sq = sq + tau * tau * dt / 2                   # trapezoid: half at each end
    return ca.Function("topp_interval", [c0, c1, y0, y1, D, ds], [ca.vertcat(*torque), dt, sq])


def _point_function(n):
    """Rows of one grid point: motor speed (n) and safety (1), from (c, y, D)."""
    c, y, D = ca.SX.sym("c"), ca.SX.sym("y", point_size(n)), ca.SX.sym("D", design_size(n))
    w_lim = D[2 * n:3 * n]
    speed = (y[3 * n + 4:4 * n + 4] * c - w_lim) / w_lim
    vp = y[3 * n + 2]
    safety = (y[3 * n] * c - vp) / ca.fmax(vp, 1e-6)
    return ca.Function("topp_point", [c, y, D], [speed, safety])


class ToppNLP:
    """The parametric time-optimal NLP of one path layout (segments, grid sizes, dwells)."""

    def __init__(self, n, sizes, dwells, options=None):
        """n joints; sizes: grid intervals N of each segment; dwells: s at rest after each segment."""
        self.n, self.sizes, self.dwells = n, list(sizes), np.asarray(dwells, dtype=float)
        K = sum(N + 1 for N in sizes)
        self.K = K
        rows, nd = point_size(n), design_size(n)
        fi, fp = _interval_function(n), _point_function(n)
        c = ca.SX.sym("c", K)
        # lifted running sums r[:, k] = (sum (tau_j/T_j)^2 dt (n), elapsed time) up to point k: the RMS
        # rows then touch a few variables each instead of every grid point (a dense row would make the
        # Jacobian's coloring, and so building the NLP, cost as many sweeps as there are grid points)
        r = ca.SX.sym("r", n + 1, K)
        P = ca.SX.sym("P", rows * K + nd)
        Y = ca.reshape(P[:rows * K], rows, K)
        D = P[rows * K:]
        Tc, T_ref = D[n:2 * n], ca.fmax(D[0:n], 1e-6)
        blocks = {f: [] for f in FAMILIES}
        self.index = {f: [] for f in FAMILIES}        # per row: (joint 0-based or -1, grid point k)
        incs, seg_times, self.segment_slices = [], [], []
        i0 = 0
        for si, N in enumerate(sizes):
            ks = np.arange(i0, i0 + N + 1)
            self.segment_slices.append(slice(i0, i0 + N + 1))
            cs = c[i0:i0 + N + 1]
            Ys = Y[:, i0:i0 + N + 1]
            tq, dt, sqs = fi.map(N)(cs[:-1].T, cs[1:].T, Ys[:, :-1], Ys[:, 1:], ca.repmat(D, 1, N), 1.0 / N)
            blocks["torque"].append(ca.vec(tq))       # per interval: start +, start -, end +, end - (n each)
            self.index["torque"] += [(j, int(ks[i] + e)) for i in range(N) for e in (0, 0, 1, 1) for j in range(n)]
            seg_times.append(ca.sum2(dt))
            incs.append(ca.vertcat(sqs / ca.repmat(T_ref ** 2, 1, N), dt))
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
        lift = ca.vec(r[:, 1:] - r[:, :-1] - inc[:, :-1])
        total = r[:, -1] + inc[:, -1]
        # sum (tau/T)^2 dt - (T_j/OL_j / T_j)^2 T_cycle <= 0: the RMS torque over the cycle within T_j/OL_j
        rms = (total[:n] - (Tc / T_ref) ** 2 * total[n]) / RMS_TIME_SCALE_S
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
        g = ca.vertcat(*parts)
        # one Function for both solvers (cold and warm): CasADi keeps its derivatives on it
        self._nlp = ca.Function("topp_nlp", [x, P], [T_cycle, g], ["x", "p"], ["f", "g"])
        self._opts = dict(IPOPT_OPTIONS)
        self._opts.update(options or {})
        self.solver = ca.nlpsol("topp", "ipopt", self._nlp, self._opts)
        self._warm_solver = None
        self.f_rows = ca.Function("rows", [x, P], [g])
        self.lbx, self.ubx = np.zeros(self.nx), np.full(self.nx, np.inf)
        self.lbx[K:] = -np.inf
        for sl in self.segment_slices:
            self.ubx[sl.start] = self.ubx[sl.stop - 1] = 0.0                # rest at both ends of every segment
        self.lbx[K:K + n + 1] = self.ubx[K:K + n + 1] = 0.0                 # the running sums start at 0
        self.lbg = np.full(self.ng, -np.inf)
        self.lbg[self.family_slices["lift"]] = 0.0
        self._warm = None

    def lifted(self, c, P):
        """x = (c, the running sums of c's profile): a consistent start point."""
        r = np.hstack([np.zeros((self.n + 1, 1)), np.array(self.f_lift(c, P))])
        return np.concatenate([c, r.ravel(order="F")])

    def parameters(self, Y, D):
        return np.concatenate([np.asarray(Y).ravel(order="F"), np.asarray(D).ravel()])

    def initial_guess(self, Y, D):
        """A slow profile below the speed-type bounds: 30 % of the smallest of the motor-speed and
        safety speeds at each point, tapered to rest at the segment ends."""
        n = self.n
        dqa, pn, vp = Y[3 * n + 4:], Y[3 * n], Y[3 * n + 2]
        w = D[2 * n:3 * n]
        with np.errstate(divide="ignore"):
            cap = np.minimum(np.min(w[:, None] / np.maximum(dqa, 1e-12), axis=0), vp / np.maximum(pn, 1e-12))
        c0 = np.zeros(self.K)
        for sl in self.segment_slices:
            s = np.linspace(0, 1, sl.stop - sl.start)
            c0[sl] = 0.3 * np.minimum(cap[sl], np.min(cap[sl])) * np.sqrt(np.maximum(np.sin(np.pi * s), 0.0))
        return np.maximum(c0, 0.0)

    def solve(self, Y, D, warm=True) -> ToppSolution:
        """The time-optimal profile at the per-point values Y and design limits D (pointwise).
        warm: start from the last converged solution and its multipliers (a nearby design: a few
        iterations), falling back to a cold start if that does not converge."""
        P = self.parameters(Y, D)
        t = time.perf_counter()
        sol, st = None, {}
        if warm and self._warm is not None:
            if self._warm_solver is None:
                self._warm_solver = ca.nlpsol("topp_warm", "ipopt", self._nlp, {**self._opts, **WARM_OPTIONS})
            x0, lam_x0, lam_g0 = self._warm
            sol = self._warm_solver(x0=x0, lam_x0=lam_x0, lam_g0=lam_g0, p=P, lbx=self.lbx, ubx=self.ubx,
                                    lbg=self.lbg, ubg=0.0)
            st = self._warm_solver.stats()
            iters = int(st.get("iter_count", 0))
        if sol is None or st.get("return_status") != "Solve_Succeeded":
            iters = int(st.get("iter_count", 0)) if sol is not None else 0
            x0 = self.lifted(self.initial_guess(Y, D), P)
            sol = self.solver(x0=x0, p=P, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=0.0)
            st = self.solver.stats()
            iters += int(st.get("iter_count", 0))
        dt = time.perf_counter() - t
        x = np.array(sol["x"]).ravel()
        c = np.maximum(x[:self.K], 0.0)
        status = st.get("return_status", "unknown")
        ok = status == "Solve_Succeeded"
        if ok:
            self._warm = (x.copy(), np.array(sol["lam_x"]).ravel(), np.array(sol["lam_g"]).ravel())
        T, seg = self.f_time(c, P)
        return ToppSolution(c, float(T), np.array(seg).ravel(), status, ok, np.array(sol["lam_p"]).ravel(),
                            np.array(sol["lam_g"]).ravel(), np.array(sol["g"]).ravel(),
                            iters, dt)

    def sensitivity(self, sol):
        """dT/dP at a solution, split as (dT/dY (rows, K), dT/dD (5n,)): minus IPOPT's parameter
        multipliers (CasADi's lam_p is the gradient of the Lagrangian with the opposite sign)."""
        rows = point_size(self.n)
        d = -np.asarray(sol.lam_p)
        return d[:self._Ysize].reshape(rows, self.K, order="F"), d[self._Ysize:]
