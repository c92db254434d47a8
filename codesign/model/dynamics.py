"""Rigid-body dynamics of the arm with a payload, and the torque a task requires (symbolic, CasADi SX).

Inverse dynamics: tau = A_t(q) qdd + c(q, qd) + g(q), with A_t = A + A_pl the model's mass
matrix (structure + actuators, codesign.model.arm_model) plus the payload's. The payload is a
rigid body of mass m_pl with its centre at c_pl (m, flange axes, from the tool point) and
inertia I_pl about its centre (flange axes): A_pl = m_pl J_c^T J_c + J_w^T R I_pl R^T J_w, J_c
the Jacobian of the payload centre. g(q) = dV/dq with the payload (ArmModel.gravity_vector).
The velocity terms are those of the kinetic energy T = qd^T A_t qd / 2 (Christoffel form):
c(q, qd) = Adot_t qd - d(qd^T A_t qd / 2)/dq, with Adot_t qd = (d(A_t qd)/dq) qd. The
actuators' output inertias are a constant diagonal (no gyroscopic coupling, as in the paper),
so they add nothing to c.

Task torque. The tool point must move at speed v along any direction u_v and accelerate at a
along any direction u_a (|u| = 1), without rotating: J qd = [v u_v; 0] and
J qdd + Jdot qd = [a u_a; 0]. So qd = v G u_v and qdd = G a u_a - J^-1 Jdot qd, with
G = J^-1[:, 0:3] (the 6 x 6 flange Jacobian; for a non-redundant arm the same as the
operational-space relation tau = J^T Lambda a; a redundant arm, n > 6, takes the minimum-norm
motion, J^-1 -> J^T (J J^T)^-1). The torque of joint j is

    tau_j = a r_j . u_a + v^2 u_v^T Q_j u_v + g_j,

r_j = row j of A_t G, and Q_j (3 x 3, symmetric) the quadratic form of the velocity terms
h(qd) = c(q, qd) - A_t J^-1 Jdot qd at qd = G u_v. The worst pair of directions gives

    tau_req,j = a |r_j| + |g_j + v^2 (l_max + l_min)/2| + v^2 (l_max - l_min)/2

(l_max, l_min the extreme eigenvalues of Q_j; max(|x + d|, |x - d|) = |x| + d for d >= 0), the
largest |tau_j| over all unit u_a and u_v. At v = 0 it is the requirement at the start of a
motion, a |r_j| + |g_j|. Norms are smooth, sqrt(x^2 + delta^2) with delta = 1e-6 N m, so the
requirement stays differentiable where r_j or g_j vanish.
"""
from __future__ import annotations

from functools import cached_property

import casadi as ca

from codesign.errors import InputError
from codesign.model import linalg
from codesign.model.linalg import sym3_extreme_eigs

SMOOTH_N_M = linalg.SMOOTH_N_M       # delta of the smooth norms (N m)


def right_inverse(J):
    """J^-1 for a 6 x 6 Jacobian; J^T (J J^T)^-1 (Moore-Penrose: the minimum-norm joint motion,
    no null-space motion) for a redundant arm, n > 6 (SX). n < 6 cannot hold the tool's
    orientation while it translates in every direction: refused."""
    n = J.shape[1]
    if n < 6:
        raise InputError(f"a task needs at least 6 joints (the tool translates without rotating), got {n}")
    return ca.solve(J, ca.SX.eye(6)) if n == 6 else J.T @ ca.solve(J @ J.T, ca.SX.eye(6))


def smooth_abs(x, delta=SMOOTH_N_M):
    """|x| (N m) to within delta = SMOOTH_N_M, differentiable at 0 (linalg.smooth_abs)."""
    return linalg.smooth_abs(x, delta)


