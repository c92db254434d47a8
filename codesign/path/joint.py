"""The speed profile and the design in one NLP: the cycle co-design without a nested TOPP.

Nesting the time-optimal profile (codesign.path.topp) inside the design NLP makes the cycle time
a value function of the design with kinks wherever a grid point's limiting constraint switches;
IPOPT then stalls on them. Here the profile's variables sit beside the design's, so every row
is a smooth function of (design, profile) and IPOPT sees the true KKT system.

Transcription (Verscheure et al., IEEE TAC 2009, the convex form at a fixed design). On each
segment, N intervals of width ds = 1/N; the variables are b_k = s_dot^2 (1/s^2) at the grid points
(b = 0 at both ends of every segment: rest), stored scaled as b_k / b_ref of their segment; on
interval k the acceleration a_k = (b_{k+1} - b_k) / (2 ds) is constant. Rows, all <= 0:

* torque at both ends of every interval: +-tau - T_j f(w), tau = m a + c b + g, f the motor's
  torque-speed envelope (codesign.model.motor_envelope) at the joint rate w = |q'_j| sqrt(b);
* motor speed at every point: (|q'_j|^2 b - w_j^2) / w_j^2 (linear in b);
* safety at every point: (|p'|^2 b - v_perm^2) / v_perm^2, v_perm the ISO/TS 15066 permissible
  speed of the segment's region at the reflected mass in the direction of motion;
* the RMS torque over the cycle within T_j / OL_j, through lifted running sums as in topp.py's f_rows.

The per-point values (m, c, g, |p'|, m_u, v_perm, |q'|) are the symbolic model's own functions
(codesign.path.pointwise.PathFunctions, the design's actuator inertias included), mapped over
the grid with casadi's map, now of the symbolic design vector instead of numeric parameters.

Objective: T = sum_k 2 ds / (sqrt(b_k + B_FLOOR) + sqrt(b_{k+1} + B_FLOOR)) + the dwells. B_FLOOR
keeps the square root differentiable at rest (b = 0); it shortens each interval's time by less
than sqrt(B_FLOOR) / sqrt(b), far below the grid's first-order error (docs/path.md). The reported
cycle time of a design is always the independent fixed-design TOPP's (codesign.path.cycle).
"""
from __future__ import annotations

import hashlib
from collections import OrderedDict
from types import SimpleNamespace

import casadi as ca
import numpy as np

from codesign.infra.cache import cached_function, digest, read_record, store_record
from codesign.infra.recent import kept_newest
from codesign.model.motor_envelope import torque_fraction
from codesign.path.pointwise import design_size, point_size
import codesign.solve.ipopt as ipopt

B_FLOOR = 1e-6          # 1/s^2: sqrt(b + B_FLOOR) in the time and the joint rates (s_dot floor 1e-3 1/s)
RMS_TIME_SCALE_S = 1.0  # s, scale of the RMS rows, as in topp.py
DERIVED_KEPT = 4        # derivative functions kept by _derived (each a few MB; under two keys each)
DERIVED_ON_DISK = True  # _derived's functions also kept in the cache (codesign.infra.cache.cached_function)
DERIVED_FORMAT = 1      # in the keys of _derived's disk entries: raise it when a make() of this module changes

# The SX Jacobian and Hessian of the expanded cheap parts (JointProfile.jacobian, .hessian), by the
# content of what they differentiate: a staged solve's sub-sample and refine NLPs, every start and
# every point of a cycle-time front differentiate the same expressions, since what differs between
# them is the NLP's parameters (JointProfile.params) (1 to 3 s to derive, against 0.1 s to serialise and
# hash them)
_DERIVED: OrderedDict = OrderedDict()


