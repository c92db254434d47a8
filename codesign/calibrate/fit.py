"""Weighted least squares of the free readings against the targets, solved with IPOPT.

Variables are the free parameters scaled to z in [0, 1] over their bounds. The objective is
1/2 |r(z)|^2 with r_i = (model_i - value_i) / sigma_i for every target and
(theta_k - prior_mean_k) / prior_sd_k for every prior. Each residual evaluation rebuilds
the model for the new readings (the structure bodies are data of the model), so the
gradient J^T r is formed from a central-difference Jacobian of r (step `fd_step` x range);
medians are smooth medians (band `smoothing`; the exact-median values at the fit are
reported too); the Hessian given to IPOPT is the Gauss-Newton J^T J (exact for a zero residual,
positive semi-definite always), through the solve's own callback family
(codesign.solve.callbacks.MetricCallback: the cost and its gradient each computed only when
IPOPT asks, since the gradient costs 2 x n_free evaluations). Multistart: the declared start, then
a seeded Latin hypercube within the bounds (codesign.solve.ipopt.start_points, as solve's),
each start run by codesign.solve.ipopt.run_start;
the best start that converged, at IPOPT's tolerance or at its acceptable level (the medians'
noise: codesign.solve.ipopt.converged), is the fit.

Uncertainty: Gauss-Newton covariance Cov = s^2 (J_theta^T J_theta)^-1 of the whitened
Jacobian at the fit, with s^2 = chi^2 / (m - p) when there are more targets than
parameters (the sigmas then only set relative weights), else 1. The singular values are
those of the whitened Jacobian with each column multiplied by its parameter's range (the
change in normalised residual for a full-range change of the parameter): a small one means
the targets cannot tell that combination of parameters apart.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

import codesign.solve.ipopt as ipopt
from codesign.calibrate.targets import TargetModel
from codesign.errors import CodesignError
from codesign.infra import interrupt
from codesign.records.readings import Readings
from codesign.solve.callbacks import MetricCallback
from codesign.solve.result import Start


def readings_of(problem, theta, n_links: int) -> Readings:
    """The problem's fixed readings with the free parameters set to theta."""
    kw = {}
    shares = list(problem.readings.structure_shares(n_links))
    per_link = False
    for f, v in zip(problem.free, theta):
        if f.name.startswith("structure_share_"):
            shares[int(f.name.rsplit("_", 1)[1]) - 1] = float(v)
            per_link = True
        else:
            kw[f.name] = float(v)
    if per_link:
        kw["structure_share"] = tuple(shares)
    return problem.readings.replace(**kw)


@dataclass
class FitResult:
    status: str                          # "converged" | "failed"
    theta: np.ndarray | None
    readings: Readings | None
    values: list = field(default_factory=list)      # per target (value, detail)
    residuals: np.ndarray | None = None             # whitened, targets then priors
    jacobian: np.ndarray | None = None              # d r / d theta (whitened)
    covariance: np.ndarray | None = None
    singular_values: np.ndarray | None = None
    chi2: float | None = None
    s2: float | None = None
    starts: list = field(default_factory=list)
    n_evaluations: int = 0
    seconds: float = 0.0


class _Residuals:
    """r(z) with a small memo (IPOPT evaluates f and its gradient at the same points)."""

    def __init__(self, problem, progress):
        self.problem, self.progress = problem, progress
        self.tm = TargetModel(problem, problem.solver.smoothing)
        lo = np.array([f.lower for f in problem.free])
        hi = np.array([f.upper for f in problem.free])
        self.lo, self.span = lo, hi - lo
        self.h = problem.solver.fd_step
        self._memo = {}
        self.scale = 1.0         # objective scale: 1/2 |r|^2 at the first start (IPOPT sees O(1) values)

    def theta(self, z):
        return self.lo + self.span * np.clip(np.asarray(z, dtype=float), 0.0, 1.0)

    def __call__(self, z):
        interrupt.check()        # IPOPT swallows a signal raised in a callback: every later evaluation stops too
        z = np.clip(np.asarray(z, dtype=float).ravel(), 0.0, 1.0)
        key = z.tobytes()
        if key not in self._memo:
            th = self.theta(z)
            vals = self.tm.values(readings_of(self.problem, th, self.tm.arm.n))
            r = [(v - t.value) / t.sigma for (v, _), t in zip(vals, self.problem.targets)]
            r += [(x - f.prior_mean) / f.prior_sd for x, f in zip(th, self.problem.free) if f.prior_sd is not None]
            if len(self._memo) > 64:
                self._memo.clear()
            self._memo[key] = (np.array(r), vals)
            self.progress(f"    evaluation {self.tm.n_evaluations}: "
                          + ", ".join(f"{f.name}={x:.6g}" for f, x in zip(self.problem.free, th))
                          + f", |r|^2 = {float(np.dot(r, r)):.6g}")
        return self._memo[key]

    def jacobian(self, z):
        """Central differences dr/dz (one-sided at the bounds)."""
        z = np.clip(np.asarray(z, dtype=float).ravel(), 0.0, 1.0)
        key = ("J", z.tobytes())
        if key not in self._memo:
            self._memo[key] = self._jacobian(z)
        return self._memo[key]

    def _jacobian(self, z):
        r0, _ = self(z)
        J = np.zeros((r0.size, z.size))
        for k in range(z.size):
            a, b = z.copy(), z.copy()
            a[k], b[k] = max(z[k] - self.h, 0.0), min(z[k] + self.h, 1.0)
            J[:, k] = (self(b)[0] - self(a)[0]) / (b[k] - a[k])
        return J


