"""NLP rows of a problem's [task] (codesign.problem.task): torque and speed the task requires.

At every task pose q_k and joint j (codesign.model.dynamics for the torque):

* peak torque: T_j >= a |r_j(q_k)| + |g_j(q_k)|, the worst-direction torque of an end-effector
  acceleration a with the payload (the rated torque T_j is the actuator's peak output torque);
* continuous torque: T_j / OL_j >= |g_j(q)| at the task poses and at the stretched
  reference poses (TORQUE_POSES): the arm holds the payload still indefinitely. OL_j =
  max(OL_m, OL_g) of the joint's technology (the paper's Table 1 overload factors: motor
  and gearing both sized at rated torque / OL);
* speed (with speed_m_s): w_j(p) >= v |G_j(q_k)|, where w_j is the joint speed limit from the
  motor (codesign.model.speed_limits) and G = J^-1[:, 0:3] (joint rates per unit
  end-effector velocity): every direction of end-effector speed v is reachable;
* peak torque at speed (with speed_m_s): T_j f(w_m,j) >= a |r_j| + |g_j + v^2 mid_j| + v^2 half_j,
  the worst-direction torque of the acceleration a while the tool already moves at v in any
  direction, velocity (Coriolis, centripetal) terms included (codesign.model.dynamics), with f
  the motor's torque-speed envelope (codesign.model.motor_envelope) at the motor speed of
  joint rate v |G_j|. The directions of acceleration, of velocity and of the fastest joint
  rate are each the worst one, independently: a bound that holds for every motion.

The payload (mass, inertia about its centre, centre offset from the tool point in flange
axes) enters the mass matrix, the velocity terms and gravity.

Every margin is divided by a reference (the arm's rated torque, or the joint speed limit
at the initial design). With `share = 1` there is one row per task pose, >= 0: the
requirement holds at every task pose (the exact maximum over poses). With `share < 1`
each requirement and joint gets one row, t - h >= 0, where t is the smooth lower
(1 - share)-quantile of its K normalised margins over the task poses
(codesign.metric.smoothing.smooth_quantile, bandwidth h = SHARE_BANDWIDTH, exact
gradient): since at most (1 - share) K margins lie below t - h, the requirement holds
exactly at no fewer than share K task poses, so a few near-singular poses (where the
worst-direction torque grows without bound) cannot make a design infeasible. The
continuous torque at the stretched reference poses always holds exactly.

Task poses (task_poses): the declared ones, else n_poses poses of their own seeded
Latin-hypercube draw over the problem's sample ranges and |det J| filter
(TASK_DRAW_FACTOR n_poses raw poses, the first n_poses kept), so they do not change with
the sample size (`--samples`).

Evaluation: the NLP's rows run as compiled C (TaskRequirement.compiled_rows: the margins and
their Jacobian in p, generated from the same SX expressions, with the task's numbers (payload,
acceleration, speed) and the references as inputs, so one library per model serves every task
and every point of a Pareto front; content-keyed in $CODESIGN_CACHE, codesign.codegen.batch).
The first build costs a compile (9 s at -Og for problems/default.toml on 2 cores; codegen.build.SERIAL_FLAGS); without
a C compiler the rows run in CasADi's SX virtual machine (the former path), with a warning.
"""
from __future__ import annotations

import dataclasses
import sys
import weakref

import casadi as ca
import numpy as np

from codesign.codegen.batch import BatchFunction
from codesign.codegen.build import SERIAL_FLAGS, CompilerError
from codesign.errors import InputError
from codesign.infra.cache import digest
from codesign.infra.provenance import code_fingerprint
from codesign.metric.evaluator_cache import load_sample
from codesign.metric.sampling import arm_key
from codesign.metric.compiled_quantiles import smooth_quantile_rows
from codesign.solve.callbacks import VectorCallback
from codesign.model.arm_model import TORQUE_POSES
from codesign.model.dynamics import Dynamics, right_inverse, smooth_abs
from codesign.model.motor_envelope import motor_speed, torque_fraction
from codesign.model.speed_limits import joint_speed_limits, pose_speed_limits


def overload_factors(model) -> np.ndarray:
    """OL_j = max(OL_m, OL_g) per joint (-): rated (peak) torque over continuous torque."""
    return np.array([max(t.mass["OL_m"], t.mass["OL_g"]) for t in model.technology_records])