def _derived(f, kind, make):
    """make(f.expand()) (a ca.Function deriving the MX function f, expanded to SX), or the one made
    for identical expressions in this process: keyed by kind and the SHA-256 of the expanded
    function's serialisation (its whole expression graph, constants included), so only the same
    expressions share it. The SHA-256 of f's own MX graph (its serialisation, without expanding it:
    a fraction of the time of the expansion) keys it first:
    the same MX graph has the same expansion, and a rebuild of the same NLP (the next point of a
    front, a staged solve's refine) then needs neither; another MX graph of the same expressions
    finds it by the expansion. On disk (DERIVED_ON_DISK) the MX graph's key names the expansion's
    (a record of its own), so that another process loads the derivative without expanding f."""
    graph_sha = _sha(f)
    graph = (kind, "mx", graph_sha)
    found = _DERIVED.get(graph)
    if found is None:
        alias = digest(kind, "mx", graph_sha, ca.__version__, DERIVED_FORMAT)
        known = read_record("joint_derivative_graphs", alias, valid=_names_content) if DERIVED_ON_DISK else None
        sx = None
        if known is not None:
            # the expansion of this graph, as a process that expanded it found it; should its
            # derivative have to be made after all, the expansion is checked against the record
            try:
                found = _by_content(kind, known["content"], make, f.expand)
            except _OtherExpansion as other:
                sx = other.sx                 # the record named another expansion: replaced below
        if found is None:
            sx = f.expand() if sx is None else sx
            content = _sha(sx)
            found = _by_content(kind, content, make, lambda: sx)
            if DERIVED_ON_DISK:
                store_record("joint_derivative_graphs", alias, {"content": content})
    return kept_newest(_DERIVED, graph, lambda: found, 2 * DERIVED_KEPT)     # both keys of one derivative


class _OtherExpansion(Exception):
    """An expansion whose SHA-256 is not the one its joint_derivative_graphs record names."""

    def __init__(self, sx):
        super().__init__("the expansion differs from its record")
        self.sx = sx


def _sha(fn) -> str:
    """SHA-256 (hex) of a function's serialisation: its whole expression graph, constants included."""
    return hashlib.sha256(fn.serialize().encode()).hexdigest()


def _by_content(kind, content, make, expand):
    """The derivative of the expansion whose SHA-256 is content: in this process, on disk, or
    make(expand()), where expand() must be that expansion (else _OtherExpansion: nothing is stored)."""
    def derive():
        sx = expand()
        if _sha(sx) != content:
            raise _OtherExpansion(sx)
        return make(sx)
    # across processes too (DERIVED_ON_DISK): a report's cycle lanes and every later run of the
    # same problem load what one derived (a cycle NLP's Hessian: 1.1 s against 3.6 s)
    stored = (lambda: cached_function("joint_derivatives", digest(kind, content, DERIVED_FORMAT), derive)) \
        if DERIVED_ON_DISK else derive
    return kept_newest(_DERIVED, (kind, content), stored, 2 * DERIVED_KEPT)


def _names_content(record) -> bool:
    """A joint_derivative_graphs record: the SHA-256 (hex) of an expansion's serialisation."""
    c = record["content"]
    return isinstance(c, str) and len(c) == 64 and all(ch in "0123456789abcdef" for ch in c)


def _sqrt(b):
    return ca.sqrt(b + B_FLOOR)


def _interval_function(n):
    """Torque rows at both ends of one interval (4n), its time dt (s) and its share of sum tau^2 dt (n),
    from (b_k, b_k+1, y_k, y_k+1, D, ds)."""
    rows = point_size(n)
    b0, b1, ds = ca.SX.sym("b0"), ca.SX.sym("b1"), ca.SX.sym("ds")
    y0, y1, D = ca.SX.sym("y0", rows), ca.SX.sym("y1", rows), ca.SX.sym("D", design_size(n))
    T, w0, wb = D[0:n], D[3 * n:4 * n], D[4 * n:5 * n]
    T_ref = ca.fmax(T, 1e-6)
    a = (b1 - b0) / (2 * ds)
    dt = 2 * ds / (_sqrt(b0) + _sqrt(b1))
    env = SimpleNamespace(max_speed=w0, base_speed=wb)    # the envelope in joint rates (topp.py)
    torque, sq = [], 0
    for b, y in ((b0, y0), (b1, y1)):
        tau = y[0:n] * a + y[n:2 * n] * b + y[2 * n:3 * n]
        lim = T * torque_fraction(env, y[3 * n + 4:4 * n + 4] * _sqrt(b))
        for sign in (1, -1):
            torque.append((sign * tau - lim) / T_ref)
        sq = sq + tau * tau * dt / 2
    return ca.Function("cycle_interval", [b0, b1, y0, y1, D, ds], [ca.vertcat(*torque), dt, sq])