class _CalibrationNLP:
    """The weighted least-squares fit as an NLP of the one IPOPT layer (codesign.solve.ipopt runs
    its starts): the cost 1/2 |r|^2 / scale in the normalised parameters z, its gradient J^T r and
    its Gauss-Newton Hessian J^T J (IPOPT's exact mode), one MetricCallback of the solve's family."""

    def __init__(self, res, options):
        n = res.span.size
        self.res = res
        cost = MetricCallback("calibration_cost", None, n, parts=(self._cost, self._gradient),
                              hessian=self._gauss_newton)
        z = ca.MX.sym("z", n)
        self.callback = cost                      # kept alive with the solver
        self.solver = ipopt.nlpsol("calibration", {"x": z, "f": cost(z)}, options)

    def _cost(self, z):
        r, _ = self.res(z)
        return 0.5 * float(r @ r) / self.res.scale

    def _gradient(self, z):
        r, _ = self.res(z)
        return self.res.jacobian(z).T @ r / self.res.scale

    def _gauss_newton(self, z):
        J = self.res.jacobian(z)
        return J.T @ J / self.res.scale

    def solve_from(self, index, z0) -> Start:
        """One start from z0; an evaluation that fails inside IPOPT is a start of status 'error: ...'."""
        res, ts = self.res, time.perf_counter()
        try:
            sol = self.solver(x0=z0, lbx=0.0, ubx=1.0)
        except RuntimeError as exc:                    # an evaluation failed inside IPOPT
            interrupt.check()                          # ... or a signal was raised inside it
            return Start(index, res.theta(z0).tolist(), f"error: {exc}", "error", None, [], 0,
                         time.perf_counter() - ts, 0.0)
        stats = self.solver.stats()
        status = stats["return_status"]
        zs = np.clip(np.array(sol["x"]).ravel(), 0, 1)
        # bounds are the only constraints (and the end is clipped into them): violation 0
        return Start(index, res.theta(z0).tolist(), ipopt.status_of(status), status, float(sol["f"]) * res.scale,
                     res.theta(zs).tolist(), int(stats.get("iter_count", 0)), time.perf_counter() - ts, 0.0,
                     solution={"x": zs})


def fit(problem, progress=print) -> FitResult:
    """Fit the free parameters of a CalibrationProblem (see the module docstring).

    SIGINT and SIGTERM raise codesign.infra.interrupt.Interrupted (a KeyboardInterrupt) and
    stop the multistart, as in `solve`: a signal is never turned into a failed start."""
    with interrupt.handling():
        interrupt.reset()
        return _fit(problem, progress)


def _fit(problem, progress) -> FitResult:
    t0 = time.perf_counter()
    res = _Residuals(problem, progress)
    n = len(problem.free)
    # The medians make r piecewise smooth (many small kinks as poses swap places), so the
    # gradient carries noise of the order of the kinks: besides the tolerance, IPOPT also stops
    # once the objective no longer changes (acceptable_* options).
    opts = ipopt.options({"ipopt.max_iter": problem.solver.max_iter, "ipopt.tol": problem.solver.tol,
                          "ipopt.print_level": 0, "ipopt.nlp_scaling_method": "none",
                          "ipopt.acceptable_tol": problem.solver.acceptable_tol, "ipopt.acceptable_iter": 2,
                          "ipopt.acceptable_obj_change_tol": 1e-6, "ipopt.hessian_approximation": "exact"})
    z_first = np.array([(f.start - f.lower) / (f.upper - f.lower) for f in problem.free])
    r0, _ = res(z_first)
    res.scale = max(1.0, 0.5 * float(r0 @ r0))
    nlp = _CalibrationNLP(res, opts)
    starts = ipopt.start_points(z_first, problem.solver.multistart, problem.solver.seed)

    def parameters(st, _log):
        if st.x:
            progress("    parameters " + ", ".join(f"{f.name}={v:.5g}" for f, v in zip(problem.free, st.x)))
    runs, best = [], None
    output = ipopt.StartOutput(None, progress, parameters)
    t_loop = time.perf_counter()
    for i, z0 in enumerate(starts):
        run, _ = ipopt.run_start(nlp, i, z0, f"start {i + 1}/{len(starts)}", output,
                                 clock=(t_loop, i + 1, len(starts)))
        runs.append(run)
        if ipopt.converged(run, acceptable=True) and (best is None or run.objective < best[1]):
            best = (run.solution["x"], run.objective)
    out = FitResult("failed", None, None, starts=runs, n_evaluations=res.tm.n_evaluations)
    if best is None:
        out.seconds = time.perf_counter() - t0
        return out
    zs = best[0]
    theta = res.theta(zs)
    r, vals = res(zs)
    Jz = res.jacobian(zs)
    Jt = Jz / res.span                                   # d r / d theta
    m_t = len(problem.targets)
    chi2 = float(r @ r)
    dof = r.size - n
    s2 = chi2 / dof if dof > 0 else 1.0
    try:
        cov = s2 * np.linalg.inv(Jt.T @ Jt)
    except np.linalg.LinAlgError:
        cov = np.full((n, n), np.nan)
    exact = TargetModel(problem).values(readings_of(problem, theta, res.tm.arm.n)) if problem.solver.smoothing > 0 \
        else vals
    for (_, d), (ve, de) in zip(vals, exact):
        d["model_exact_median"] = ve
        if "ratio_opt" in de:
            d["ratio_opt_exact_median"] = de["ratio_opt"]
    out = FitResult("converged", theta, readings_of(problem, theta, res.tm.arm.n), vals, r, Jt, cov,
                    np.linalg.svd(Jz, compute_uv=False), chi2, s2, runs, res.tm.n_evaluations,
                    time.perf_counter() - t0)
    if not np.all(np.isfinite(r[:m_t])):
        raise CodesignError("calibration: non-finite residual at the fit")
    return out
