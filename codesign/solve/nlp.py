"""The NLP of one design problem: variables <-> design vector, objective, constraints, one start.

The decision vector z is the problem's variables normalised to [0, 1] by their bounds;
x = lo + z (hi - lo) in SI units; the design vector p = p0 + M x (codesign.model.design).
Workspace metrics enter through callbacks with exact gradients from the compiled evaluator;
the payload-torque requirement is a symbolic constraint of the model.
"""
from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np

from codesign.metric import registry
from codesign.metric.evaluator import WorkspaceEvaluator
from codesign.metric.sampling import draw
from codesign.metric.workspace import design_metrics, reference_M_gm
from codesign.model.arm_model import TORQUE_POSES, ArmModel  # noqa: F401
from codesign.problem import Problem
from codesign.solve.callbacks import MetricCallback
from codesign.solve.result import Start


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

        self._obj = MetricCallback("objective", obj, nx)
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
            for q_ref in m.torque_poses:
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
            cb = MetricCallback("reachable_fraction", frac, nx)
            self._callbacks.append(cb)
            g_list.append(cb(z))
            lbg.append(con.min_reachable_fraction)
            ubg.append(math.inf)
        if con.max_M_gm_kg is not None:
            def mgm(zv):
                v, g = self.metric_value(self.x_of_z(zv), "M_gm_smooth")
                return v / con.max_M_gm_kg, g * span / con.max_M_gm_kg
            cb = MetricCallback("M_gm", mgm, nx)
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
        from scipy.stats import qmc     # imported here: scipy.stats costs ~1 s to import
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