_MARGIN_JAC = weakref.WeakKeyDictionary()   # model -> {repr(task): margin Jacobian, "compiled": the rows' C}
SHARE_BANDWIDTH = 0.02     # h of the share rows, in units of the row's reference (2 % of a rated torque)
TASK_DRAW_FACTOR = 4       # raw poses per task pose of the task's own draw (about 70 % pass the filter)


def task_poses(task, sample, model=None) -> np.ndarray:
    """(K, n) task poses (rad): the declared ones, or task.n_poses poses of their own seeded
    draw with sample.spec's seed, ranges and |det J| filter on `model`'s arm (independent of
    sample.spec.n_raw). Without a model, the sample's first n_poses (the former default)."""
    if task.poses_rad is not None:
        return np.array(task.poses_rad, dtype=float)
    if model is None:
        return np.array(sample.q[:task.n_poses], dtype=float)
    n_raw = TASK_DRAW_FACTOR * task.n_poses
    for _ in range(8):               # a narrow workspace keeps fewer poses: draw more
        try:
            q = load_sample(model.arm, dataclasses.replace(sample.spec, n_raw=n_raw), for_median=False).q
        except InputError:
            q = np.empty((0, model.n))
        if q.shape[0] >= task.n_poses:
            return np.array(q[:task.n_poses], dtype=float)
        n_raw *= 4
    raise InputError(f"[task]: only {q.shape[0]} of {n_raw // 4} raw task poses pass the |det J| filter, "
                     f"{task.n_poses} needed; declare task.poses_deg or lower sample.det_threshold")


_REQUIREMENTS = weakref.WeakKeyDictionary()   # model -> {repr(task): TaskRequirement}


def task_requirement(model, task) -> "TaskRequirement":
    """The TaskRequirement of a model and task, one per pair in this process: a staged solve's
    sub-sample and full-sample NLPs share one model and task (building one takes a quarter second)."""
    shared = _REQUIREMENTS.setdefault(model, {})
    key = repr(task)
    if key not in shared:
        shared[key] = TaskRequirement(model, task)
    return shared[key]


def theta_values(task) -> np.ndarray:
    """The task's numbers in TaskRequirement.theta's order: payload (kg), its principal inertia
    (kg m^2), its centre (m), the acceleration (m/s^2) and, with a speed requirement, the speed (m/s)."""
    return np.array([task.payload_kg, *task.payload_inertia_kg_m2, *task.payload_com_m, task.acceleration_m_s2,
                     *([] if task.speed_m_s is None else [task.speed_m_s])], dtype=float)