def _point_function(n):
    """Motor-speed (n) and safety (1) rows of one grid point, from (b, y, D); squared speeds, so
    linear in b."""
    b, y, D = ca.SX.sym("b"), ca.SX.sym("y", point_size(n)), ca.SX.sym("D", design_size(n))
    w_lim = D[2 * n:3 * n]
    dq = y[3 * n + 4:4 * n + 4]
    speed = (dq * dq * b - w_lim * w_lim) / (w_lim * w_lim)
    vp = ca.fmax(y[3 * n + 2], 1e-6)
    safety = (y[3 * n] * y[3 * n] * b - vp * vp) / (vp * vp)
    return ca.Function("cycle_point", [b, y, D], [speed, safety])


def segment_scale(slices, b):
    """Per grid point, the largest b (1/s^2) of its segment in a reference profile (at least 1e-3)."""
    out = np.ones(len(b))
    for sl in slices:
        out[sl] = max(float(np.max(b[sl])), 1e-3)
    return out


class ProfileRows:
    """The profile part of the one-NLP cycle co-design for one PathCycle (its grid, regions, payload):
    variables, objective and rows as CasADi expressions of the design vector p."""

    FAMILIES = ("torque", "motor_speed", "safety", "rms", "lift")

    def __init__(self, cycle, b_ref=None):
        """cycle: a PathCycle (grid, per-point program, TOPP); b_ref: the scale of b per grid point
        (1/s^2; default 1), fixed here: it enters the expressions."""
        self.cycle = cycle
        nlp = cycle.nlp
        self.n, self.K, self.sizes, self.dwells = nlp.n, nlp.K, nlp.sizes, nlp.dwells
        self.segment_slices = nlp.segment_slices
        prog = cycle.program
        # one mapped call over the grid, symbolic in p (JointProfile's lifting rows: differentiable)
        self._f_map = prog.mapped("path_point", differentiable=True)
        self._f_design = prog.funcs.f_design
        self._grid = (ca.DM(prog.Q), ca.DM(prog.dQ), ca.DM(prog.ddQ), ca.DM(prog.R))
        self.nw = self.K + (self.n + 1) * self.K
        self.b_ref = np.ones(self.K) if b_ref is None else np.asarray(b_ref, dtype=float)
        self._fi, self._fp = _interval_function(self.n), _point_function(self.n)
        w, Y, D = ca.MX.sym("w", self.nw), ca.MX.sym("Y", point_size(self.n), self.K), ca.MX.sym("D", design_size(self.n))
        self.expressions(w, Y, D)
        # the running sums of a profile (its consistent lifted variables)
        self._inc = ca.Function("cycle_inc", [w, Y, D], [ca.cumsum(self._last_inc[:, :-1].T).T])

    def values(self, p):
        """(Y (4n+4, K), D (5n,)) of the design vector p (casadi MX or numeric)."""
        Y = self._f_map(*self._grid, ca.repmat(p, 1, self.K))
        return Y, self._f_design(p)

    def expressions(self, w, Y, D, b_ref=None):
        """(T (s), rows (all <= 0 but `lift` == 0), family slices) of the scaled profile w =
        (b / b_ref (K), running sums (n+1, K) column-major) at per-point values Y and design limits D.
        b_ref: the scales as an expression (JointProfile: symbols, its NLP's parameters), default self.b_ref."""
        n, K = self.n, self.K
        b = w[:K] * (ca.DM(self.b_ref) if b_ref is None else b_ref)
        r = ca.reshape(w[K:], n + 1, K)
        Tc, T_ref = D[n:2 * n], ca.fmax(D[0:n], 1e-6)
        blocks = {f: [] for f in ("torque", "motor_speed", "safety")}
        incs, seg_times = [], []
        for si, (N, sl) in enumerate(zip(self.sizes, self.segment_slices)):
            bs, Ys = b[sl.start:sl.stop], Y[:, sl.start:sl.stop]
            tq, dt, sqs = self._fi.map(N)(bs[:-1].T, bs[1:].T, Ys[:, :-1], Ys[:, 1:], ca.repmat(D, 1, N), 1.0 / N)
            blocks["torque"].append(ca.vec(tq))
            seg_times.append(ca.sum2(dt))
            incs.append(ca.vertcat(sqs / ca.repmat(T_ref ** 2, 1, N), dt))
            incs.append(ca.vertcat((Ys[2 * n:3 * n, N] / T_ref) ** 2, 1.0) * float(self.dwells[si]))
            sp, sf = self._fp.map(N + 1)(bs.T, Ys, ca.repmat(D, 1, N + 1))
            blocks["motor_speed"].append(ca.vec(sp))
            blocks["safety"].append(sf.T)
        T = sum(seg_times) + float(np.sum(self.dwells))
        inc = ca.horzcat(*incs)
        lift = ca.vec(r[:, 1:] - r[:, :-1] - inc[:, :-1])
        total = r[:, -1] + inc[:, -1]
        rms = (total[:n] - (Tc / T_ref) ** 2 * total[n]) / RMS_TIME_SCALE_S
        parts = [ca.vertcat(*blocks[f]) for f in ("torque", "motor_speed", "safety")] + [rms, lift]
        slices, pos = {}, 0
        for name, e in zip(self.FAMILIES, parts):
            slices[name] = slice(pos, pos + e.shape[0])
            pos += e.shape[0]
        self._last_inc = inc
        return T, ca.vertcat(*parts), slices

    def bounds(self, slices):
        """(lbw, ubw, lbg, ubg) of the profile: b >= 0, b = 0 at the segment ends, the sums start at 0;
        rows <= 0, the lifting rows == 0."""
        n, K = self.n, self.K
        lbw, ubw = np.full(self.nw, -np.inf), np.full(self.nw, np.inf)
        lbw[:K] = 0.0
        for sl in self.segment_slices:
            ubw[sl.start] = ubw[sl.stop - 1] = 0.0
        lbw[K:K + n + 1] = ubw[K:K + n + 1] = 0.0
        ng = slices["lift"].stop
        lbg, ubg = np.full(ng, -np.inf), np.zeros(ng)
        lbg[slices["lift"]] = 0.0
        return lbw, ubw, lbg, ubg

    def warm_start(self, p, c=None):
        """The scaled profile variables w at the design p from its fixed-design TOPP (codesign.path.topp):
        b = s_dot^2 and the running sums of that profile. c: the TOPP's path speeds if already solved."""
        if c is None:
            sol = self.cycle.solve(p, warm=True)[0]
            c = sol.c
        b = np.asarray(c, dtype=float) ** 2
        Y, D = (np.array(v) for v in self.cycle.program.values(np.asarray(p, dtype=float)))
        w = np.concatenate([b / self.b_ref, np.zeros((self.n + 1) * self.K)])
        r = np.hstack([np.zeros((self.n + 1, 1)), np.array(self._inc(w, Y, D))])
        w[self.K:] = r.ravel(order="F")
        return w


