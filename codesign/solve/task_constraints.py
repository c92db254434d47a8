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
* peak torque at speed (with speed_m_s): T_j f(w_m,j) >= a |r_j| + |g_j|, with f the motor's
  torque-speed envelope (codesign.model.motor_envelope) at the motor speed of joint rate
  v |G_j|: the acceleration is delivered while the tool already moves at v.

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
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from codesign.metric.smoothing import smooth_quantile
from codesign.model.arm_model import TORQUE_POSES
from codesign.model.dynamics import Dynamics
from codesign.model.motor_envelope import motor_speed, torque_fraction
from codesign.model.speed_limits import joint_speed_limit


def overload_factors(model) -> np.ndarray:
    """OL_j = max(OL_m, OL_g) per joint (-): rated (peak) torque over continuous torque."""
    return np.array([max(t.mass["OL_m"], t.mass["OL_g"]) for t in model.technology_records])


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
    import dataclasses
    from codesign.errors import InputError
    from codesign.metric.sampling import draw
    n_raw = TASK_DRAW_FACTOR * task.n_poses
    for _ in range(8):               # a narrow workspace keeps fewer poses: draw more
        try:
            q = draw(model, dataclasses.replace(sample.spec, n_raw=n_raw)).q
        except InputError:
            q = np.empty((0, model.n))
        if q.shape[0] >= task.n_poses:
            return np.array(q[:task.n_poses], dtype=float)
        n_raw *= 4
    raise InputError(f"[task]: only {q.shape[0]} of {n_raw // 4} raw task poses pass the |det J| filter, "
                     f"{task.n_poses} needed; declare task.poses_deg or lower sample.det_threshold")


def quantile_row(name, margins, share, h=SHARE_BANDWIDTH):
    """(row MX, callback): smooth lower (1 - share)-quantile of the K margins (MX, K x 1) minus h."""
    from codesign.solve.callbacks import MetricCallback
    K = margins.shape[0]

    def fun(y):
        t, g = smooth_quantile(y, 1.0 - share, h)
        return t - h, g
    cb = MetricCallback(name, fun, K)
    return cb(margins), cb


