"""Solving declared design problems with IPOPT (CasADi nlpsol), multistart, honestly reported.

The decision vector is the problem's variables, normalised to [0, 1] by their bounds.
Workspace metrics enter the NLP through CasADi callbacks with exact gradients from the
compiled evaluator; the payload-torque requirement is a symbolic constraint of the model.
A start counts as converged only when IPOPT returns Solve_Succeeded.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.stats import qmc

from codesign.infra.atomic import atomic_write
from codesign.infra.provenance import versions
from codesign.metric import registry
from codesign.metric.evaluator import WorkspaceEvaluator
from codesign.model.arm_model import TORQUE_POSES, ArmModel
from codesign.problem.loader import Problem
from codesign.metric.sampling import draw
from codesign.metric.workspace import design_metrics, reference_M_gm

OUTPUT_FILES = ("result.json", "design.csv", "starts.csv", "solve.log", "distribution.png")


class _Cached:
    """Value and gradient of one scalar function of x, computed once per x."""

    def __init__(self, fun):
        self.fun, self.x, self.val = fun, None, None
        self.calls = 0

    def __call__(self, x):
        x = np.asarray(x, dtype=float).ravel()
        if self.x is None or not np.array_equal(x, self.x):
            self.val = self.fun(x)
            self.x = x.copy()
            self.calls += 1
        return self.val


class _Jac(ca.Callback):
    def __init__(self, name, cached, nx, opts={}):
        ca.Callback.__init__(self)
        self.cached, self.nx = cached, nx
        self.construct(name, opts)

    def get_n_in(self): return 2
    def get_n_out(self): return 1
    def get_sparsity_in(self, i): return ca.Sparsity.dense(self.nx, 1) if i == 0 else ca.Sparsity.dense(1, 1)
    def get_sparsity_out(self, i): return ca.Sparsity.dense(1, self.nx)

    def eval(self, arg):
        return [ca.DM(self.cached(arg[0])[1]).T]


class _Fun(ca.Callback):
    """A scalar function of x with its exact gradient, for IPOPT."""

    def __init__(self, name, fun, nx, opts={}):
        ca.Callback.__init__(self)
        self.cached, self.nx = _Cached(fun), nx
        self.construct(name, opts)

    def get_n_in(self): return 1
    def get_n_out(self): return 1
    def get_sparsity_in(self, i): return ca.Sparsity.dense(self.nx, 1)
    def get_sparsity_out(self, i): return ca.Sparsity.dense(1, 1)
    def has_jacobian(self): return True

    def get_jacobian(self, name, inames, onames, opts):
        self._jac = _Jac(name, self.cached, self.nx, opts)
        return self._jac

    def eval(self, arg):
        return [self.cached(arg[0])[0]]


@dataclass
class Start:
    index: int
    x0: list
    status: str
    return_status: str
    objective: float | None
    x: list
    iterations: int
    time_s: float
    constraint_violation: float


class DesignNLP:
    """The NLP of one problem: variables <-> design vector, objective, constraints."""

    def __init__(self, problem: Problem, sample=None):
        self.problem = problem
        self.model = ArmModel(problem.arm, problem.technologies, problem.readings, problem.wrist_delocalised,
                              catalogue=problem.catalogue)
        m = self.model
        self.region = self.model.catalogue.region(problem.objective.region)
        self.sample = sample if sample is not None else draw(m, problem.sample)
        self.ev = WorkspaceEvaluator(m, self.sample, self.region, problem.objective.smoothing)
        self.eps = problem.objective.smoothing
        # design vector p = p0 + M x (x in SI units of the variables)
        fixed = problem.fixed
        layout = m.layout
        p0 = layout.pack(ratios=fixed.get("gear_ratios"), torques=fixed.get("torques"),
                         reach=fixed.get("reach"), wrist_position=fixed.get("wrist_position"))
        cols, lo, hi, x0, names = [], [], [], [], []
        for v in problem.variables:
            for k in range(v.size):
                col = np.zeros(layout.size)
                idx, factor = layout.entry(v.name, k)
                col[idx] = factor
                p0[idx] = 0.0
                cols.append(col)
                names.append(v.name if v.size == 1 else f"{v.name}[{k}]")
            lo.extend(v.lower)
            hi.extend(v.upper)
            x0.extend(v.initial)
        self.M = np.array(cols).T
        self.p0 = p0
        self.lo, self.hi, self.x_init = np.array(lo), np.array(hi), np.array(x0)
        self.names = names
        self.nx = len(names)
        self.objective_metric = registry.metric(problem.objective.kind)
        self.metric = self.objective_metric.name
        self.sign = self.objective_metric.sign
        self.f_scale = 1.0 / max(abs(self.metric_value(self.x_init)[0]), 1e-12)

    # ---- maps ---------------------------------------------------------------------
    def p_of_x(self, x):
        return self.p0 + self.M @ np.asarray(x, dtype=float)

    def x_of_z(self, z):
        return self.lo + np.asarray(z) * (self.hi - self.lo)

    def metric_value(self, x, metric=None, eps=None):
        """(value, gradient wrt x) of a workspace metric at x."""
        val, g = self.ev.objective(self.p_of_x(x), metric or self.metric, eps or self.eps)
        return val, g @ self.M

    # ---- NLP --------------------------------------------------------------------------
    def build(self, log_file=None):
        prob = self.problem
        nx = self.nx
        span = self.hi - self.lo
        z = ca.MX.sym("z", nx)

        def obj(zv):
            v, g = self.metric_value(self.x_of_z(zv))
            return self.sign * self.f_scale * v, self.sign * self.f_scale * g * span

        self._obj = _Fun("objective", obj, nx)
        f = self._obj(z)
        g_list, lbg, ubg, self._callbacks = [], [], [], [self._obj]
        con = prob.constraints
        x_mx = ca.DM(self.lo) + z * ca.DM(span)
        p_mx = ca.DM(self.p0) + ca.mtimes(ca.DM(self.M), x_mx)
        self.torque_rows = []
        if con.payload_kg is not None:
            m = self.model
            T = m.layout.split(m.p)[1]
            rows = []
            for q_ref in TORQUE_POSES:
                tau = m.gravity_torque(q_ref, con.payload_kg)
                for j in range(m.n):
                    need = con.torque_safety_factor * tau[j]
                    # T_j >= |need|, written smoothly as (T_j^2 - need^2) / T_ref^2 >= 0
                    ref = max(m.arm.rated_torques[j], 1.0) ** 2
                    rows.append((T[j] ** 2 - need ** 2) / ref)
                    self.torque_rows.append((j + 1, tuple(q_ref)))
            ftq = ca.Function("torque_margin", [m.p], [ca.vertcat(*rows)])
            self._torque_fun = ftq
            g_list.append(ftq(p_mx))
            lbg += [0.0] * len(rows)
            ubg += [math.inf] * len(rows)
        if con.min_reachable_fraction is not None:
            def frac(zv):
                v, g = self.metric_value(self.x_of_z(zv), "reachable_fraction")
                return v, g * span
            cb = _Fun("reachable_fraction", frac, nx)
            self._callbacks.append(cb)
            g_list.append(cb(z))
            lbg.append(con.min_reachable_fraction)
            ubg.append(math.inf)
        if con.max_M_gm_kg is not None:
            def mgm(zv):
                v, g = self.metric_value(self.x_of_z(zv), "M_gm_smooth")
                return v / con.max_M_gm_kg, g * span / con.max_M_gm_kg
            cb = _Fun("M_gm", mgm, nx)
            self._callbacks.append(cb)
            g_list.append(cb(z))
            lbg.append(-math.inf)
            ubg.append(1.0)
        nlp = {"x": z, "f": f}
        if g_list:
            nlp["g"] = ca.vertcat(*g_list)
        opts = {"ipopt.hessian_approximation": "limited-memory", "ipopt.print_level": prob.solver.print_level,
                "print_time": False, "ipopt.tol": 1e-8, "ipopt.max_iter": 300, "ipopt.sb": "yes"}
        if log_file is not None:
            opts["ipopt.output_file"] = str(log_file)
            opts["ipopt.file_print_level"] = 5
        for k, v in prob.solver.ipopt.items():
            opts[f"ipopt.{k}"] = v
        self.options = {k: v for k, v in opts.items() if k.startswith("ipopt.") and "output_file" not in k}
        self.lbg, self.ubg = lbg, ubg
        self.solver = ca.nlpsol("design", "ipopt", nlp, opts)
        return self.solver

    def starts(self):
        s = self.problem.solver
        z0 = [np.clip((self.x_init - self.lo) / np.where(self.hi > self.lo, self.hi - self.lo, 1.0), 0, 1)]
        if s.multistart > 1:
            lhs = qmc.LatinHypercube(d=self.nx, seed=np.random.default_rng(s.seed)).random(s.multistart - 1)
            z0.extend(lhs)
        return z0

    def solve_from(self, index, z0) -> Start:
        t = time.perf_counter()
        sol = self.solver(x0=z0, lbx=0.0, ubx=1.0, lbg=self.lbg, ubg=self.ubg)
        st = self.solver.stats()
        dt = time.perf_counter() - t
        rs = st.get("return_status", "unknown")
        status = "converged" if rs == "Solve_Succeeded" else ("infeasible" if rs == "Infeasible_Problem_Detected" else rs)
        z = np.array(sol["x"]).ravel()
        x = self.x_of_z(z)
        viol = 0.0
        if self.lbg:
            gv = np.array(sol["g"]).ravel()
            viol = float(max(0.0, np.max(np.array(self.lbg) - gv), np.max(gv - np.array(self.ubg))))
        obj = self.sign * float(sol["f"]) / self.f_scale
        return Start(index, self.x_of_z(z0).tolist(), status, rs, obj, x.tolist(), int(st.get("iter_count", -1)), dt,
                     viol)

    # ---- reporting ------------------------------------------------------------------------
    def design_dict(self, x):
        out = {}
        pos = 0
        for v in self.problem.variables:
            vals = [float(a) for a in x[pos:pos + v.size]]
            out[v.name] = vals[0] if v.size == 1 else vals
            pos += v.size
        return out

    def metrics(self, x) -> dict:
        """Exact metrics at x, plus the smooth objective's value (design_metrics)."""
        p = self.p_of_x(x)
        prob = self.problem
        M_ref = reference_M_gm(self.model.arm.path, prob.readings, prob.sample, prob.catalogue)
        out = design_metrics(self.ev, p, M_ref, prob.constraints.payload_kg or 0.0)
        out[registry.metric("M_gm_smooth").result_key] = float(self.ev.objective(p, "M_gm_smooth", self.eps)[0])
        if not prob.constraints.motor_speed_limits:
            # speeds under motor limits were not asked for: do not report them
            for k in ("reachable_fraction", "median_reachable_speed_m_s", "median_achievable_safe_speed_m_s"):
                out.pop(k, None)
        return out