class FixedDesignProfile:
    """The one-NLP transcription at a fixed design (Y, D as parameters): the check against topp.py."""

    def __init__(self, cycle, options=None):
        self.rows = pr = ProfileRows(cycle)
        rows = point_size(pr.n)
        w = ca.MX.sym("w", pr.nw)
        P = ca.MX.sym("P", rows * pr.K + design_size(pr.n))
        T, g, self.slices = pr.expressions(w, ca.reshape(P[:rows * pr.K], rows, pr.K), P[rows * pr.K:])
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
                "ipopt.max_iter": 3000, **(options or {})}
        self.solver = ipopt.nlpsol("cycle_fixed", {"x": w, "p": P, "f": T, "g": g}, opts)

    def solve(self, p, b0=None):
        """(cycle time s, b (K,) 1/s^2, IPOPT status) at numeric design p. b0: the start profile
        (default the TOPP's own slow initial guess, not its solution)."""
        pr = self.rows
        Y, D = pr.cycle.program.values(np.asarray(p, dtype=float))
        b0 = pr.cycle.nlp.initial_guess(Y, D) ** 2 if b0 is None else np.asarray(b0, dtype=float)
        w0 = pr.warm_start(p, np.sqrt(b0))
        lbw, ubw, lbg, ubg = pr.bounds(self.slices)
        P = np.concatenate([Y.ravel(order="F"), D])
        out = self.solver(x0=w0, p=P, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)
        w = np.array(out["x"]).ravel()
        return float(out["f"]), w[:pr.K] * pr.b_ref, self.solver.stats()["return_status"]