class TaskRequirement:
    """Per-pose requirement functions of one model and task (SX in q and p)."""

    def __init__(self, model, task):
        self.model, self.task = model, task
        dyn = Dynamics(model)
        m = model
        I_pl = ca.DM(np.diag(task.payload_inertia_kg_m2))
        A = ca.substitute(dyn.A_total, ca.vertcat(dyn.m_pl, ca.vec(dyn.I_pl)),
                          ca.vertcat(task.payload_kg, ca.vec(I_pl)))
        g = ca.substitute(dyn.g, dyn.m_pl, task.payload_kg)
        G = ca.solve(m.J, ca.SX.eye(6)[:, :3])
        r = A @ G
        d2 = 1e-12
        peak = task.acceleration_m_s2 * ca.sqrt(ca.sum2(r * r) + d2) + ca.sqrt(g * g + d2)
        cont = ca.sqrt(g * g + d2)
        rate = ca.sqrt(ca.sum2(G * G) + d2)          # rad/s per m/s of end-effector speed, worst direction
        self.f = ca.Function("task_need", [m.q, m.p], [peak, cont, rate], ["q", "p"], ["peak", "cont", "rate"])
        ratios, torques, _, _ = model.layout.split(m.p)
        v = task.speed_m_s or 0.0
        frac = ca.vertcat(*[torque_fraction(m.catalogue.motor_of(t), motor_speed(t, ratios[j], v * rate[j]))
                            for j, t in enumerate(m.technology_records)])
        self.f_envelope = ca.Function("task_envelope", [m.q, m.p], [frac], ["q", "p"], ["fraction"])
        w = ca.vertcat(*[joint_speed_limit(t, ratios[j], m.arm.joints[j].max_speed, m.readings.speed_cap,
                                           m.catalogue, m.readings.speed_envelope) for j, t in enumerate(m.technology_records)])
        self.f_design = ca.Function("task_design", [m.p], [torques, w], ["p"], ["T", "w"])
        self.OL = overload_factors(model)
        self._callbacks = []                       # the share rows' callbacks, kept alive with the NLP

    def rows(self, p, poses, p_init):
        """Margins >= 0 (MX in p) and their labels (kind, joint 1..n, pose index, or "share")."""
        if self.task.share < 1:
            return self._share_rows(p, poses, p_init)
        T, w = self.f_design(p)
        n = self.model.n
        T_ref = np.maximum(np.array(self.model.arm.rated_torques, dtype=float), 1.0)
        w_ref = np.maximum(np.array(self.f_design(p_init)[1]).ravel(), 1e-9)
        out, labels = [], []
        for k, q in enumerate(list(poses) + [np.asarray(qr) for qr in TORQUE_POSES]):
            peak, cont, rate = self.f(ca.DM(q), p)
            static_only = k >= len(poses)              # the stretched poses are singular: gravity only
            if not static_only:
                out.append((T - peak) / T_ref)
                labels += [("peak_torque", j + 1, k) for j in range(n)]
            out.append((T / self.OL - cont) / T_ref)
            labels += [("continuous_torque", j + 1, k if not static_only else f"stretched{k - len(poses)}")
                       for j in range(n)]
            if self.task.speed_m_s is not None and not static_only:
                out.append((w - self.task.speed_m_s * rate) / w_ref)
                labels += [("speed", j + 1, k) for j in range(n)]
                out.append((T * self.f_envelope(ca.DM(q), p) - peak) / T_ref)
                labels += [("peak_torque_at_speed", j + 1, k) for j in range(n)]
        return ca.vertcat(*out), labels

    def margins(self, p, poses, p_init) -> dict:
        """{kind: (n, K) normalised margins (MX or DM in p)} at the K task poses."""
        K = len(poses)
        T, w = self.f_design(p)
        T_ref = ca.DM(np.maximum(np.array(self.model.arm.rated_torques, dtype=float), 1.0))
        w_ref = ca.DM(np.maximum(np.array(self.f_design(p_init)[1]).ravel(), 1e-9))
        Q = ca.DM(np.asarray(poses, dtype=float).T)
        peak, cont, rate = self.f.map(K)(Q, p)
        rep = lambda v: ca.repmat(v, 1, K)          # noqa: E731
        out = {"peak_torque": (rep(T) - peak) / rep(T_ref),
               "continuous_torque": (rep(T / self.OL) - cont) / rep(T_ref)}
        if self.task.speed_m_s is not None:
            out["speed"] = (rep(w) - self.task.speed_m_s * rate) / rep(w_ref)
            out["peak_torque_at_speed"] = (rep(T) * self.f_envelope.map(K)(Q, p) - peak) / rep(T_ref)
        return out

    def _share_rows(self, p, poses, p_init):
        out, labels = [], []
        for kind, M in self.margins(p, poses, p_init).items():
            for j in range(self.model.n):
                row, cb = quantile_row(f"task_{kind}_{j + 1}", M[j, :].T, self.task.share)
                self._callbacks.append(cb)
                out.append(row)
                labels.append((kind, j + 1, "share"))
        T, _ = self.f_design(p)
        T_ref = np.maximum(np.array(self.model.arm.rated_torques, dtype=float), 1.0)
        for k, qr in enumerate(TORQUE_POSES):            # holding the payload stretched out: exact rows
            out.append((T / self.OL - self.f(ca.DM(np.asarray(qr)), p)[1]) / T_ref)
            labels += [("continuous_torque", j + 1, f"stretched{k}") for j in range(self.model.n)]
        return ca.vertcat(*out), labels

    def row_info(self, labels, p_init):
        """(name, unit, scale) of each row of rows(): margin in its unit = row value * scale."""
        T_ref = np.maximum(np.array(self.model.arm.rated_torques, dtype=float), 1.0)
        w_ref = np.maximum(np.array(self.f_design(p_init)[1]).ravel(), 1e-9)
        out = []
        for kind, j, k in labels:
            unit, scale = ("rad/s", w_ref[j - 1]) if kind == "speed" else ("N m", T_ref[j - 1])
            where = (f"in {100 * self.task.share:.3g} % of the task poses (smooth quantile minus its "
                     f"bandwidth)" if k == "share" else f"at task pose {k}")
            out.append((f"task {kind} joint {j} {where}", unit, scale))
        return out

    def report(self, p, poses) -> dict:
        """The requirement and the design's capacity (N m, rad/s), worst over the task poses."""
        P = [np.array(v) for v in zip(*[[np.array(a).ravel() for a in self.f(q, p)] for q in poses])]
        peak, cont, rate = (np.max(np.stack(a), axis=0) for a in P)
        cont_st = np.max([np.abs(np.array(self.f(q, p)[1]).ravel()) for q in TORQUE_POSES], axis=0)
        T, w = (np.array(v).ravel() for v in self.f_design(p))
        out = {"payload_kg": self.task.payload_kg, "acceleration_m_s2": self.task.acceleration_m_s2,
               "speed_m_s": self.task.speed_m_s, "n_task_poses": int(len(poses)),
               "peak_torque_required_N_m": peak.tolist(), "rated_torque_N_m": T.tolist(),
               "continuous_torque_required_N_m": np.maximum(cont, cont_st).tolist(),
               "continuous_torque_N_m": (T / self.OL).tolist(), "overload_factor": self.OL.tolist()}
        if self.task.speed_m_s is not None:
            out["joint_speed_required_rad_s"] = (self.task.speed_m_s * rate).tolist()
            out["joint_speed_limit_rad_s"] = w.tolist()
            out["torque_fraction_at_speed_min"] = np.min(
                [np.array(self.f_envelope(q, p)).ravel() for q in poses], axis=0).tolist()
        # share of the task poses where every requirement of the joint holds (to 1e-6 of its reference)
        ok = np.all([np.array(M) >= -1e-6 for M in self.margins(ca.DM(p), poses, p).values()], axis=0)
        out["share"] = self.task.share
        out["share_of_task_poses_met"] = np.mean(ok, axis=1).tolist()
        return out
