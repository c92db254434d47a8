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

Every row is written as a margin divided by a reference (the arm's rated torque, or the
joint speed limit at the initial design), >= 0. Rows, not an aggregate: the requirement
holds at every task pose (the exact maximum over poses).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from codesign.model.arm_model import TORQUE_POSES
from codesign.model.dynamics import Dynamics
from codesign.model.motor_envelope import motor_speed, torque_fraction
from codesign.model.speed_limits import joint_speed_limit


def overload_factors(model) -> np.ndarray:
    """OL_j = max(OL_m, OL_g) per joint (-): rated (peak) torque over continuous torque."""
    return np.array([max(t.mass["OL_m"], t.mass["OL_g"]) for t in model.technology_records])


def task_poses(task, sample) -> np.ndarray:
    """(K, n) task poses (rad): the declared ones, or the sample's first n_poses."""
    if task.poses_rad is not None:
        return np.array(task.poses_rad, dtype=float)
    return np.array(sample.q[:task.n_poses], dtype=float)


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
                                           m.catalogue) for j, t in enumerate(m.technology_records)])
        self.f_design = ca.Function("task_design", [m.p], [torques, w], ["p"], ["T", "w"])
        self.OL = overload_factors(model)

    def rows(self, p, poses, p_init):
        """Margins >= 0 (MX in p) and their labels (kind, joint 1..n, pose index)."""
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

    def row_info(self, labels, p_init):
        """(name, unit, scale) of each row of rows(): margin in its unit = row value * scale."""
        T_ref = np.maximum(np.array(self.model.arm.rated_torques, dtype=float), 1.0)
        w_ref = np.maximum(np.array(self.f_design(p_init)[1]).ravel(), 1e-9)
        out = []
        for kind, j, k in labels:
            unit, scale = ("rad/s", w_ref[j - 1]) if kind == "speed" else ("N m", T_ref[j - 1])
            out.append((f"task {kind} joint {j} at task pose {k}", unit, scale))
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
        return out
