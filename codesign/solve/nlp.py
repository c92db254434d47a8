"""The NLP of one design problem: variables <-> design vector, objective, constraints, one start.

The decision vector z is the problem's variables normalised to [0, 1] by their bounds;
x = lo + z (hi - lo) in SI units; the design vector p = p0 + M x (codesign.model.design).
Workspace metrics enter through callbacks with exact gradients from the compiled evaluator.
The constraint rows are declared blocks (codesign.solve.rows: the payload torque, [task], the
total mass, the metric bounds, the cycle time), stacked by one transcription step in build();
what build made is one record (BuiltNLP), read through properties, never patched from outside.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from codesign.metric import registry
from codesign.metric.evaluator import WorkspaceEvaluator
from codesign.metric.evaluator_cache import EvaluatorCache, load_sample
from codesign.metric.workspace import design_metrics
from codesign.model.arm_model import ArmModel
from codesign.problem import Problem
import codesign.solve.ipopt as ipopt
from codesign.solve.callbacks import IterationProgress, MetricCallback
from codesign.solve.result import Start
from codesign.solve.rows import BUILDERS, RowContext, Transcription, profile_block, transcribe
from codesign.solve.task_constraints import task_poses, task_requirement


# The design NLP's IPOPT defaults: a quasi-Newton Hessian (the workspace metrics come with
# exact gradients only), a tight tolerance, and a cap on a start's iterations.
DEFAULT_OPTIONS = {"ipopt.hessian_approximation": "limited-memory", "ipopt.tol": 1e-8, "ipopt.max_iter": 300}

# The [path] NLP's linear systems (some 11,000 variables and 15,000 rows for the shipped cycle):
# MUMPS's fill-reducing order QAMD (mumps_pivot_order 6) instead of its automatic choice. IPOPT
# orders the KKT matrix once per start (0.02 s with QAMD, 0.5 s automatic) and factorises it every
# iteration: ur5e_cycle_gen2's three starts alternating, a start 3.27 s against 3.77 s, its linear
# solver 0.96 s against 1.39 s (medians of six), the same iterates, the cycle time to 10 digits
# (benchmarks/bench_path.py --pivot, docs/path.md). The TOPP's banded systems gained nothing, and
# keep MUMPS's choice. No iterative refinement step unless a solve's residual asks for one
# (min_refinement_steps 0; IPOPT's default always takes one, a second back solve and residual): the
# same iterations and cycle time (to 1e-15 s), IPOPT's own time a start 3 % to 18 % less (medians of
# nine in three runs; benchmarks/bench_path.py --refinement, docs/path.md).
JOINT_LINEAR_OPTIONS = {"ipopt.mumps_pivot_order": 6, "ipopt.min_refinement_steps": 0}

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


def design_map(layout, problem) -> tuple[np.ndarray, np.ndarray]:
    """(p0, M) of a problem: its design vector p = p0 + M x, with x its variables in SI units, in
    declaration order (each entry of a vector variable in turn), and p0 its fixed parameters."""
    fixed = problem.fixed
    p0 = layout.pack(ratios=fixed.get("gear_ratios"), torques=fixed.get("torques"),
                     reach=fixed.get("reach"), wrist_position=fixed.get("wrist_position"))
    cols = []
    for v in problem.variables:
        for k in range(v.size):
            col = np.zeros(layout.size)
            idx, factor = layout.entry(v.name, k)
            col[idx] = factor
            p0[idx] = 0.0
            cols.append(col)
    return p0, np.array(cols).T.reshape(layout.size, len(cols))


@dataclass(frozen=True)
class BuiltNLP:
    """What DesignNLP.build made: the solver, its rows, and the callbacks it calls."""
    solver: object                 # casadi nlpsol
    transcription: Transcription   # the declared rows, stacked (codesign.solve.rows)
    objective: MetricCallback      # the objective's callback (its .cached.calls: evaluations)
    joint: object                  # codesign.path.joint.JointProfile, or None
    iteration: object              # IterationProgress, or None
    options: dict                  # IPOPT options (without the log file's)


class DesignNLP:
    """The NLP of one problem: variables <-> design vector, objective, constraints."""

    def __init__(self, problem: Problem, sample=None, evaluator=None, f_scale=None, eps=None):
        """sample: a PoseSample instead of the problem's own; evaluator: a WorkspaceEvaluator of
        this problem's model (e.g. another NLP's, `for_sample` of a sub-sample) to reuse; f_scale:
        the objective's scale (default 1 / |objective at the initial guess|; a staged solve's
        sub-sample NLP takes the full one's, so the multipliers carry over); eps: the smoothing
        band of the metrics (default the problem's objective.smoothing)."""
        self.problem = problem
        self.built: BuiltNLP | None = None      # build()
        if evaluator is not None:
            self.model, self.sample, self.ev = evaluator.model, evaluator.sample, evaluator
        else:
            self.model = ArmModel(problem.arm, problem.technologies, problem.readings, problem.wrist_delocalised,
                                  catalogue=problem.catalogue)
            # the sample kept in the cache (sampling.draw's poses, drawn once per arm and settings)
            self.sample = sample if sample is not None else load_sample(self.model.arm, problem.sample)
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
        self.eps = problem.objective.smoothing if eps is None else float(eps)
        # design vector p = p0 + M x (x in SI units of the variables)
        self.p0, self.M = design_map(m.layout, problem)
        lo, hi, x0, names = [], [], [], []
        for v in problem.variables:
            names += [v.name] if v.size == 1 else [f"{v.name}[{k + 1}]" for k in range(v.size)]  # joints from 1
            lo.extend(v.lower)
            hi.extend(v.upper)
            x0.extend(v.initial)
        self.lo, self.hi, self.x_init = np.array(lo), np.array(hi), np.array(x0)
        self.names = names
        self.task_requirement = self.task_poses = self.path_cycle = None
        if problem.task is not None:
            self.task_requirement = task_requirement(m, problem.task)
            self.task_poses = task_poses(problem.task, self.sample, m)
            if problem.task.reach_m is not None and "reach" in names:   # the reach the task keeps
                k = names.index("reach")
                self.lo[k] = max(self.lo[k], problem.task.reach_m)
                self.x_init[k] = max(self.x_init[k], self.lo[k])
        if problem.task_path is not None:            # [path]: codesign.path (cycle_time, max_cycle_time_s)
            # here: path.cycle imports solve.nlp (a cycle)
            from codesign.path.cycle import cycle_for
            self.path_cycle = cycle_for(m, problem.task_path, self.p_of_x(self.x_init))
        self.nx = len(names)
        self.objective_metric = registry.metric(problem.objective.kind)
        self.metric = self.objective_metric.name
        self.sign = self.objective_metric.sign
        # the value alone: a staged solve never asks the full sample's gradient at the initial guess
        self.f_scale = (1.0 / max(abs(self.metric_value_only(self.x_init)), 1e-12) if f_scale is None
                        else float(f_scale))

    # ---- maps ---------------------------------------------------------------------
    def p_of_x(self, x):
        return self.p0 + self.M @ np.asarray(x, dtype=float)

    def x_of_z(self, z):
        return self.lo + np.asarray(z) * (self.hi - self.lo)

    def metric_value(self, x, metric=None, eps=None, evaluator=None):
        """(value, gradient wrt x) of a workspace metric (or the [path]'s cycle_time) at x;
        evaluator: another WorkspaceEvaluator of this model (a sub-sample's) instead of this NLP's."""
        if (metric or self.metric) == "cycle_time":
            val, g = self.path_cycle.time_and_gradient_or_nan(self.p_of_x(x))
            return val, g @ self.M
        val, g = (evaluator or self.ev).objective(self.p_of_x(x), metric or self.metric, eps or self.eps)
        return val, g @ self.M

    def objective_gradient(self, z, eps=None, evaluator=None) -> np.ndarray:
        """Gradient in the normalised variables z of the objective as IPOPT sees it (scaled by f_scale,
        minimised); eps, evaluator: as metric_value's (a sub-sample's band and evaluator)."""
        _, g = self.metric_value(self.x_of_z(z), eps=eps, evaluator=evaluator)
        return self.sign * self.f_scale * g * (self.hi - self.lo)

    @property
    def metric_gradients(self) -> dict:
        """{name: gradient function of z} of the built NLP's metric callbacks (objective and rows):
        the `curvature_from` of another NLP of the same problem on more poses (a staged refine)."""
        return {cb.name(): cb.cached.gradient for cb in self.callbacks if isinstance(cb, MetricCallback)}

    def metric_value_only(self, x, metric=None, eps=None) -> float:
        """metric_value(x, metric, eps)[0] without the gradient's reverse pass (a trial point of
        IPOPT's line search that it then rejects needs no gradient)."""
        if (metric or self.metric) == "cycle_time":
            return self.metric_value(x, metric)[0]
        return self.ev.objective_value(self.p_of_x(x), metric or self.metric, eps or self.eps)

    # ---- NLP --------------------------------------------------------------------------
    def build(self, log_file=None, progress=None, warm=False, options=None, stop=None, curvature_from=None):
        """The IPOPT solver of this NLP. progress: called as progress(iteration, objective
        (objective's unit), constraint violation) from IPOPT's iteration callback; stop: called
        as stop(iteration, scaled objective (minimised), constraint violation), a true answer
        ends the start (User_Requested_Stop); warm: IPOPT
        options for a warm start near a known optimum (solve_from's lam_x0 / lam_g0); options:
        IPOPT options ({"ipopt.tol": ...}) over the defaults (the problem's [solver.ipopt] wins);
        curvature_from: {metric callback name: gradient function of z} on fewer poses (a staged
        solve's sub-sample NLP's `metric_gradients`, or codesign.solve.staged.subsample_curvature)
        whose forward differences give those callbacks' curvature in a [path]'s exact Hessian;
        values and gradients stay this NLP's.
        The rows are the declared blocks of codesign.solve.rows, stacked by its transcribe()."""
        prob = self.problem
        nx = self.nx
        span = self.hi - self.lo
        z = ca.MX.sym("z", nx)

        def obj_value(zv):
            return self.sign * self.f_scale * self.metric_value_only(self.x_of_z(zv))

        # value and gradient each when IPOPT asks: the gradient at the accepted trial point reuses
        # that point's pass over the poses (WorkspaceEvaluator keeps it)
        objective = MetricCallback("objective", None, nx, parts=(obj_value, self.objective_gradient))
        f = objective(z)
        x_mx = ca.DM(self.lo) + z * ca.DM(span)
        p_mx = ca.DM(self.p0) + ca.mtimes(ca.DM(self.M), x_mx)
        # [path]: the speed profile's variables beside the design's, one smooth NLP (codesign.path.joint)
        joint = None if prob.task_path is None else self._joint_profile(z, p_mx)
        if joint is not None and self.metric == "cycle_time":     # its scale a parameter (JointProfile.params)
            f = joint.parameter("objective_scale", self.sign * self.f_scale) * joint.time
        ctx = RowContext(prob, self.model, z, p_mx, span, self.metric_value, self.metric_value_only, self.x_of_z,
                         self.p_of_x(self.x_init), self.task_requirement, self.task_poses, joint)
        blocks = [build_rows(ctx) for build_rows in BUILDERS]
        tr = transcribe(blocks + ([profile_block(joint)] if joint is not None else []))
        nlp = {"x": z, "f": f}
        exact = {}
        if joint is not None:       # exact second derivatives, assembled cheaply (codesign.path.joint)
            nlp["x"], nlp["p"] = ca.vertcat(z, joint.x), joint.params
            metric_cbs = [objective] + [cb for cb in tr.callbacks if isinstance(cb, MetricCallback)]
            design = tr.design_expressions
            # the curvature of a metric on the sub-sample: n + 1 gradient passes per Hessian over its poses
            # instead of the whole sample's (80 % of a refine of ur5e_cycle_pareto_gen2 on 115,232 poses)
            exact = {"ipopt.hessian_approximation": "exact", **JOINT_LINEAR_OPTIONS,
                     "hess_lag": joint.hessian(nlp["x"], f, design, metric_cbs, curvature_from),
                     "jac_g": joint.jacobian(nlp["x"], design)}
        if tr.g is not None:
            nlp["g"] = tr.g
        # file_append: IPOPT opens its log as the solver is built, and a staged solve builds the middle
        # stage's and the refine's solvers before either runs; truncating, the refine wrote over the
        # middle stage's part from the file's start, and solve.log got none of its own
        log = {} if log_file is None else {"ipopt.output_file": str(log_file), "ipopt.file_print_level": 5,
                                           "ipopt.file_append": "yes"}
        opts = ipopt.options(DEFAULT_OPTIONS, {"ipopt.print_level": prob.solver.print_level}, log,
                             WARM_START_OPTIONS if warm else {}, exact, options, user=prob.solver.ipopt)
        lbg, ubg = tr.lbg, tr.ubg
        iteration = None
        if progress is not None or stop is not None:
            report = None if progress is None else (lambda it, f, g: progress(
                it, self.sign * f / self.f_scale, _violation(g, lbg, ubg)))
            halt = None if stop is None else (lambda it, f, g: stop(it, f, _violation(g, lbg, ubg)))
            iteration = IterationProgress(nlp["x"].shape[0], len(lbg), report, stop=halt)
            opts["iteration_callback"] = iteration
        solver = ipopt.nlpsol("design", nlp, opts)
        self.built = BuiltNLP(solver, tr, objective, joint, iteration,
                              {k: v for k, v in opts.items() if k.startswith("ipopt.") and "output_file" not in k})
        return solver

    # what explain, staged and the reports read of the built NLP
    @property
    def transcription(self) -> Transcription:
        return self._built_or_raise().transcription

    @property
    def rows(self) -> tuple:
        """The declared constraint rows (codesign.solve.rows.Row), in g's order."""
        return self.transcription.rows

    @property
    def lbg(self) -> np.ndarray:
        return self.transcription.lbg

    @property
    def ubg(self) -> np.ndarray:
        return self.transcription.ubg

    @property
    def solver(self):
        return self._built_or_raise().solver

    @property
    def options(self) -> dict:
        """The IPOPT options of the last build (without the log file's)."""
        return self._built_or_raise().options

    @property
    def joint(self):
        """The [path]'s speed profile in the NLP (codesign.path.joint.JointProfile), or None."""
        return None if self.built is None else self.built.joint

    @property
    def callbacks(self) -> tuple:
        """Every CasADi callback of the built NLP: the objective's, then the rows'."""
        b = self._built_or_raise()
        return (b.objective,) + b.transcription.callbacks

    def _built_or_raise(self) -> "BuiltNLP":
        if self.built is None:
            raise RuntimeError("DesignNLP.build() has not run")
        return self.built

    def _joint_profile(self, z, p_mx):
        # here: path.joint imports solve.nlp (a cycle)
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
        return self._built_or_raise().objective.cached.calls

    def start_with_profile(self, z0) -> np.ndarray:
        """A [path] NLP's whole start from the normalised design z0: z0 and the start design's own
        time-optimal profile with its lifted values (JointProfile.warm_start), as solve_from starts."""
        return np.r_[z0, self._built_or_raise().joint.warm_start(self.p_of_x(self.x_of_z(z0)))]

    def solve_from(self, index, z0, lam_x0=None, lam_g0=None, stage="full", x0_reported=None,
                   profile0=None, profile_scales0=None) -> Start:
        """One IPOPT run from z0 (normalised variables); lam_x0 / lam_g0: multipliers of a warm
        start (the .solution of another run's Start); stage: the Start's stage (full, presolve,
        refine); x0_reported: the start point the Start reports (SI; default x(z0): a refine
        reports its chain's first point); profile0: with a [path], the profile's variables to start
        from (an earlier solution's "x_with_profile" beyond the design part, with lam_x0 its
        "lam_x_with_profile": a nearby NLP of the same layout, e.g. the next point of a front),
        default the start design's own TOPP profile; profile_scales0: the scales that profile0 is in (that
        solution's "profile_scales": JointProfile.parameter_values() without its PARAMETERS), used as this
        NLP's own for this solve, so that profile0 and its multipliers start where they ended (the scales
        are NLP parameters: any near a start's values condition it alike). IPOPT's raw solution is the
        Start's .solution (with a [path] also "profile_scales", the scales it was solved in)."""
        built = self._built_or_raise()
        t = time.perf_counter()
        if built.iteration is not None:
            built.iteration.reset()
        lbg, ubg, joint = self.lbg, self.ubg, built.joint
        kw = {}
        if lam_x0 is not None:
            kw["lam_x0"] = lam_x0
        if lam_g0 is not None and len(lbg):
            kw["lam_g0"] = lam_g0
        lbx, ubx, x0 = 0.0, 1.0, z0
        if joint is not None:     # the profile: the start design's own TOPP; a warm start's multipliers
            kw["p"] = joint.parameter_values()          # its scales and numbers (JointProfile.params)
            n_scales = len(kw["p"]) - len(joint.PARAMETERS)
            if profile0 is not None and profile_scales0 is not None and np.size(profile_scales0) == n_scales:
                kw["p"][:n_scales] = np.ravel(profile_scales0)
            lbx, ubx = np.r_[np.zeros(self.nx), joint.lbx], np.r_[np.ones(self.nx), joint.ubx]
            x0 = self.start_with_profile(z0) if profile0 is None else np.r_[z0, profile0]
            for key, size in (("lam_x0", len(x0)), ("lam_g0", len(lbg))):    # of the design part only
                if key in kw:
                    kw[key] = np.r_[np.ravel(kw[key]), np.zeros(size - np.size(kw[key]))][:size]
        sol = built.solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **kw)
        raw = {k: np.array(v).ravel() for k, v in sol.items()}
        if joint is not None:     # the design part, as explain() reads it; the profile kept, and its scales
            for key in ("x", "lam_x"):
                raw[key + "_with_profile"] = raw[key]
                raw[key] = raw[key][:self.nx]
            raw["profile_scales"] = np.array(kw["p"][:n_scales])
        raw["lbg"], raw["ubg"] = np.array(lbg), np.array(ubg)
        st = built.solver.stats()
        dt = time.perf_counter() - t
        rs = st.get("return_status", "unknown")
        # IPOPT may end a hair outside the bounds (bound_relax_factor): report the design
        # inside them; the metrics are evaluated at this reported point (DesignNLP.metrics)
        z_ipopt = raw["x"]
        z = np.clip(z_ipopt, 0.0, 1.0)
        x = self.x_of_z(z)
        viol = _violation(raw["g"], lbg, ubg)
        obj = self.sign * float(sol["f"]) / self.f_scale
        if not np.array_equal(z, z_ipopt):   # the objective of the reported (clipped) design, not IPOPT's
            obj = float(self.metric_value_only(x))          # (its value: no reverse pass over the poses)
        x0_si = self.x_of_z(z0).tolist() if x0_reported is None else list(x0_reported)
        return Start(index, x0_si, ipopt.status_of(rs), rs, obj, x.tolist(), int(st.get("iter_count", -1)), dt,
                     viol, stage=stage, solution=raw)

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
        out[registry.metric("M_gm_smooth").result_key] = float(self.ev.objective_value(p, "M_gm_smooth", self.eps))
        if prob.task is not None:
            out["task"] = self.task_requirement.report(p, self.task_poses)
        if prob.task_path is not None:
            out["path"] = self.path_cycle.report(p)[0]
            out["cycle_time_s"] = out["path"]["cycle_time_s"]
            # here: path.cycle imports solve.nlp (a cycle)
            from codesign.path.cycle import hd_100_yardstick     # the cycle's yardstick: HD 100:1, same path
            out["path"].update(hd_100_yardstick(self.model, prob.task_path, self.path_cycle.N, out["cycle_time_s"]))
        if not prob.constraints.motor_speed_limits:
            # speeds under motor limits were not asked for: do not report them
            for k in ("reachable_fraction", "median_reachable_speed_m_s", "median_achievable_safe_speed_m_s"):
                out.pop(k, None)
        return out
