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

from codesign.infra.display import degrees
from codesign.metric import registry
from codesign.metric.evaluator import WorkspaceEvaluator
from codesign.metric.sampling import draw
from codesign.metric.evaluator_cache import EvaluatorCache
from codesign.metric.workspace import design_metrics
from codesign.model.arm_model import ArmModel
from codesign.problem import Problem
import codesign.solve.ipopt as ipopt
from codesign.solve.callbacks import IterationProgress, MetricCallback
from codesign.solve.result import Start


# The design NLP's IPOPT defaults: a quasi-Newton Hessian (the workspace metrics come with
# exact gradients only), a tight tolerance, and a cap on a start's iterations.
DEFAULT_OPTIONS = {"ipopt.hessian_approximation": "limited-memory", "ipopt.tol": 1e-8, "ipopt.max_iter": 300}

# A warm start from a nearby optimum (the sub-sample solve): start the barrier small and
# keep the start point and its multipliers, so IPOPT does not first push the variables on
# their bounds back into the interior.
WARM_START_OPTIONS = {"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-6,
                      "ipopt.warm_start_bound_push": 1e-9, "ipopt.warm_start_mult_bound_push": 1e-9,
                      "ipopt.warm_start_slack_bound_push": 1e-9}


def _violation(g, lbg, ubg) -> float:
    """Largest violation of lbg <= g <= ubg (0 when there are no constraints)."""
    if not len(lbg):
        return 0.0
    g = np.asarray(g, dtype=float).ravel()
    return float(max(0.0, np.max(np.asarray(lbg) - g), np.max(g - np.asarray(ubg))))