class TaskRequirement:
    """Per-pose requirement functions of one model and task (SX in q and p)."""

    def __init__(self, model, task):
        self.model, self.task = model, task
        dyn = Dynamics(model)
        m = model
        v = task.speed_m_s
        # Every expression is built once with the task's numbers as symbols (theta: payload mass kg,
        # principal inertia kg m^2, centre m, acceleration m/s^2, speed m/s), so that the compiled rows
        # take them as inputs (one library for every task on a model: a Pareto front varies them);
        # the numeric functions below substitute self.theta_values for them.
        I_diag, a_s = ca.SX.sym("I_diag", 3), ca.SX.sym("a")
        v_s = None if v is None else ca.SX.sym("v")
        self.theta = ca.vertcat(dyn.m_pl, I_diag, dyn.c_pl, a_s, *([] if v is None else [v_s]))
        self.theta_values = theta_values(task)
        r, g, Q = dyn.task_terms(velocity=v is not None)
        peak, _, _ = Dynamics.requirement(a_s, None, r, g, Q)
        cont = smooth_abs(g)
        G = right_inverse(m.J)[:, :3]
        rate = ca.sqrt(ca.sum2(G * G) + 1e-12)      # rad/s per m/s of end-effector speed, worst direction
        outs, names = [peak, cont, rate], ["peak", "cont", "rate"]
        if v is not None:                           # the acceleration delivered while moving at v
            peak_v, mid, half = Dynamics.requirement(a_s, v_s, r, g, Q)
            outs += [peak_v, ca.fabs(mid) + half]
            names += ["peak_at_speed", "velocity"]
        ratios, torques, _, _ = model.layout.split(m.p)
        v0 = 0.0 if v is None else v_s
        frac = ca.vertcat(*[torque_fraction(m.catalogue.motor_of(t), motor_speed(t, ratios[j], v0 * rate[j]))
                            for j, t in enumerate(m.technology_records)])
        # reading speed_envelope = "pose_torque": each task pose has its own joint speed limit, at the
        # envelope speed of the share of T_j that holds the arm and the task's payload there
        self.pose_limits = m.readings.speed_envelope == "pose_torque"
        envelope = "no_load" if self.pose_limits else m.readings.speed_envelope   # no_load: the reference
        w = joint_speed_limits(m, envelope)
        self.f_design = ca.Function("task_design", [m.p], [torques, w], ["p"], ["T", "w"])
        self.OL = overload_factors(model)
        # every per-pose quantity the report reads, stacked: [peak, cont, rate, (peak_at_speed, velocity,)
        # (pose speed limit,) fraction]
        parts = list(outs)
        self._w_index = None
        w_pose = w
        if self.pose_limits:
            self._w_index = len(parts)
            w_pose = pose_speed_limits(m, dyn.m_pl, dyn.c_pl)
            parts.append(w_pose)
        parts.append(frac)
        self.n_stack = len(parts)
        # The margins of one pose, the rows' only symbolic statement: kind by kind (self.kinds),
        # joint by joint, each over its reference (inv_ref: 1 / (N m) or 1 / (rad/s), per entry)
        raw = [torques - peak, torques / ca.DM(self.OL) - cont]
        self.kinds = ["peak_torque", "continuous_torque"]
        if v is not None:
            raw += [w_pose - v_s * rate, torques * frac - peak_v]
            self.kinds += ["speed", "peak_torque_at_speed"]
        self.n_margin = len(raw) * m.n
        self._inv_ref = ca.SX.sym("inv_ref", self.n_margin)
        exprs = [ca.vertcat(*outs), cont, frac, ca.vertcat(*parts), ca.vertcat(*raw) * self._inv_ref]
        # the payload's inertia about its centre is diagonal in flange axes (its principal moments)
        exprs = ca.substitute(exprs, [ca.vec(dyn.I_pl)], [ca.vec(ca.densify(ca.diag(I_diag)))])
        self._margin_theta = exprs[-1]                 # the compiled rows' source (task numbers symbolic)
        self._cont_theta = exprs[1]
        self._f_rows_theta = None                      # row_values of another task's numbers: built on first use
        need, cont, frac, stack, self._margin = ca.substitute(exprs, [self.theta], [ca.DM(self.theta_values)])
        self.f = ca.Function("task_need", [m.q, m.p], ca.vertsplit(need, [k * m.n for k in range(len(outs) + 1)]),
                             ["q", "p"], names)
        self.f_gravity = ca.Function("task_gravity", [m.q, m.p], [cont], ["q", "p"], ["cont"])
        self.f_envelope = ca.Function("task_envelope", [m.q, m.p], [frac], ["q", "p"], ["fraction"])
        self._f_stack = ca.Function("task_stack", [m.q, m.p], [stack])
        # common subexpressions merged: the SX virtual machine then runs 35 % fewer instructions
        self._f_margin = ca.Function("task_margin", [m.q, m.p, self._inv_ref], [self._margin], {"cse": True})
        self._f_margin_jac = None                  # built on first use (seconds): the NLP's callback only

    def _margin_jac(self):
        """The margins and their Jacobian in p, one per model and task: a staged solve's sub-sample
        and full-sample NLPs share it (building it takes seconds). The SX path of the rows (no C
        compiler); the compiled one is compiled_rows()."""
        if self._f_margin_jac is None:
            m, key = self.model, repr(self.task)
            shared = _MARGIN_JAC.setdefault(m, {})
            if key not in shared:
                shared[key] = ca.Function("task_margin_jac", [m.q, m.p, self._inv_ref],
                                          [self._margin, ca.jacobian(self._margin, m.p)], {"cse": True})
            self._f_margin_jac = shared[key]
        return self._f_margin_jac

    def _rows_function(self) -> ca.Function:
        """task_rows(q, [p; theta; inv_ref]) -> [margins; their Jacobian in p, row by row] (dense,
        R + R n_design per pose): the C source of compiled_rows, from the same expressions."""
        m = self.model
        M = self._margin_theta
        jac = ca.jacobian(M, m.p)                                    # R x n_design
        return ca.Function("task_rows", [m.q, ca.vertcat(m.p, self.theta, self._inv_ref)],
                           [ca.densify(ca.vertcat(M, ca.vec(jac.T)))], ["q", "c"], ["o"], {"cse": True})

    def _rows_key(self) -> str:
        """Everything the compiled rows depend on, without the symbolic model: the arm's files, the
        technologies (the catalogue's content), the readings, the wrist, whether the task has a
        speed (the rows' kinds), the package's code; not the task's numbers (inputs)."""
        m = self.model
        return digest("task_rows", arm_key(m.arm), m.technologies, repr(m.technology_records), m.catalogue.key,
                      repr(m.readings), m.wrist_delocalised, self.task.speed_m_s is not None, self.kinds,
                      code_fingerprint(("records", "model", "codegen", "solve/task_constraints.py")))

    def compiled_rows(self):
        """The compiled rows (codegen.batch.BatchFunction of _rows_function), one library per model
        and kinds of rows, found through the cache; None without a usable C compiler (the rows then
        run in CasADi's SX virtual machine, 14x slower for the UR5e's, with a one-line warning)."""
        shared = _MARGIN_JAC.setdefault(self.model, {})
        kind = ("compiled", self.task.speed_m_s is not None)         # the task's numbers are inputs
        if kind not in shared:
            try:
                shared[kind] = BatchFunction.find("task_rows", self._rows_key(), self._rows_function,
                                                  flags=SERIAL_FLAGS)
            except CompilerError as exc:
                print(f"codesign: warning: the [task] rows run uncompiled (slower): {exc}".splitlines()[0],
                      file=sys.stderr)
                shared[kind] = None
        return shared[kind]

    def inv_reference(self, p_init) -> np.ndarray:
        """1 / reference of every margin entry of a pose: the arm's rated torque (N m, at least 1),
        or the joint speed limit at the initial design (rad/s) for the speed margins."""
        T_ref = np.maximum(np.array(self.model.arm.rated_torques, dtype=float), 1.0)
        w_ref = np.maximum(np.array(self.f_design(p_init)[1]).ravel(), 1e-9)
        return 1.0 / np.concatenate([w_ref if k == "speed" else T_ref for k in self.kinds])

    def stacked(self, p, poses):
        """The stacked per-pose quantities at a numeric design p, each an (n, K) matrix at the K task poses."""
        n, K = self.model.n, len(poses)
        block = np.array(self._f_stack.map(K)(ca.DM(np.asarray(poses, dtype=float).T), ca.DM(p)))
        return [block[i * n:(i + 1) * n, :] for i in range(self.n_stack)]

    def margin_matrix(self, p, poses, p_init):
        """(R, K) normalised margins (rows: self.kinds then joints; columns: task poses), MX for an MX p
        (CasADi's own AD through the map), numbers for a numeric p."""
        Q = ca.DM(np.asarray(poses, dtype=float).T)
        out = self._f_margin.map(len(poses))(Q, p, ca.DM(self.inv_reference(p_init)))
        return out if isinstance(p, ca.MX) else np.array(out)

    def rows(self, p, poses, p_init):
        """(margins >= 0 (MX in p), their labels (kind, joint 1..n, pose index, or "share"), the
        callbacks the margins call, to keep alive with the NLP): one callback for all the task-pose
        rows (one pass over the task poses per design, one Jacobian), then the stretched poses' exact rows."""
        n = self.model.n
        cb = _TaskRowsCallback(self, poses, p_init)
        if self.task.share < 1:
            labels = [(kind, j + 1, "share") for kind in self.kinds for j in range(n)]
        else:
            labels = [(kind, j + 1, k) for k in range(len(poses)) for kind in self.kinds for j in range(n)]
        out_st, labels_st = self._stretched_rows(p)
        return ca.vertcat(cb.callback(p), out_st), labels + labels_st, (cb.callback,)

    def _stretched_rows(self, p, gravity=None):
        """Holding the payload stretched out (TORQUE_POSES, singular: gravity only), exact rows.
        gravity(q, p): the continuous torque at pose q (default self.f_gravity, the task's numbers in it)."""
        gravity = gravity or self.f_gravity
        T, _ = self.f_design(p)
        T_ref = np.maximum(np.array(self.model.arm.rated_torques, dtype=float), 1.0)
        out, labels = [], []
        for k, qr in enumerate(TORQUE_POSES):
            out.append((T / self.OL - gravity(ca.DM(np.asarray(qr)), p)) / T_ref)
            labels += [("continuous_torque", j + 1, f"stretched{k}") for j in range(self.model.n)]
        return ca.vertcat(*out), labels

    def margins(self, p, poses, p_init) -> dict:
        """{kind: (n, K) normalised margins (MX or numbers in p)} at the K task poses."""
        M, n = self.margin_matrix(p, poses, p_init), self.model.n
        return {kind: M[i * n:(i + 1) * n, :] for i, kind in enumerate(self.kinds)}

    def row_values(self, p, poses, p_init, task=None) -> np.ndarray:
        """The rows of rows() at a numeric design p (their NLP values). task: another task of the
        same kinds of rows (this one's with a requirement moved, as explain's prices move it): its
        rows from the same expressions with its numbers as inputs, as a TaskRequirement of it
        would give them, without building one (a quarter of a second each)."""
        p = np.asarray(p, dtype=float)
        if task is None:
            M = self.margin_matrix(ca.DM(p), poses, p_init)
            st = np.array(ca.Function("st", [self.model.p], [self._stretched_rows(self.model.p)[0]])(p)).ravel()
        else:
            if (task.speed_m_s is None) != (self.task.speed_m_s is None):
                raise ValueError("row_values: the task's rows are of other kinds (a speed requirement added or removed)")
            margin, stretched = self._rows_theta()
            theta = ca.DM(theta_values(task))
            Q = ca.DM(np.asarray(poses, dtype=float).T)
            M = np.array(margin.map(len(poses))(Q, p, ca.DM(self.inv_reference(p_init)), theta))
            st = np.array(stretched(p, theta)).ravel()
        share = self.task.share if task is None else task.share
        if share < 1:
            t, _ = smooth_quantile_rows(M, 1.0 - share, SHARE_BANDWIDTH)
            vals = t - SHARE_BANDWIDTH
        else:
            vals = M.T.ravel()                        # pose-major, as the rows' labels
        return np.concatenate([vals, st])

    def _rows_theta(self):
        """(margins (q, p, inv_ref, theta), stretched rows (p, theta)): the rows with the task's
        numbers theta as inputs, built once."""
        if self._f_rows_theta is None:
            m = self.model
            f_cont = ca.Function("task_gravity_theta", [m.q, m.p, self.theta], [self._cont_theta])
            st, _ = self._stretched_rows(m.p, lambda q, p: f_cont(q, p, self.theta))
            self._f_rows_theta = (ca.Function("task_margin_theta", [m.q, m.p, self._inv_ref, self.theta],
                                              [self._margin_theta]),
                                  ca.Function("task_stretched_theta", [m.p, self.theta], [st]))
        return self._f_rows_theta

    def row_info(self, labels, p_init):
        """(name, unit, scale) of each row of rows(): margin in its unit = row value * scale."""
        T_ref = np.maximum(np.array(self.model.arm.rated_torques, dtype=float), 1.0)
        w_ref = np.maximum(np.array(self.f_design(p_init)[1]).ravel(), 1e-9)
        out = []
        for kind, j, k in labels:
            unit, scale = ("rad/s", w_ref[j - 1]) if kind == "speed" else ("N m", T_ref[j - 1])
            where = (f"in {100 * self.task.share:.3g} % of the task poses (smooth quantile minus its "
                     f"bandwidth)" if k == "share" else f"at task pose {k + 1}" if isinstance(k, int)
                     else f"at stretched pose {int(k[len('stretched'):]) + 1}")
            out.append((f"task {kind} joint {j} {where}", unit, scale))
        return out

    def report(self, p, poses) -> dict:
        """The requirement and the design's capacity (N m, rad/s), worst over the task poses."""
        stacked = self.stacked(ca.DM(p), poses)
        S = [np.array(b) for b in stacked]                               # (n, K) each
        peak, cont, rate = (S[i].max(axis=1) for i in range(3))
        cont_st = np.max([np.array(self.f_gravity(q, p)).ravel() for q in TORQUE_POSES], axis=0)
        T, w = (np.array(v).ravel() for v in self.f_design(p))
        out = {"payload_kg": self.task.payload_kg, "acceleration_m_s2": self.task.acceleration_m_s2,
               "speed_m_s": self.task.speed_m_s, "n_task_poses": int(len(poses)),
               "peak_torque_required_N_m": peak.tolist(), "rated_torque_N_m": T.tolist(),
               "continuous_torque_required_N_m": np.maximum(cont, cont_st).tolist(),
               "continuous_torque_N_m": (T / self.OL).tolist(), "overload_factor": self.OL.tolist()}
        if self.task.speed_m_s is not None:
            out["peak_torque_at_speed_required_N_m"] = S[3].max(axis=1).tolist()
            out["velocity_torque_N_m"] = S[4].max(axis=1).tolist()
            out["joint_speed_required_rad_s"] = (self.task.speed_m_s * rate).tolist()
            w_k = S[self._w_index] if self.pose_limits else w[:, None]
            # the smallest limit minus requirement over the task poses (pose by pose under pose_torque)
            out["joint_speed_margin_min_rad_s"] = np.min(w_k - self.task.speed_m_s * S[2], axis=1).tolist()
            out["joint_speed_limit_rad_s"] = np.min(w_k, axis=1).tolist()   # pose_torque: the slowest pose's
            out["torque_fraction_at_speed_min"] = S[-1].min(axis=1).tolist()
        # share of the task poses where every requirement of the joint holds (to 1e-6 of its reference)
        ok = np.all([M >= -1e-6 for M in self.margins(ca.DM(p), poses, p).values()], axis=0)
        out["share"] = self.task.share
        out["share_of_task_poses_met"] = np.mean(ok, axis=1).tolist()
        return out