def solve(problem: Problem, out_dir=None, progress=print, sample=None) -> dict:
    """Solve a problem; write result.json, design.csv, starts.csv, solve.log and a figure to
    out_dir (default results/<problem name>). Returns the result dict."""
    out = Path(out_dir) if out_dir is not None else Path("results") / problem.name
    t0 = time.perf_counter()
    nlp = DesignNLP(problem, sample)
    t_setup = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    for name in OUTPUT_FILES:                 # never leave an earlier run's files beside this one's
        (out / name).unlink(missing_ok=True)
    log_dir = Path(tempfile.mkdtemp(prefix="codesign-ipopt-"))
    try:
        return _solve(problem, nlp, out, log_dir / "ipopt.log", progress, t0, t_setup)
    finally:
        shutil.rmtree(log_dir, ignore_errors=True)


def _solve(problem, nlp, out, ipopt_log, progress, t0, t_setup):
    nlp.build(ipopt_log)
    starts = []
    zs = nlp.starts()
    progress(f"{problem.name}: {nlp.sample.n} poses, {nlp.nx} variables, {len(zs)} starts "
             f"(setup {t_setup:.1f} s)")
    log_lines = []
    for k, z0 in enumerate(zs):
        offset = ipopt_log.stat().st_size if ipopt_log.exists() else 0
        st = nlp.solve_from(k, z0)
        starts.append(st)
        if ipopt_log.exists():                # IPOPT appends: keep only this start's part
            with open(ipopt_log) as fh:
                fh.seek(offset if ipopt_log.stat().st_size >= offset else 0)
                log_lines.append(f"===== start {k} =====\n" + fh.read())
        obj = "nan" if st.objective is None else f"{st.objective:.6g}"
        progress(f"  start {k + 1}/{len(zs)}: {st.status:<28s} objective {obj:>12s}  "
                 f"{st.iterations:4d} it  {st.time_s:6.2f} s")
    converged = [s for s in starts if s.status == "converged"]
    spec = nlp.objective_metric
    sense = spec.sign
    result = {"problem": problem.name, "problem_file": str(problem.path), "description": problem.description,
              "objective_kind": problem.objective.kind, "objective_sense": spec.sense, "objective_unit": spec.unit}
    if converged:
        best = min(converged, key=lambda s: sense * s.objective)
        result.update(status="converged", objective=best.objective, design=nlp.design_dict(best.x),
                      metrics=nlp.metrics(np.array(best.x)), best_start=best.index)
    else:
        statuses = sorted({s.status for s in starts})
        best = min(starts, key=lambda s: s.constraint_violation)
        result.update(status=statuses[0] if len(statuses) == 1 else "failed: " + ", ".join(statuses),
                      objective=None, design=None, metrics=None,
                      last_iterate={"design": nlp.design_dict(best.x), "objective": best.objective,
                                    "constraint_violation": best.constraint_violation})
    ev_calls = nlp._obj.cached.calls
    result["solver"] = {"name": "ipopt", "multistart": len(zs), "seed": problem.solver.seed,
                        "n_converged": len(converged), "options": nlp.options,
                        "starts": [s.__dict__ for s in starts], "objective_evaluations": ev_calls,
                        "setup_time_s": t_setup, "total_time_s": time.perf_counter() - t0}
    result["provenance"] = {"versions": versions(), "problem_sha256": problem.sha256,
                            "seed": problem.sample.seed, "sample_n_raw": problem.sample.n_raw,
                            "n_poses": nlp.sample.n, "filtered_fraction": nlp.sample.filtered_fraction,
                            "readings": problem.readings.as_dict(), "technologies": list(problem.technologies),
                            "wrist_delocalised": problem.wrist_delocalised,
                            "catalogue": {"sources": list(nlp.model.catalogue.sources),
                                          "key": nlp.model.catalogue.key}}
    _write_outputs(out, result, nlp, starts, log_lines)
    return result