class DesignNLP:
    """The NLP of one problem: variables <-> design vector, objective, constraints."""

    def __init__(self, problem: Problem, sample=None, evaluator=None):
        """sample: a PoseSample instead of the problem's own; evaluator: a WorkspaceEvaluator of
        this problem's model (e.g. another NLP's, `for_sample` of a sub-sample) to reuse."""
        self.problem = problem
        if evaluator is not None:
            self.model, self.sample, self.ev = evaluator.model, evaluator.sample, evaluator
        else:
            self.model = ArmModel(problem.arm, problem.technologies, problem.readings, problem.wrist_delocalised,
                                  catalogue=problem.catalogue)
            self.sample = sample if sample is not None else draw(self.model, problem.sample)
        m = self.model
        self.region = self.model.catalogue.region(problem.objective.region)
        if evaluator is None:
            # the payload in the speed limits of the reading speed_envelope = "pose_torque" only: the
            # task's (kg; centre m, flange axes), else the holding-torque constraint's (at the tool point)
            task = problem.task
            payload = task.payload_kg if task is not None else (problem.constraints.payload_kg or 0.0)
            self.ev = WorkspaceEvaluator(m, self.sample, self.region, problem.objective.smoothing,
                                         payload_kg=float(payload),
                                         payload_com=task.payload_com_m if task is not None else None)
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
                names.append(v.name if v.size == 1 else f"{v.name}[{k + 1}]")     # joints from 1, as printed
            lo.extend(v.lower)
            hi.extend(v.upper)
            x0.extend(v.initial)
        self.M = np.array(cols).T
        self.p0 = p0
        self.lo, self.hi, self.x_init = np.array(lo), np.array(hi), np.array(x0)
        self.names = names
        if problem.task is not None:
            from codesign.solve.task_constraints import TaskRequirement, task_poses
            self.task_requirement = TaskRequirement(m, problem.task)
            self.task_poses = task_poses(problem.task, self.sample, m)
            if problem.task.reach_m is not None and "reach" in names:   # the reach the task keeps
                k = names.index("reach")
                self.lo[k] = max(self.lo[k], problem.task.reach_m)
                self.x_init[k] = max(self.x_init[k], self.lo[k])
        if problem.task_path is not None:            # [path]: codesign.path (cycle_time, max_cycle_time_s)
            from codesign.path.cycle import cycle_for
            self.path_cycle = cycle_for(m, problem.task_path, self.p_of_x(self.x_init))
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
        """(value, gradient wrt x) of a workspace metric (or the [path]'s cycle_time) at x."""
        if (metric or self.metric) == "cycle_time":
            val, g = self.path_cycle.time_and_gradient_or_nan(self.p_of_x(x))
            return val, g @ self.M
        val, g = self.ev.objective(self.p_of_x(x), metric or self.metric, eps or self.eps)
        return val, g @ self.M

    # ---- NLP --------------------------------------------------------------------------
    def build(self, log_file=None, progress=None, warm=False, options=None, stop=None):
        """The IPOPT solver of this NLP. progress: called as progress(iteration, objective
        (objective's unit), constraint violation) from IPOPT's iteration callback; stop: called
        as stop(iteration, scaled objective (minimised), constraint violation), a true answer
        ends the start (User_Requested_Stop); warm: IPOPT
        options for a warm start near a known optimum (solve_from's lam_x0 / lam_g0); options:
        IPOPT options ({"ipopt.tol": ...}) over the defaults (the problem's [solver.ipopt] wins)."""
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
        # [path]: the speed profile's variables beside the design's, one smooth NLP (codesign.path.joint)
        self.joint = joint = None if prob.task_path is None else self._joint_profile(z, p_mx)
        if joint is not None and self.metric == "cycle_time":
            f = self.sign * self.f_scale * joint.time
        self.torque_rows = []
        self.row_info = []          # per constraint row: (name, unit, scale); margin in unit = g * scale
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
            self.row_info += [(f"payload_torque joint {j} at q = {degrees(q)}", "(N m)^2",
                               max(m.arm.rated_torques[j - 1], 1.0) ** 2) for j, q in self.torque_rows]
            ubg += [math.inf] * len(rows)
        if prob.task is not None:               # [task]: codesign.solve.task_constraints
            rows, self.task_labels = self.task_requirement.rows(p_mx, self.task_poses, self.p_of_x(self.x_init))
            self.task_rows = slice(len(lbg), len(lbg) + rows.shape[0])   # where they sit in g (explain)
            g_list.append(rows)
            lbg += [0.0] * rows.shape[0]
            self.row_info += self.task_requirement.row_info(self.task_labels, self.p_of_x(self.x_init))
            ubg += [math.inf] * rows.shape[0]
        if getattr(con, "max_total_mass_kg", None) is not None:   # structure + every actuator <= max
            from codesign.solve.explain import mass_expressions
            s_expr, a_expr = mass_expressions(self.model)
            ftot = ca.Function("total_mass", [self.model.p], [s_expr + sum(a_expr)])
            g_list.append((con.max_total_mass_kg - ftot(p_mx)) / con.max_total_mass_kg)
            lbg.append(0.0)
            ubg.append(math.inf)
            self.row_info.append(("max_total_mass_kg", "kg", con.max_total_mass_kg))
        if con.min_reachable_fraction is not None:
            def frac(zv):
                v, g = self.metric_value(self.x_of_z(zv), "reachable_fraction")
                return v, g * span
            cb = MetricCallback("reachable_fraction", frac, nx)
            self._callbacks.append(cb)
            g_list.append(cb(z))
            lbg.append(con.min_reachable_fraction)
            self.row_info.append(("min_reachable_fraction", "-", 1.0))
            ubg.append(math.inf)
        if con.max_M_gm_kg is not None:
            def mgm(zv):
                v, g = self.metric_value(self.x_of_z(zv), "M_gm_smooth")
                return v / con.max_M_gm_kg, g * span / con.max_M_gm_kg
            cb = MetricCallback("M_gm", mgm, nx)
            self._callbacks.append(cb)
            g_list.append(cb(z))
            lbg.append(-math.inf)
            self.row_info.append(("max_M_gm_kg", "kg", con.max_M_gm_kg))
            ubg.append(1.0)
        if prob.task_path is not None and prob.task_path.max_cycle_time_s is not None:    # the reverse problem
            bound = prob.task_path.max_cycle_time_s

            def cyc(zv):
                v, g = self.metric_value(self.x_of_z(zv), "cycle_time")
                return v / bound, g * span / bound
            cb = MetricCallback("cycle_time", cyc, nx)
            self._callbacks.append(cb)
            g_list.append(cb(z) if joint is None else joint.time / bound)
            lbg.append(-math.inf)
            self.row_info.append(("max_cycle_time_s", "s", bound))
            ubg.append(1.0)
        nlp = {"x": z, "f": f}
        if g_list:
            nlp["g"] = ca.vertcat(*g_list)
        if joint is not None:
            nlp = {"x": ca.vertcat(z, joint.x), "f": f, "g": ca.vertcat(*g_list, joint.g)}
            hess, jac = joint.hessian(nlp["x"], f, g_list, self._callbacks), joint.jacobian(nlp["x"], g_list)
            lbg, ubg = lbg + list(joint.lbg), ubg + list(joint.ubg)
        log = {} if log_file is None else {"ipopt.output_file": str(log_file), "ipopt.file_print_level": 5}
        exact = {} if joint is None else {     # exact second derivatives, assembled cheaply (codesign.path.joint)
            "ipopt.hessian_approximation": "exact", "hess_lag": hess, "jac_g": jac}
        opts = ipopt.options(DEFAULT_OPTIONS, {"ipopt.print_level": prob.solver.print_level}, log,
                             WARM_START_OPTIONS if warm else {}, exact, options, user=prob.solver.ipopt)
        self.options = {k: v for k, v in opts.items() if k.startswith("ipopt.") and "output_file" not in k}
        self.lbg, self.ubg = lbg, ubg
        self._progress = None
        if progress is not None or stop is not None:
            ng = len(lbg)
            report = None if progress is None else (lambda it, f, g: progress(
                it, self.sign * f / self.f_scale, _violation(g, self.lbg, self.ubg)))
            halt = None if stop is None else (lambda it, f, g: stop(it, f, _violation(g, self.lbg, self.ubg)))
            self._progress = IterationProgress(nlp["x"].shape[0], ng, report, stop=halt)
            opts["iteration_callback"] = self._progress
        self.solver = ca.nlpsol("design", "ipopt", nlp, opts)
        return self.solver

    def _joint_profile(self, z, p_mx):
        from codesign.path.joint import JointProfile
        Mz = self.M * (self.hi - self.lo)[None, :]          # dp/dz
        return JointProfile(self.path_cycle, z, p_mx, Mz, self.p_of_x(self.x_init))

    def starts(self):
        """The problem's initial guess, then multistart - 1 seeded Latin-hypercube points (normalised)."""
        s = self.problem.solver
        z_first = np.clip((self.x_init - self.lo) / np.where(self.hi > self.lo, self.hi - self.lo, 1.0), 0, 1)
        return ipopt.start_points(z_first, s.multistart, s.seed)

    @property
    def objective_evaluations(self) -> int:
        """Objective evaluations (distinct points) since the last build."""
        return self._obj.cached.calls

    def solve_from(self, index, z0, lam_x0=None, lam_g0=None) -> Start:
        """One IPOPT run from z0 (normalised variables); lam_x0 / lam_g0: multipliers of a warm
        start (self.last_solution of another run). The raw solution is kept in self.last_solution."""
        t = time.perf_counter()
        if getattr(self, "_progress", None) is not None:
            self._progress.reset()
        kw = {}
        if lam_x0 is not None:
            kw["lam_x0"] = lam_x0
        if lam_g0 is not None and self.lbg:
            kw["lam_g0"] = lam_g0
        lbx, ubx, x0 = 0.0, 1.0, z0
        if getattr(self, "joint", None) is not None:     # the profile: the start design's own TOPP
            lbx, ubx = np.r_[np.zeros(self.nx), self.joint.lbx], np.r_[np.ones(self.nx), self.joint.ubx]
            x0 = np.r_[z0, self.joint.warm_start(self.p_of_x(self.x_of_z(z0)))]
        if getattr(self, "joint", None) is not None:     # a warm start's multipliers of the design part only
            for key, size in (("lam_x0", len(x0)), ("lam_g0", len(self.lbg))):
                if key in kw:
                    kw[key] = np.r_[np.ravel(kw[key]), np.zeros(size - np.size(kw[key]))][:size]
        sol = self.solver(x0=x0, lbx=lbx, ubx=ubx, lbg=self.lbg, ubg=self.ubg, **kw)
        self.last_solution = {k: np.array(v).ravel() for k, v in sol.items()}
        if getattr(self, "joint", None) is not None:     # the design part, as explain() reads it; the profile kept
            for key in ("x", "lam_x"):
                self.last_solution[key + "_with_profile"] = self.last_solution[key]
                self.last_solution[key] = self.last_solution[key][:self.nx]
        self.last_solution["lbg"], self.last_solution["ubg"] = np.array(self.lbg), np.array(self.ubg)
        st = self.solver.stats()
        dt = time.perf_counter() - t
        rs = st.get("return_status", "unknown")
        # IPOPT may end a hair outside the bounds (bound_relax_factor): report the design
        # inside them; the metrics are evaluated at this reported point (DesignNLP.metrics)
        z_ipopt = np.array(sol["x"]).ravel()[:self.nx]
        z = np.clip(z_ipopt, 0.0, 1.0)
        x = self.x_of_z(z)
        viol = _violation(np.array(sol["g"]).ravel(), self.lbg, self.ubg)
        obj = self.sign * float(sol["f"]) / self.f_scale
        if not np.array_equal(z, z_ipopt):   # the objective of the reported (clipped) design, not IPOPT's
            obj = float(self.metric_value(x)[0])
        return Start(index, self.x_of_z(z0).tolist(), ipopt.status_of(rs), rs, obj, x.tolist(),
                     int(st.get("iter_count", -1)), dt, viol)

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
        M_ref = EvaluatorCache(prob.catalogue).reference_M_gm(self.model.arm, prob.readings, prob.sample)
        out = design_metrics(self.ev, p, M_ref, prob.constraints.payload_kg or 0.0)
        out[registry.metric("M_gm_smooth").result_key] = float(self.ev.objective(p, "M_gm_smooth", self.eps)[0])
        if prob.task is not None:
            out["task"] = self.task_requirement.report(p, self.task_poses)
        if prob.task_path is not None:
            out["path"] = self.path_cycle.report(p)[0]
            out["cycle_time_s"] = out["path"]["cycle_time_s"]
            from codesign.path.cycle import hd_100_yardstick     # the cycle's yardstick: HD 100:1, same path
            out["path"].update(hd_100_yardstick(self.model, prob.task_path, self.path_cycle.N, out["cycle_time_s"]))
        if not prob.constraints.motor_speed_limits:
            # speeds under motor limits were not asked for: do not report them
            for k in ("reachable_fraction", "median_reachable_speed_m_s", "median_achievable_safe_speed_m_s"):
                out.pop(k, None)
        return out