class _TaskRowsCallback:
    """The task-pose rows of one NLP as one callback of p (VectorCallback, value and Jacobian once per
    design): one pass over the task poses for the margins and their Jacobian in p (compiled C,
    TaskRequirement.compiled_rows, or the SX virtual machine without a compiler), then with
    share < 1 the smooth quantiles of all rows at once (dt/dp = sum_k w_rk dM_rk/dp: the quantile's
    weights on the per-pose Jacobians), with share = 1 the per-pose margins themselves, pose-major.
    Value and Jacobian come together: IPOPT asks for the Jacobian at most trial points it evaluates,
    and one pass for both costs less than a value pass then a Jacobian pass.
    compiled: None (the compiled rows if a compiler is there), False (the SX path), True (compiled)."""

    def __init__(self, req, poses, p_init, compiled=None):
        self.K, self.R, self.npar = len(poses), req.n_margin, req.model.n_design
        self.share = req.task.share
        self.poses = np.ascontiguousarray(poses, dtype=float)
        inv_ref = req.inv_reference(p_init)
        self.lib = req.compiled_rows() if compiled is not False else None
        if compiled and self.lib is None:
            raise CompilerError("the compiled [task] rows need a C compiler")
        if self.lib is not None:
            # c = [p; task numbers; inv_ref]: only p changes from one call to the next
            self.c = np.concatenate([np.zeros(self.npar), req.theta_values, inv_ref])
        else:
            self.Q, self.inv_ref = ca.DM(self.poses.T), ca.DM(inv_ref)
            self.fj = req._margin_jac().map(self.K)
        ny = self.R if self.share < 1 else self.R * self.K
        self.callback = VectorCallback("task_rows", self.rows_and_jacobian, self.npar, ny)

    def margins_and_jacobian(self, p):
        """(M (R, K): the margins, J (K, R, npar): pose k's Jacobian in p) at p."""
        if self.lib is not None:
            self.c[:self.npar] = p
            O = self.lib(self.poses, self.c)                     # (K, R + R npar), row by row per pose
            return O[:, :self.R].T, O[:, self.R:].reshape(self.K, self.R, self.npar)
        M, J = self.fj(self.Q, p, self.inv_ref)
        # the map puts pose k's Jacobian in columns k npar ...
        return np.array(M), np.array(J).reshape(self.R, self.K, self.npar).transpose(1, 0, 2)

    def rows_and_jacobian(self, p):
        """(values, Jacobian (rows x npar)) at p."""
        M, J = self.margins_and_jacobian(p)
        if self.share < 1:
            t, W = smooth_quantile_rows(M, 1.0 - self.share, SHARE_BANDWIDTH)
            return t - SHARE_BANDWIDTH, np.einsum("rk,krp->rp", W, J)
        return M.T.ravel(), J.reshape(self.K * self.R, self.npar)
