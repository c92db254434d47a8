"""Rigid-body dynamics of the arm with a payload, and the torque a task requires (symbolic, CasADi SX).

Inverse dynamics at rest (joint rates zero): tau = (A(q) + A_pl(q)) qdd + g(q), with A the
model's mass matrix (structure + actuators, codesign.model.arm_model), A_pl the payload's
(a rigid body of mass m_pl with its centre at the flange origin and inertia I_pl about it,
flange axes): A_pl = m_pl J_v^T J_v + J_w^T R I_pl R^T J_w, and g(q) = dV/dq with the payload
(ArmModel.gravity_vector).

Task torque. The end effector must accelerate at a (m/s^2) in any direction u (|u| = 1)
without rotating: J qdd = [a u; 0], so qdd = G a u with G = J^-1[:, 0:3] (the 6x6 flange
Jacobian; for a non-redundant arm the same as the operational-space relation
tau = J^T Lambda a). The torque of joint j, a r_j . u + g_j with r_j = row j of
(A + A_pl) G, is largest over directions at u parallel to r_j (sign of g_j):
tau_req,j = a |r_j| + |g_j|. The velocity terms (Coriolis, centripetal) are not included:
the requirement is the one at the start of a motion.
"""
from __future__ import annotations

from functools import cached_property

import casadi as ca


class Dynamics:
    """Inverse dynamics and task torques of one ArmModel (SX in its q and p)."""

    def __init__(self, model):
        self.model = model
        self.m_pl = ca.SX.sym("m_payload")            # kg
        self.I_pl = ca.SX.sym("I_payload", 3, 3)      # kg m^2, about the payload centre, flange axes

    @cached_property
    def A_payload(self):
        m = self.model
        J, R = m.J, m.frames[m.n][:3, :3]
        Jv, Jw = J[:3, :], J[3:, :]
        return self.m_pl * Jv.T @ Jv + Jw.T @ R @ self.I_pl @ R.T @ Jw

    @cached_property
    def A_total(self):
        return self.model.A + self.A_payload

    @cached_property
    def g(self):
        return self.model.gravity_vector(self.m_pl)

    @cached_property
    def f_inverse_dynamics(self) -> ca.Function:
        """tau (N m) = (A + A_pl) qdd + g at rest: (q rad, p, qdd rad/s^2, m_pl kg, I_pl kg m^2 3x3)."""
        m = self.model
        qdd = ca.SX.sym("qdd", m.n)
        tau = self.A_total @ qdd + self.g
        return ca.Function("inverse_dynamics", [m.q, m.p, qdd, self.m_pl, self.I_pl], [tau],
                           ["q", "p", "qdd", "m_payload", "I_payload"], ["tau"])

    @cached_property
    def f_task_torque(self) -> ca.Function:
        """(q rad, p, a m/s^2, m_pl kg, I_pl kg m^2) -> (tau_req N m, |g| N m, r): per joint the torque
        for an end-effector acceleration a in the worst direction plus gravity, its gravity part,
        and the rows r_j (N m per m/s^2) of (A + A_pl) G. Smooth norms: sqrt(x^2 + delta^2),
        delta = 1e-6 N m, so the requirement stays differentiable where r_j or g_j vanish."""
        m = self.model
        a = ca.SX.sym("a")
        G = ca.solve(m.J, ca.SX.eye(6)[:, :3])        # qdd per unit end-effector acceleration
        r = self.A_total @ G                          # n x 3
        d2 = 1e-12
        norm_r = ca.sqrt(ca.sum2(r * r) + d2)
        abs_g = ca.sqrt(self.g * self.g + d2)
        tau = a * norm_r + abs_g
        return ca.Function("task_torque", [m.q, m.p, a, self.m_pl, self.I_pl], [tau, abs_g, r],
                           ["q", "p", "a", "m_payload", "I_payload"], ["tau_req", "tau_gravity", "r"])
