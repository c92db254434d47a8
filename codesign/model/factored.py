"""The design/pose split of the model: what does not depend on the design is computed once per pose.

A_s is linear in each body's inertial parameters and, at unit reach, the link
Jacobians do not depend on the design. Scaling every length by s multiplies the
translational Jacobian rows by s, so each body contributes

    s^2 m_b  Jhat^T Mhat(c0 + lam c1) Jhat      (point mass at its unit-reach centre)
  + I_tr,b   Jw^T Jw  +  (I_ax,b - I_tr,b)  Jw^T (R e)(R e)^T Jw   (cylinder inertia)
  (or, for a body with a full tensor, sum_ij I_ij,b Jw^T R E_ij R^T Jw over the 6 components)

with Mhat quadratic in the wrist position lam. Each product splits into a pose
regressor Y_k(q) (computed once, from the same symbolic builders as ArmModel) and a
scalar coefficient c_k(p) (a CasADi expression of the design). Regressors with the same
geometry are merged. Then per pose

    A = sum_k c_k Y_k(q) + diag(I_a(p)),   Lambda_v^-1 = s^2 Jhat_v A^-1 Jhat_v^T

(reading (g) 'orientation_held': the Schur complement of the angular block, also s^2 times
its unit-reach value, as Jw does not scale).

The pose data y (f_pose_data) holds only the distinct regressors that are not symbolically zero;
`columns` says where each of the full list (`regressors`) comes from, and `expand` puts the zeros
and the duplicates back into the symbolic programs (assemble, angular_jacobian), so the programs
are the same expressions on fewer inputs. Only symbolic facts decide it (_columns), never one
sample's values: the compiled library serves every sample of the model.

Where each coefficient lives in c is CoefficientLayout's alone (structure terms, actuator
inertias, s^2); the per-pose quantities are returned by name (pose_outputs, speed_expressions),
the names and units of metric/registry.py PROGRAMS.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from codesign.errors import InputError

from codesign.records.arm import AXES
from codesign.model.bodies import Body, link_parameters, spatial_inertia_world
from codesign.model.kinematics import frames, link_jacobian, tool_point
from codesign.model.linalg import inv3_sym, mean_reflected_mass, principal_eigvec3, sym3_eig_max
from codesign.model.arm_model import operational_inverse
from codesign.model.safety import safe_speed


# The parts of A that a coefficient vector can keep alone (the paper's Figures 8a-8c).
PARTS = ("total", "structure", "actuator")


@dataclass(frozen=True)
class CoefficientLayout:
    """The only code that knows where each design coefficient lives in c (like DesignLayout for p).

    c = [structure (n_terms): the rigid bodies' coefficients of A_s, one per merged pose
         regressor (kg: a point mass s^2 m lam^k; kg m^2: an inertia component);
         actuator (n, kg m^2): the actuators' output inertias I_a, the diagonal A_a;
         s2 (-): reach_scale^2, the factor of the translational Jacobian's quadratic form]

    A program's design-side input is c followed by the program's own `extra` inputs (the speed
    program: the joint speed limits w, rad/s, or p itself under the reading speed_envelope =
    "pose_torque"). Works on numpy arrays and CasADi symbols alike.
    """
    n_terms: int        # structure coefficients (merged regressors)
    n: int              # joints

    @property
    def size(self) -> int:
        return self.n_terms + self.n + 1

    @property
    def structure(self) -> slice:
        return slice(0, self.n_terms)

    @property
    def actuator(self) -> slice:
        return slice(self.n_terms, self.n_terms + self.n)

    @property
    def s2_index(self) -> int:
        return self.n_terms + self.n

    def s2(self, c):
        """reach_scale^2 (-) of c (or of a program input that starts with c)."""
        return c[self.s2_index]

    def actuator_inertia(self, c, j: int):
        """I_a (kg m^2) of joint j (0-based) in c."""
        return c[self.n_terms + j]

    def pack(self, structure, actuator, s2):
        """c (SX, densified) from its parts: sequences of SX or floats."""
        return ca.densify(ca.vertcat(*structure, *actuator, s2))

    def join(self, c, extra):
        """A program's design-side input [c; extra] (numpy arrays or symbols)."""
        return np.concatenate([c, extra]) if isinstance(c, np.ndarray) else ca.vertcat(c, extra)

    def split(self, cs):
        """(c, extra) of a program's design-side input [c; extra] (numbers or symbols)."""
        return cs[:self.size], cs[self.size:]

    def mask(self, c, part: str) -> np.ndarray:
        """A copy of numeric c with only `part` of A kept (PARTS): 'structure' zeroes the
        actuator inertias (A_s alone), 'actuator' the structure coefficients (A_a alone)."""
        c = np.array(c, dtype=float)
        if part == "structure":
            c[self.actuator] = 0.0
        elif part == "actuator":
            c[self.structure] = 0.0
        elif part != "total":
            raise InputError(f"part: expected one of {', '.join(repr(x) for x in PARTS)}, got {part!r}")
        return c


def _contribution(T, body, joints=None):
    J = link_jacobian(T, body.link, joints)
    m, h, I_o = link_parameters([body], body.link)
    return J.T @ spatial_inertia_world(m, h, I_o, T[body.link][:3, :3]) @ J


def _columns(full, depth=8):
    """(columns, kept) of the full regressor list `full` (SX scalars, after cse): which entries the
    pose data stores. columns[i] is the index in the stored pose data of full entry i, or a zero SX
    when the entry is symbolically zero; an entry symbolically identical (ca.is_equal at `depth`)
    to an earlier one maps to that one's column. kept: the indices in `full` of the stored entries.
    Only symbolic facts decide this, never the values on a sample: the compiled library is shared
    by every sample of a model.

    Only zeros are put back as constants: a zero removes terms that are exactly zero, whereas a
    non-zero constant lets CasADi's SX simplifications (x * 1 -> x, then rules such as
    (a + b) - b -> a) change the arithmetic, not just its cost (substituting the 1s of the angular
    Jacobian changed mrm by up to 1.2e-12 relative under orientation_held). The non-zero constants
    stay stored columns (deduplicated like any other entry)."""
    columns, kept, seen = [], [], {}
    for i, e in enumerate(full):
        if e.is_zero():
            columns.append(e)
            continue
        # cse merged identical subtrees into one node: the node hash finds the candidates, is_equal decides
        col = next((k for k in seen.get(e.element_hash(), ()) if ca.is_equal(e, full[kept[k]], depth)), None)
        if col is None:
            col = len(kept)
            kept.append(i)
            seen.setdefault(e.element_hash(), []).append(col)
        columns.append(col)
    return columns, kept


class FactoredModel:
    """Pose regressors Y(q), coefficients c(p) and the per-pose reflected-mass function."""

    def __init__(self, model):
        self.model = model
        n = model.n
        q, p = model.q, model.p
        _, _, s, lam = model.layout.split(p)
        joints = model.arm.joints
        T1 = frames(joints, q, 1.0)
        lam_sym = ca.SX.sym("lam")
        regs, coefs = {}, {}

        def add(key, Y, c):
            if key in regs:
                coefs[key] = coefs[key] + c
            else:
                regs[key], coefs[key] = Y, c

        for b in model.bodies(p):
            c0, c1 = np.array(b.com0), np.array(b.com1)
            zero = ca.SX.zeros(3, 3)
            unit = Body("unit", b.link, 1.0, ca.SX(c0) + lam_sym * ca.SX(c1), zero)
            C = _contribution(T1, unit, joints)
            C0 = ca.substitute(C, lam_sym, 0)
            add(("pm", b.link, tuple(c0), tuple(c1), 0), C0, s ** 2 * b.mass)
            if np.any(c1 != 0):
                C1 = ca.substitute(ca.jacobian(ca.vec(C), lam_sym), lam_sym, 0)
                C2 = ca.substitute(ca.jacobian(ca.jacobian(ca.vec(C), lam_sym), lam_sym), lam_sym, 0) / 2
                add(("pm", b.link, tuple(c0), tuple(c1), 1), ca.reshape(C1, n, n), s ** 2 * b.mass * lam)
                add(("pm", b.link, tuple(c0), tuple(c1), 2), ca.reshape(C2, n, n), s ** 2 * b.mass * lam ** 2)
            if b.general_inertia:                      # a full tensor: one regressor per component
                for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)):
                    E = np.zeros((3, 3))
                    E[i, j] = E[j, i] = 1.0
                    add(("tensor", b.link, i, j), _contribution(T1, Body("E", b.link, 0.0, ca.SX.zeros(3), ca.SX(E)), joints),
                        b.inertia[i, j])
                continue
            k = AXES.index(b.axis)
            t = (k + 1) % 3
            I_ax, I_tr = b.inertia[k, k], b.inertia[t, t]
            iso = Body("iso", b.link, 0.0, ca.SX.zeros(3), ca.SX.eye(3))
            add(("iso", b.link), _contribution(T1, iso, joints), I_tr)
            e = np.zeros(3)
            e[k] = 1.0
            ax = Body("axis", b.link, 0.0, ca.SX.zeros(3), ca.SX(np.outer(e, e)))
            add(("axis", b.link, b.axis), _contribution(T1, ax, joints), I_ax - I_tr)

        self.keys = list(regs)
        # Keep the structurally non-zero upper-triangle entries of each regressor.
        self.entries = []
        ys = []
        for key in self.keys:
            Y = regs[key]
            idx = [(i, j) for i in range(n) for j in range(i, n) if not ca.SX(Y[i, j]).is_zero()]
            self.entries.append(idx)
            ys.extend(Y[i, j] for i, j in idx)
        J1 = link_jacobian(T1, n, joints, tool_point(T1, model.arm.tool))
        Jv1 = J1[:3, :]
        ys.extend(Jv1[i, j] for j in range(n) for i in range(3))
        # reading (g) 'orientation_held' also needs the angular Jacobian (reach-independent)
        self.held = model.readings.reflected_mass == "orientation_held"
        if self.held:
            ys.extend(J1[3 + i, j] for j in range(n) for i in range(3))
        # The pose data y stores only the distinct regressors that are not zero (154 of 230 for the
        # UR5e): the rest are put back symbolically (expand), so the per-pose programs are the same
        # expressions, and the cache holds and a warm run reads about 30 % fewer bytes per pose.
        self.regressors = ca.vertsplit(ca.cse(ca.densify(ca.vertcat(*ys))))      # all of them, SX in q
        self.n_y_full = len(self.regressors)
        self.columns, self.kept = _columns(self.regressors)
        self.n_y = len(self.kept)
        self.f_pose_data = ca.Function("pose_data", [q], [ca.vertcat(*(self.regressors[i] for i in self.kept))],
                                       ["q"], ["y"])
        self.coef_layout = CoefficientLayout(len(self.keys), n)
        self.n_terms, self.n_c = self.coef_layout.n_terms, self.coef_layout.size
        c = self.coef_layout.pack([coefs[k] for k in self.keys], model.actuator_inertias(p), s ** 2)
        self.f_coef = ca.Function("coef", [p], [c], ["p"], ["c"])

    def expand(self, y):
        """The full regressor list (n_y_full SX) from pose data y (n_y): the dropped columns put back,
        zeros as themselves and duplicates as their first occurrence in y."""
        return [y[col] if isinstance(col, int) else col for col in self.columns]

    def assemble(self, y, c):
        """A (n x n) and the unit-reach translational Jacobian from pose data y and coefficients c."""
        n = self.model.n
        y = self.expand(y)
        A = ca.SX.zeros(n, n)
        pos = 0
        c_s = c[self.coef_layout.structure]
        for k, idx in enumerate(self.entries):
            for i, j in idx:
                A[i, j] = A[i, j] + c_s[k] * y[pos]
                if i != j:
                    A[j, i] = A[j, i] + c_s[k] * y[pos]
                pos += 1
        for j in range(n):
            A[j, j] = A[j, j] + self.coef_layout.actuator_inertia(c, j)
        Jv = ca.reshape(ca.vertcat(*y[pos:pos + 3 * n]), 3, n)
        return A, Jv

    def angular_jacobian(self, y):
        """The angular Jacobian (3 x n) in the pose data, or None (reading (g) 'orientation_free')."""
        if not self.held:
            return None
        n = self.model.n
        pos = self.n_y_full - 3 * n
        return ca.reshape(ca.vertcat(*self.expand(y)[pos:pos + 3 * n]), 3, n)

    @cached_property
    def _pose_core(self):
        """(y, c, Lambda_v) of the per-pose program: Lambda_v^-1 = s^2 Jhat_v A^-1 Jhat_v^T."""
        y = ca.SX.sym("y", self.n_y)
        c = ca.SX.sym("c", self.n_c)
        A, Jv = self.assemble(y, c)
        # with Jw the Schur complement is s^2 times that of the unit-reach Jv, like Jv A^-1 Jv^T
        W = self.coef_layout.s2(c) * operational_inverse(A, Jv, self.model.readings.lambda_form, self.angular_jacobian(y))
        return y, c, inv3_sym(W)

    @cached_property
    def pose_expressions(self):
        """(y, c, m_max kg, mrm kg): the maximal and the direction-averaged reflected mass of a pose."""
        y, c, Lam = self._pose_core
        return y, c, sym3_eig_max(Lam), mean_reflected_mass(Lam)

    @property
    def pose_outputs(self) -> dict:
        """The mass programs' per-pose quantities by output name (metric/registry.py PROGRAMS):
        m_max (kg), mrm (kg), SX in (y, c) of pose_expressions."""
        _, _, m_max, mrm = self.pose_expressions
        return {"m_max": m_max, "mrm": mrm}

    def speed_expressions(self, region, G_sym, w_sym, smoothing, payload_kg=0.0):
        """Per-pose safety and speed quantities (SX) for the design-side inputs.

        G_sym: n x 3 joint rates per unit end-effector speed at unit reach (rad/m); w_sym: joint
        speed limits (rad/s). Returns (y, c, outputs): outputs by name (the speed program's,
        metric/registry.py PROGRAMS["speed"]): m_max kg, v_safe m/s, v_reach m/s, v_reach_smooth
        m/s, achievable m/s, achievable_smooth m/s, log_margin = log(v_reach_smooth / v_safe). The smooth
        minima are p-norm minima with P = 1/smoothing (they under-estimate, by at most a
        factor (number of terms)^smoothing). payload_kg: in v_safe under the reading
        payload_in_effective_mass only.
        """
        y, c, m_max, _ = self.pose_expressions
        _, _, Lam = self._pose_core
        s2 = self.coef_layout.s2(c)
        u = principal_eigvec3(Lam, m_max)
        rates = (G_sym @ u) / ca.sqrt(s2)          # rad/s per m/s along u, per joint
        ratio = ca.fabs(rates) / w_sym              # 1/(m/s): inverse reachable speed per joint
        v_reach = 1 / ca.mmax(ratio)
        P = 1.0 / smoothing
        v_safe = safe_speed(m_max, region, self.model.readings, payload_kg)
        ach = ca.fmin(v_safe, v_reach)

        def pnorm(x):
            # (sum x^P)^(1/P) written as x_max (sum (x/x_max)^P)^(1/P): the same smooth
            # function, without overflow or underflow for any P
            xm = ca.mmax(x)
            return xm * ca.sum1((x / xm) ** P) ** (1 / P)

        v_reach_s = 1 / pnorm(ratio)
        ach_s = 1 / pnorm(ca.vertcat(1 / v_safe, ratio))
        d = ca.log(v_reach_s) - ca.log(v_safe)
        return y, c, {"m_max": m_max, "v_safe": v_safe, "v_reach": v_reach, "v_reach_smooth": v_reach_s,
                      "achievable": ach, "achievable_smooth": ach_s, "log_margin": d}

    @cached_property
    def f_pose_mass_grad(self):
        """(y, c) -> (m_max, mrm, d m_max/dc (1 x n_c), d mrm/dc (1 x n_c))."""
        y, c, m, mrm = self.pose_expressions
        return ca.Function("pose_mass_grad", [y, c], [m, mrm, ca.densify(ca.gradient(m, c).T), ca.densify(ca.gradient(mrm, c).T)],
                           ["y", "c"], ["m_max", "mrm", "dm_dc", "dmrm_dc"])

    @cached_property
    def f_coef_jac(self):
        p = self.model.p
        c = self.f_coef(p)
        return ca.Function("coef_jac", [p], [c, ca.densify(ca.jacobian(c, p))], ["p"], ["c", "dc_dp"])