class JointProfile:
    """The profile variables, rows and the cycle time of the one-NLP co-design, beside a design
    NLP's normalised variables z (codesign.solve.nlp: p = p0 + M (lo + z span)).

    The per-point values Y are lifted into variables (scaled by their values at the start design)
    with equality rows Y = F(p): each row of the profile then touches a few variables, and the
    Hessian of the Lagrangian is assembled from two cheap parts (`hessian`): CasADi's own of the
    profile, design-limit and other symbolic rows, and the per-point model's second derivatives in
    p as one mapped Hessian (compiled, PathProgram), weighted by the equality rows' multipliers (CasADi's generic route
    through the mapped model took 3.8 s per Hessian against 0.2 s on the 14-variable cycle)."""

    def __init__(self, cycle, z, p_of_z, Mz, p_start):
        """cycle: the problem's PathCycle; z: the design NLP's variables (MX); p_of_z: p as an MX
        expression of z; Mz: dp/dz (n_p x n_z, constant); p_start: the start design (numeric)."""
        # b scaled by the start design's TOPP profile: the largest b of each segment
        last = cycle.last
        c = last[0].c if last is not None and last[0].converged else cycle.solve(p_start, warm=False)[0].c
        self.rows = pr = ProfileRows(cycle, segment_scale(cycle.nlp.segment_slices, np.asarray(c) ** 2))
        self.z, self.Mz, self.p_of_z = z, np.asarray(Mz, dtype=float), p_of_z
        n, K = pr.n, pr.K
        nrow = point_size(n)
        Y0, _ = cycle.program.values(np.asarray(p_start, dtype=float))
        self.y_scale = np.maximum(np.abs(np.asarray(Y0)), 1e-3)       # per entry, in its own unit
        self.w = ca.MX.sym("w", pr.nw)
        self.y = ca.MX.sym("y", nrow * K)
        # The scales (y_scale, b_ref) and the numbers `parameter` hands out are the NLP's parameters
        # (self.params, values parameter_values()), not constants in its expressions: the expressions, and
        # the derivatives _derived keeps for them, are then the same for every start design and every
        # bound of a Pareto front, and one derivation serves them all
        self.params = ca.MX.sym("params", nrow * K + K + len(self.PARAMETERS))
        self._p_values = np.concatenate([self.y_scale.ravel(order="F"), pr.b_ref, np.ones(len(self.PARAMETERS))])
        self._Ys = self.params[:nrow * K]
        Y = ca.reshape(self.y * self._Ys, nrow, K)
        D = pr._f_design(p_of_z)
        self.time, g_prof, self.slices = pr.expressions(self.w, Y, D, b_ref=self.params[nrow * K:nrow * K + K])
        F = pr.values(p_of_z)[0]
        self.g_eq = self._lifting(F)
        self.g_prof_cheap = g_prof
        self.g = ca.vertcat(g_prof, self.g_eq)
        self.n_prof, self.n_eq = g_prof.shape[0], self.g_eq.shape[0]
        lbw, ubw, lbg, ubg = pr.bounds(self.slices)
        self.lbx = np.concatenate([lbw, np.full(nrow * K, -np.inf)])
        self.ubx = np.concatenate([ubw, np.full(nrow * K, np.inf)])
        self.lbg = np.concatenate([lbg, np.zeros(self.n_eq)])
        self.ubg = np.concatenate([ubg, np.zeros(self.n_eq)])
        self.x = ca.vertcat(self.w, self.y)
        # the per-point model's Hessian in p, weighted: sum_k d2(mu_k^T F_k)/dp2, and its Jacobian,
        # each one mapped call (compiled: codesign.path.pointwise.PathProgram)
        self._f_hess = cycle.program.mapped("path_point_hess")
        self._f_jac = cycle.program.mapped("path_point_jac")
        self._grid = pr._grid

    def _lifting(self, F):
        """The lifting rows (== 0) of the per-point values F (nrow x K, as PathProgram's mapped
        calls return them): the lifted variables y against F in y's scale."""
        return self.y - ca.vec(F) / self._Ys

    # numbers of rows and objectives that are NLP parameters (parameter()): the cycle-time bound
    # (s, rows.cycle_time_block) and the cycle-time objective's scale (1/s, DesignNLP.build)
    PARAMETERS = ("max_cycle_time_s", "objective_scale")

    def parameter(self, name, value):
        """The NLP parameter `name` (one of PARAMETERS) set to value: a number of a row or of the
        objective that the expressions then do not hold as a constant (see self.params)."""
        k = self.params.shape[0] - len(self.PARAMETERS) + self.PARAMETERS.index(name)
        self._p_values[k] = float(value)
        return self.params[k]

    def parameter_values(self) -> np.ndarray:
        """The values of self.params: y_scale (column-major), b_ref, then PARAMETERS (1 where unset)."""
        return self._p_values.copy()

    def warm_start(self, p, c=None):
        """(w, y) at the numeric design p: its fixed-design TOPP profile and its per-point values."""
        pr = self.rows
        Y, D = pr.cycle.program.values(np.asarray(p, dtype=float))
        if c is None:
            sol = pr.cycle.solve(p, warm=False)[0]
            # a start design whose profile does not converge starts from the TOPP's slow feasible guess
            c = sol.c if sol.converged else pr.cycle.nlp.initial_guess(Y, D)
        return np.concatenate([pr.warm_start(p, c), (np.asarray(Y) / self.y_scale).ravel(order="F")])

    def hessian(self, x_all, f, design_rows, callbacks=(), curvature=None):
        """The hess_lag Function (x, p = self.params, lam_f, lam_g) -> upper triangle of the Lagrangian's
        Hessian of the NLP {x_all, p, f, g = vertcat(*design_rows, self.g)}. An objective or a design row that is a
        call of a ca.Callback (a compiled workspace metric, first derivatives only; `callbacks` the
        MetricCallback objects) adds the forward differences of its exact gradient in z, or of
        curvature[name](z), a gradient of the same function on fewer poses (the curvature only: the
        first derivatives stay the callback's own)."""
        ng = sum(e.shape[0] for e in design_rows) + self.g.shape[0]
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
        by_name = {cb.name(): cb for cb in callbacks}
        nz = self.z.shape[0]
        H_cb = ca.MX(nz, nz)
        pos = 0
        for e, weight in [(f, lam_f)] + [(e, None) for e in design_rows]:
            if weight is None:
                weight, pos = lam_g[pos], pos + e.shape[0]
            name = _called(e)
            if e.shape[0] == 1 and name in by_name:
                fd = _FDHessian(by_name[name], nz, (curvature or {}).get(name))
                self._fd = getattr(self, "_fd", []) + [fd]          # kept alive with the solver
                H_cb = H_cb + weight * fd(self.z)
        f_cheap = 0 if _is_callback_expr(f) else f
        g_cheap = [ca.MX.zeros(e.shape) if _is_callback_expr(e) else e for e in design_rows]
        g_cheap += [self.g_prof_cheap, self.y]          # the lifting without F(p): its curvature follows
        gamma = lam_f * f_cheap + ca.dot(lam_g, ca.vertcat(*g_cheap))
        # the cheap part has only SX functions inside: expanded, its Hessian builds in seconds, not minutes
        f_gamma = ca.Function("gamma", [x_all, lam_f, lam_g, self.params], [gamma])

        def make(sx_gamma):
            xs, lfs, lgs = ca.SX.sym("x", x_all.shape[0]), ca.SX.sym("lf"), ca.SX.sym("lg", ng)
            ps = ca.SX.sym("p", self.params.shape[0])
            return ca.Function("hess_cheap", [xs, lfs, lgs, ps], [ca.hessian(sx_gamma(xs, lfs, lgs, ps), xs)[0]])
        H = _derived(f_gamma, "hessian", make)(x_all, lam_f, lam_g, self.params)
        n_p = self.Mz.shape[0]
        nrow, K = self.y_scale.shape
        # gamma's term -lam^T F(p) / y_scale: weights mu = -lam / y_scale on the per-point model
        mu = -ca.reshape(lam_g[ng - self.n_eq:], nrow, K) / ca.reshape(self._Ys, nrow, K)
        Hk = self._f_hess(*self._grid, ca.repmat(self.p_of_z, 1, K), mu)       # (n_p, n_p K)
        Hpp = ca.mtimes(Hk, ca.DM(np.tile(np.eye(n_p), (K, 1))))
        Hz = ca.mtimes([ca.DM(self.Mz).T, Hpp, ca.DM(self.Mz)]) + H_cb
        nx = x_all.shape[0]
        Hfull = H + ca.diagcat(Hz, ca.MX(nx - nz, nx - nz))
        return ca.Function("nlp_hess_l", [x_all, self.params, lam_f, lam_g], [ca.triu(Hfull)],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])

    def jacobian(self, x_all, design_rows):
        """The jac_g Function (x, p = self.params) -> (g, dg/dx) of the NLP {x_all, p, g = vertcat(*design_rows, self.g)}:
        CasADi's own Jacobian of every row but the lifting's model part, whose block -dF/dp dp/dz
        / y_scale comes from the per-point model's mapped Jacobian in one call (CasADi's generic
        route seeds the mapped model once per color of the whole Jacobian)."""
        nz, n_p = self.z.shape[0], self.Mz.shape[0]
        K = self.y_scale.shape[1]
        pieces = list(design_rows) + [self.g_prof_cheap, self.y]
        g_cheap = ca.vertcat(*pieces)
        # expanded to SX where no callback is inside (fast to evaluate); a callback's row keeps its own
        smooth = [e for e in pieces if not _is_callback_expr(e)]
        f_s = ca.Function("rows_cheap", [x_all, self.params], [ca.vertcat(*smooth)])

        def make(sx_rows):
            xs, ps = ca.SX.sym("x", x_all.shape[0]), ca.SX.sym("p", self.params.shape[0])
            return ca.Function("jac_cheap", [xs, ps], [ca.jacobian(sx_rows(xs, ps), xs)])
        J_s = _derived(f_s, "jacobian", make)(x_all, self.params)
        blocks, pos = [], 0
        for e in pieces:
            if _is_callback_expr(e):
                blocks.append(ca.jacobian(e, x_all))
            else:
                blocks.append(J_s[pos:pos + e.shape[0], :])
                pos += e.shape[0]
        J = ca.vertcat(*blocks)
        F, JF = self._f_jac(*self._grid, ca.repmat(self.p_of_z, 1, K))        # (nrow, K), (nrow, n_p K)
        JF = ca.vertcat(*ca.horzsplit(JF, n_p))                                 # (nrow K, n_p), vec order
        JFz = -ca.mtimes(JF, ca.DM(self.Mz)) / ca.repmat(self._Ys, 1, nz)
        ng, nx = g_cheap.shape[0], x_all.shape[0]
        J = J + ca.vertcat(ca.MX(ng - self.n_eq, nx), ca.horzcat(JFz, ca.MX(self.n_eq, nx - nz)))
        # the lifting rows from the values the Jacobian's call returns beside it: a second mapped
        # call of the per-point values (self.g's F) cost as much again as these rows' part of jac_g
        g = ca.vertcat(*design_rows, self.g_prof_cheap, self._lifting(F))
        return ca.Function("nlp_jac_g", [x_all, self.params], [g, J], ["x", "p"], ["g", "jac_g_x"])