def _write_outputs(out: Path, result, nlp, starts, log_lines):
    atomic_write(out / "result.json", json.dumps(result, indent=2, default=float))
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["variable", "value", "unit"])
    units = {v.name: v.unit for v in nlp.problem.variables}
    if result["design"] is not None:
        for name, val in result["design"].items():
            for k, a in enumerate(val if isinstance(val, list) else [val]):
                w.writerow([name if not isinstance(val, list) else f"{name}[{k + 1}]", repr(a), units[name]])
    atomic_write(out / "design.csv", buf.getvalue())
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["start", "status", "objective", "iterations", "time_s", "constraint_violation"] +
               [f"x0_{n}" for n in nlp.names] + [f"x_{n}" for n in nlp.names])
    for s in starts:
        w.writerow([s.index, s.status, s.objective, s.iterations, f"{s.time_s:.3f}", s.constraint_violation]
                   + s.x0 + s.x)
    atomic_write(out / "starts.csv", buf.getvalue())
    atomic_write(out / "solve.log", "\n".join(log_lines))
    if result["design"] is not None:
        _figure(out, nlp, np.array(starts[result["best_start"]].x), result)


def _figure(out, nlp, x, result):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    p = nlp.p_of_x(x)
    m = nlp.ev.masses(p)
    sp = nlp.ev.speeds(p)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    ax[0].hist(m, bins=np.linspace(0, np.quantile(m, 0.99), 120), color="0.4")
    ax[0].axvline(np.median(m), color="C3", label=f"M_gm = {np.median(m):.3f} kg")
    ax[0].set_xlabel("maximal reflected mass (kg)")
    ax[0].set_ylabel("poses per bin")
    ax[0].legend()
    vb = np.linspace(0, np.quantile(sp["v_safe"], 0.99), 120)
    ax[1].hist(sp["v_safe"], bins=vb, alpha=0.6, label="ISO safe speed")
    ax[1].hist(sp["achievable"], bins=vb, alpha=0.6, label="achievable (motor limits)")
    ax[1].set_xlabel(f"speed (m/s), {nlp.region.name}")
    ax[1].set_ylabel("poses per bin")
    ax[1].legend()
    fig.suptitle(f"{nlp.problem.name}: optimum over {nlp.sample.n} poses")
    fig.tight_layout()
    tmp = out / ".distribution.png"
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    os.replace(tmp, out / "distribution.png")