class Dynamics:
    """Inverse dynamics and task torques of one ArmModel (SX in its q and p and the payload)."""

    def __init__(self, model):
        self.model = model
        self.m_pl = ca.SX.sym("m_payload")            # kg
        self.I_pl = ca.SX.sym("I_payload", 3, 3)      # kg m^2, about the payload centre, flange axes
        self.c_pl = ca.SX.sym("c_payload", 3)         # m, payload centre from the tool point, flange axes
        self.qd = ca.SX.sym("qd", model.n)            # rad/s

    @cached_property
    def A_payload(self):
        m = self.model
        Jc = ca.jacobian(m.payload_centre(self.c_pl), m.q)
        Jw, R = m.J[3:, :], m.frames[m.n][:3, :3]
        return self.m_pl * Jc.T @ Jc + Jw.T @ R @ self.I_pl @ R.T @ Jw

    @cached_property
    def A_total(self):
        return self.model.A + self.A_payload

    @cached_property
    def g(self):
        return self.model.gravity_vector(self.m_pl, payload_com=self.c_pl)

    @cached_property
    def _dA(self):
        """dA_t/dq_k (n matrices n x n), from one Jacobian of vec(A_t): shared by every velocity term."""
        m = self.model
        D = ca.jacobian(ca.vec(self.A_total), m.q)
        return [ca.reshape(D[:, k], m.n, m.n) for k in range(m.n)]

    @cached_property
    def _dJ(self):
        """dJ/dq_k (n matrices 6 x n)."""
        m = self.model
        D = ca.jacobian(ca.vec(m.J), m.q)
        return [ca.reshape(D[:, k], 6, m.n) for k in range(m.n)]

    def coriolis_form(self, x, y, A_derivatives=None):
        """The symmetric bilinear form of the velocity terms (N m): c(q, qd) = B(qd, qd), with
        B(x, y)_i = sum_jk Gamma_ijk x_j y_k and the Christoffel symbols
        Gamma_ijk = (dA_ij/dq_k + dA_ik/dq_j - dA_jk/dq_i) / 2 of A_t (or of the given dA/dq_k)."""
        D = self._dA if A_derivatives is None else A_derivatives
        n = self.model.n
        first = sum(D[k] @ x * y[k] + D[k] @ y * x[k] for k in range(n)) / 2
        return first - ca.vertcat(*[ca.dot(x, D[i] @ y) for i in range(n)]) / 2

    def drift_form(self, x, y):
        """The symmetric bilinear form of the Jacobian drift: Jdot qd = D(qd, qd), with
        D(x, y) = sum_k dJ/dq_k (x y_k + y x_k) / 2 (6: m/s^2 then rad/s^2 per (rad/s)^2)."""
        return sum(self._dJ[k] @ x * y[k] + self._dJ[k] @ y * x[k] for k in range(self.model.n)) / 2

    @cached_property
    def coriolis(self):
        """c(q, qd) (N m): the velocity terms of the inverse dynamics, quadratic in qd."""
        return self.coriolis_form(self.qd, self.qd)

    @cached_property
    def jacobian_drift(self):
        """Jdot qd (6): the flange's linear and angular acceleration at qdd = 0 (m/s^2, rad/s^2)."""
        return self.drift_form(self.qd, self.qd)

    @cached_property
    def f_inverse_dynamics(self) -> ca.Function:
        """tau (N m) = A_t qdd + c(q, qd) + g: (q rad, p, qd rad/s, qdd rad/s^2, m_pl kg,
        I_pl kg m^2 3x3, c_pl m)."""
        m = self.model
        qdd = ca.SX.sym("qdd", m.n)
        tau = self.A_total @ qdd + self.coriolis + self.g
        return ca.Function("inverse_dynamics", [m.q, m.p, self.qd, qdd, self.m_pl, self.I_pl, self.c_pl], [tau],
                           ["q", "p", "qd", "qdd", "m_payload", "I_payload", "c_payload"], ["tau"])

    @cached_property
    def f_jacobian_drift(self) -> ca.Function:
        """(q rad, p, qd rad/s) -> Jdot qd (6: m/s^2 then rad/s^2, world axes)."""
        m = self.model
        return ca.Function("jacobian_drift", [m.q, m.p, self.qd], [self.jacobian_drift],
                           ["q", "p", "qd"], ["Jdot_qd"])

    def task_terms(self, payload=None, velocity=True):
        """SX per joint, in q and p: (r n x 3 in N m per m/s^2, g n in N m, Q list of n symmetric
        3 x 3 in N m per (m/s)^2, or None with velocity=False: a task without a speed). payload:
        (m_pl kg, I_pl 3 x 3 kg m^2, c_pl m) substituted for the payload symbols (default: kept
        symbolic)."""
        m = self.model
        A_t, g = self.A_total, self.g
        if payload is not None:
            m_pl, I_pl, c_pl = payload
            sym = ca.vertcat(self.m_pl, ca.vec(self.I_pl), self.c_pl)
            val = ca.vertcat(m_pl, ca.vec(ca.DM(I_pl)), ca.DM(c_pl))
            A_t, g = ca.substitute(A_t, sym, val), ca.substitute(g, sym, val)
        Jinv = right_inverse(m.J)
        G = Jinv[:, :3]                                # qdd (or qd) per unit end-effector acceleration
        r = A_t @ G
        if not velocity:
            return r, g, None
        D = self._dA if payload is None else [ca.substitute(Dk, sym, val) for Dk in self._dA]
        cols = [G[:, k] for k in range(3)]
        # Q_j[k, l] = h_j(G_k, G_l), h(x, y) = B(x, y) - A_t J^-1 D(x, y): the held-orientation velocity terms
        forms = {}
        for k in range(3):
            for l in range(k, 3):
                forms[k, l] = (self.coriolis_form(cols[k], cols[l], D)
                               - A_t @ (Jinv @ self.drift_form(cols[k], cols[l])))
        Q = []
        for j in range(m.n):
            Qj = ca.SX.zeros(3, 3)
            for (k, l), v in forms.items():
                Qj[k, l] = Qj[l, k] = v[j]
            Q.append(Qj)
        return r, g, Q

    @staticmethod
    def requirement(a, v, r, g, Q):
        """Worst-direction torque per joint (SX, N m): a |r_j| + |g_j + v^2 mid_j| + v^2 half_j
        (mid, half: centre and half-spread of Q_j's extreme eigenvalues); v None: a |r_j| + |g_j|
        (Q unused). Also returns (v^2 mid, v^2 half) per joint (N m, zeros without v)."""
        norm_r = ca.sqrt(ca.sum2(r * r) + SMOOTH_N_M ** 2)
        n = r.shape[0]
        if v is None:
            return a * norm_r + smooth_abs(g), ca.SX.zeros(n), ca.SX.zeros(n)
        mids, halves = [], []
        for Qj in Q:
            l1, l3 = sym3_extreme_eigs(Qj)
            mids.append((l1 + l3) / 2)
            halves.append((l1 - l3) / 2)
        mid, half = v * v * ca.vertcat(*mids), v * v * ca.vertcat(*halves)
        return a * norm_r + smooth_abs(g + mid) + half, mid, half

    @cached_property
    def f_task_torque(self) -> ca.Function:
        """(q rad, p, a m/s^2, v m/s, m_pl kg, I_pl kg m^2, c_pl m) -> (tau_req N m, |g| N m, r, Q):
        per joint the worst-direction torque of an end-effector acceleration a while moving at
        speed v, plus gravity; its gravity part; the rows r_j (N m per m/s^2) of A_t G; and the
        velocity forms Q_j (n x 9, each row a vectorised 3 x 3, N m per (m/s)^2)."""
        m = self.model
        a, v = ca.SX.sym("a"), ca.SX.sym("v")
        r, g, Q = self.task_terms()
        tau, _, _ = self.requirement(a, v, r, g, Q)
        Qm = ca.vertcat(*[ca.vec(Qj).T for Qj in Q])
        return ca.Function("task_torque", [m.q, m.p, a, v, self.m_pl, self.I_pl, self.c_pl],
                           [tau, smooth_abs(g), r, Qm],
                           ["q", "p", "a", "v", "m_payload", "I_payload", "c_payload"],
                           ["tau_req", "tau_gravity", "r", "Q"])