def _called(e):
    """The name of the function whose output e is (CasADi: an output node over the call), or None."""
    if e.is_output() and e.dep(0).is_call():
        return e.dep(0).which_function().name()
    return e.which_function().name() if e.is_call() else None


def _is_callback_expr(e):
    """True if the MX expression e calls a ca.Callback anywhere (it then has no Hessian here)."""
    try:
        f = ca.Function("probe", ca.symvar(e), [e])
    except RuntimeError:
        return False
    for i in range(f.n_instructions()):
        if f.instruction_id(i) == ca.OP_CALL:
            fn = f.instruction_MX(i).which_function()
            if fn.class_name() == "CallbackInternal":
                return True
    return False


class _FDHessian(ca.Callback):
    """The Hessian (n x n, symmetrised) of a MetricCallback's value in z by forward differences of its
    exact gradient: the curvature of a compiled workspace metric in the one-NLP cycle co-design
    (without it, an M_gm objective's steps have no curvature and IPOPT crawls). gradient: another
    gradient function of z to difference instead (the metric on a sub-sample: n + 1 passes over its
    poses rather than over the whole sample's)."""

    STEP = 1e-6          # in the normalised variables z in [0, 1]

    def __init__(self, callback, n, gradient=None):
        ca.Callback.__init__(self)
        self.gradient, self.n = gradient or callback.cached.gradient, n
        self.construct(f"fd_hessian_{callback.name()}", {})

    def get_n_in(self): return 1
    def get_n_out(self): return 1
    def get_sparsity_in(self, i): return ca.Sparsity.dense(self.n, 1)
    def get_sparsity_out(self, i): return ca.Sparsity.dense(self.n, self.n)

    def eval(self, arg):
        z = np.array(arg[0]).ravel()
        g0 = np.asarray(self.gradient(z), dtype=float).ravel()
        H = np.zeros((self.n, self.n))
        for k in range(self.n):
            dz = np.zeros(self.n)
            dz[k] = self.STEP if z[k] + self.STEP <= 1.0 else -self.STEP
            H[:, k] = (np.asarray(self.gradient(z + dz), dtype=float).ravel() - g0) / dz[k]
        return [ca.DM(0.5 * (H + H.T))]
