"""The symbolic arm model: mass matrix, end-effector Jacobian, reflected mass, safe speed.

One ArmModel holds CasADi SX expressions in the joint angles q (rad, n) and the design
vector p (layout in `design_names`); every numeric evaluation, derivative and generated
C function is built from these expressions.

The design vector's layout is codesign.model.design.DesignLayout (model.layout).
"""
from __future__ import annotations

from functools import cached_property

import casadi as ca
import numpy as np

from codesign.model import actuator_laws as act
from codesign.records.arm import ArmData, load_arm
from codesign.model.calibration import Calibration, calibrate  # noqa: F401
from codesign.model.design import DesignLayout
from codesign.model.bodies import Body, cylinder_inertia, link_parameters, spatial_inertia_world
from codesign.model.published_bodies import scaled_inertia, structure_bodies
from codesign.errors import InputError
from codesign.model.kinematics import frames, link_jacobian, tool_point
from codesign.model.linalg import inv3_sym, spd_inverse_quadratic, sym3_eig_max
from codesign.records.catalogue import default_catalogue
from codesign.records.readings import DEFAULT_READINGS, Readings


def operational_inverse(A, Jv, lambda_form="khatib", Jw=None):
    """Lambda_v^-1 (1/kg): J_v A^-1 J_v^T (Eq 13, reading 'khatib'), or Eq 5 as printed
    (J A^-1 A J^T = J J^T: no inertia at all, kept only to show the reading).

    With the angular Jacobian Jw (3 x n, reading (g) 'orientation_held'), the inverse of the
    translational 3x3 block of the full Lambda(x) = (J A^-1 J^T)^-1 of Eq 4, J = [Jv; Jw]:
    by the block inverse, W_vv - W_vw W_ww^-1 W_wv with W = J A^-1 J^T (the Schur complement;
    needs Jw of rank 3)."""
    if Jw is None:
        if lambda_form == "as_printed":
            return Jv @ Jv.T
        return spd_inverse_quadratic(A, Jv)
    J = ca.vertcat(Jv, Jw)
    W = J @ J.T if lambda_form == "as_printed" else spd_inverse_quadratic(A, J)
    Wvv, Wvw, Www = W[:3, :3], W[:3, 3:], W[3:, 3:]
    S = Wvv - Wvw @ inv3_sym(Www) @ Wvw.T
    return (S + S.T) / 2


# Gravity-torque reference poses (rad): the UR arm stretched horizontally at full reach,
# and the same with joint 4 at -pi/2 so the wrist links are horizontal too.
TORQUE_POSES = (np.zeros(6), np.array([0.0, 0.0, 0.0, -np.pi / 2, 0.0, 0.0]))


class ArmKinematics:
    """The kinematics of an arm alone: frames, tool point and flange Jacobian (SX in q, rad, and p),
    without bodies, actuators or catalogue. What the pose sample depends on (|det J| at unit
    reach, codesign.metric.sampling.draw takes it like an ArmModel); ArmModel builds its own
    kinematics with it, so the two are one expression.

    arm: an ArmData, an arm file or a packaged arm name (None: the UR5e); wrist_delocalised: the
    design vector's wrist_position default (DesignLayout)."""

    def __init__(self, arm: ArmData | str | None = None, wrist_delocalised: bool = False):
        self.arm = arm if isinstance(arm, ArmData) else load_arm(arm)
        n = self.arm.n
        self.layout = DesignLayout(n, self.arm.reach, self.arm.calibration_ratio, self.arm.rated_torques,
                                   wrist_delocalised)
        self.q = ca.SX.sym("q", n)
        self.p = ca.SX.sym("p", self.layout.size)
        s = self.layout.split(self.p)[2]
        self.frames = frames(self.arm.joints, self.q, s)
        self.tool_position = tool_point(self.frames, self.arm.tool, s)   # the flange, or the arm's tool point
        self.J = link_jacobian(self.frames, n, self.arm.joints, self.tool_position)   # 6 x n geometric Jacobian
        self.Jv = self.J[:3, :]                        # translational, end effector on joint n's axis

    @property
    def n(self):
        return self.arm.n

    def design(self, **kw) -> np.ndarray:
        """Numeric design vector (see DesignLayout.pack)."""
        return self.layout.pack(**kw)


class ArmModel:
    """The symbolic model of one arm and actuation (see the module docstring).

    arm: an ArmData, an arm file or a packaged arm name (None: the UR5e); technologies: one name
    or one per joint; readings: the Readings; wrist_delocalised: the wrist actuators may move
    towards the elbow (p's wrist_position); catalogue: the Catalogue whose technologies, motors
    and laws the model reads. catalogue=None means the packaged records: this constructor is
    the API boundary where that default is resolved (for scripts and the documented examples);
    inside the package every caller that holds a problem's or a user's catalogue passes it, and
    everything below (calibration, actuator laws, speed limits, safety) reads `self.catalogue`.
    """

    def __init__(self, arm: ArmData | str | None = None, technologies="hd", readings: Readings = DEFAULT_READINGS,
                 wrist_delocalised: bool = False, catalogue=None):
        self.arm = arm if isinstance(arm, ArmData) else load_arm(arm)
        n = self.arm.n
        self.catalogue = default_catalogue() if catalogue is None else catalogue    # the API boundary
        if isinstance(technologies, str):
            technologies = (technologies,) * n
        technologies = tuple(technologies)
        if len(technologies) != n:
            raise InputError(f"technologies: expected 1 or {n} names, got {len(technologies)}")
        self.technology_records = tuple(self.catalogue.technology(t) for t in technologies)
        self.technologies = tuple(t.name for t in self.technology_records)     # canonical names
        self.readings = readings
        if wrist_delocalised and self.arm.wrist is None:
            raise InputError(f"wrist_delocalised: arm {self.arm.name} ({self.arm.path}) has no [wrist] table")
        self.wrist_delocalised = wrist_delocalised
        self.kinematics = ArmKinematics(self.arm, wrist_delocalised)
        self.layout, self.q, self.p = self.kinematics.layout, self.kinematics.q, self.kinematics.p
        self.calibration = calibrate(self.arm, readings, self.catalogue)
        self._build()

    @staticmethod
    def kinematics_of(arm) -> ArmKinematics:
        """The kinematics of an arm alone (ArmKinematics: no bodies, no catalogue), e.g. the pose
        sample's model: arm is an ArmData, an arm file or a packaged name."""
        return ArmKinematics(arm)

    # ---- design vector (codesign.model.design) ------------------------------------
    @property
    def n(self):
        return self.arm.n

    @property
    def n_design(self):
        return self.layout.size

    @property
    def design_names(self):
        return self.layout.names

    def design(self, ratio=None, ratios=None, torques=None, reach_scale=None, wrist_position=None,
               reach=None) -> np.ndarray:
        """Numeric design vector (see DesignLayout.pack)."""
        return self.layout.pack(ratio, ratios, torques, reach_scale, reach, wrist_position)

    def split(self, p):
        return self.layout.split(p)

    # ---- symbolic construction ----------------------------------------------------
    def actuator_masses(self, p):
        """Mass (kg) of each actuator at design p (floats or symbols)."""
        ratios, torques, _, _ = self.split(p)
        k = self.readings.calibration_actuator_mass_scale     # on the calibration technology only
        return [(k if t.name == self.arm.calibration_technology else 1.0)
                * act.actuator_mass(t, ratios[j], act.indicated_torque(torques[j], self.readings), self.readings,
                                    self.catalogue.laws) for j, t in enumerate(self.technology_records)]

    def actuator_inertias(self, p):
        """Output inertia I_a (kg m^2) of each actuator at design p (floats or symbols)."""
        ratios, torques, _, _ = self.split(p)
        return [act.output_inertia(t, ratios[j], act.indicated_torque(torques[j], self.readings), self.readings,
                                   self.catalogue.laws) for j, t in enumerate(self.technology_records)]

    def bodies(self, p):
        """All moving bodies at design p: structure cylinders and the actuator housings."""
        arm, cal = self.arm, self.calibration
        _, _, s, lam = self.split(p)
        e = self.readings.structure_mass_exponent
        out = []
        published = (self.published_structure if self.readings.structure_model == "published_tensors"
                     or self.arm.structure_tensors else None)
        for l, link in enumerate(arm.links, start=1):
            cyl = link.structure
            if published is not None:                  # model/published_bodies.py
                sb = published[l - 1]
                out.append(Body(f"structure_{l}", l, sb.mass * s ** e, s * ca.SX(sb.com),
                                scaled_inertia(sb, cyl.axis, s, e), cyl.axis, sb.com, general_inertia=True))
                continue
            m = cal.masses[l - 1] * s ** e
            r = cyl.radius * s ** ((e - 1) / 2)       # constant density under reach scaling
            out.append(Body(f"structure_{l}", l, m, s * ca.SX(cal.coms[l - 1]),
                            cylinder_inertia(m, r, cyl.length * s, cyl.axis), cyl.axis, cal.coms[l - 1]))
        masses = self.actuator_masses(p)
        wrist = arm.wrist
        for j, mount in enumerate(arm.actuators, start=1):
            m = masses[j - 1]
            if self.wrist_delocalised and j in wrist.joints:
                a, b = np.array(wrist.wrist_point), np.array(wrist.elbow_point)
                link, c0, c1, axis = wrist.host_link, tuple(a), tuple(b - a), wrist.axis
            else:
                link, c0, c1, axis = mount.link, mount.position, (0.0, 0.0, 0.0), mount.shape.axis
            if link == 0:
                continue                               # housing on the fixed base
            pos = ca.SX(c0) + lam * ca.SX(c1)
            out.append(Body(f"actuator_{j}", link, m, s * pos,
                            cylinder_inertia(m, mount.shape.radius, mount.shape.length, axis), axis,
                            tuple(map(float, c0)), tuple(map(float, c1))))
        return out

    @cached_property
    def published_structure(self):
        """Structure bodies from the published link tensors (reading structure_model)."""
        return structure_bodies(self.arm, self.calibration.reference_actuator_masses)

    def _build(self):
        p, n = self.p, self.n
        joints = self.arm.joints
        T = self.kinematics.frames
        bodies = self.bodies(p)
        As = ca.SX.zeros(n, n)
        for l in range(1, n + 1):
            m, h, I_o = link_parameters(bodies, l)
            J = link_jacobian(T, l, joints)
            As = As + J.T @ spatial_inertia_world(m, h, I_o, T[l][:3, :3]) @ J
        self.A_s = (As + As.T) / 2
        self.A_a = ca.diag(ca.vertcat(*self.actuator_inertias(p)))
        self.A = self.A_s + self.A_a
        self.tool_position = self.kinematics.tool_position      # the flange, or the arm's tool point
        self.J = self.kinematics.J                     # 6 x n geometric Jacobian of the flange
        self.Jv = self.kinematics.Jv                   # translational, end effector on joint n's axis
        self.frames = T
        self._bodies_sym = bodies

    def operational_inverse(self, A):
        """Lambda_v^-1 (1/kg) of this model's end-effector Jacobian (readings (d) and (g))."""
        Jw = self.J[3:, :] if self.readings.reflected_mass == "orientation_held" else None
        return operational_inverse(A, self.Jv, self.readings.lambda_form, Jw)

    @cached_property
    def W(self):
        return self.operational_inverse(self.A)

    @cached_property
    def Lambda_v(self):
        return inv3_sym(self.W)

    @cached_property
    def m_max(self):
        """Maximal reflected mass of a pose (kg): the largest eigenvalue of Lambda_v."""
        return sym3_eig_max(self.Lambda_v)

    def max_reflected_mass_of(self, A):
        """m_max for a given (symbolic) mass matrix, e.g. A_s alone or A_a alone."""
        return sym3_eig_max(inv3_sym(self.operational_inverse(A)))

    def gravity_torque(self, q_ref=None, payload_kg=0.0, g=9.81, payload_com=None):
        """Joint torques (N m, SX in p) that hold the arm and a payload (kg, float or SX; centre at
        payload_com, see payload_centre) still against gravity (m/s^2, along -z of the base) at pose
        q_ref (rad; default all zeros: for a UR arm the fully stretched horizontal pose, full reach)."""
        q_ref = np.zeros(self.n) if q_ref is None else np.asarray(q_ref, dtype=float)
        return ca.substitute(self.gravity_vector(payload_kg, g, payload_com), self.q, ca.DM(q_ref))

    def payload_centre(self, payload_com=None):
        """World position (m, SX in q and p) of a payload centre at payload_com (m, 3 numbers or
        SX, flange axes, from the tool point; not scaled with the reach; None: the tool point)."""
        if payload_com is None:
            return self.tool_position
        c = payload_com if isinstance(payload_com, (ca.SX, ca.MX)) else ca.DM(np.asarray(payload_com, dtype=float))
        return self.tool_position + self.frames[self.n][:3, :3] @ c

    def gravity_vector(self, payload_kg=0.0, g=9.81, payload_com=None):
        """g(q) (N m, SX in q and p): joint torques that hold the arm and a payload (kg, float or SX;
        centre at payload_com, m, flange axes, default the tool point) still against gravity
        (m/s^2, along -z of the base), dV/dq."""
        T = self.frames
        V = 0
        for b in self._bodies_sym:
            pos = T[b.link] @ ca.vertcat(b.com, 1)
            V = V + g * b.mass * pos[2]
        V = V + g * payload_kg * self.payload_centre(payload_com)[2]
        return ca.jacobian(V, self.q).T

    @cached_property
    def _f_holding(self):
        pay = ca.SX.sym("payload")
        taus = [self.gravity_torque(q, pay) for q in self.torque_poses]
        return ca.Function("holding", [self.p, pay], [ca.horzcat(*taus)])

    @property
    def torque_poses(self):
        """Gravity-torque reference poses (rad): the arm's own (URDF arms' torque_poses), TORQUE_POSES
        for a 6-joint arm, else the zero pose."""
        if self.arm.torque_poses is not None:
            return tuple(np.array(q) for q in self.arm.torque_poses)
        return TORQUE_POSES if self.n == 6 else (np.zeros(self.n),)

    def holding_torques(self, p, payload_kg=0.0) -> np.ndarray:
        """Per joint, the largest |gravity torque| (N m) over TORQUE_POSES with a payload (kg)."""
        return np.abs(np.array(self._f_holding(p, payload_kg))).max(axis=1)

    # ---- CasADi functions ----------------------------------------------------------
    def function(self, name, expr, with_u=False):
        ins = [self.q, self.p]
        names = ["q", "p"]
        if with_u:
            ins.append(self._u)
            names.append("u")
        return ca.Function(name, ins, [expr], names, [name])

    @cached_property
    def _u(self):
        return ca.SX.sym("u", 3)

    @cached_property
    def f_A(self):
        return self.function("A", self.A)

    @cached_property
    def f_Jv(self):
        return self.function("J_v", self.Jv)

    @cached_property
    def f_J(self):
        return self.function("J", self.J)

    @cached_property
    def f_m_max(self):
        return self.function("m_max", self.m_max)

    @cached_property
    def f_m_dir(self):
        """Directional reflected mass m_u (kg), Eq 6/13; u is normalised inside."""
        u = self._u / ca.norm_2(self._u)
        return self.function("m_u", 1 / (u.T @ self.W @ u), with_u=True)

    @cached_property
    def f_bodies(self):
        """Numeric body list: per body [link, mass, com(3), inertia(9)] as rows."""
        rows = [ca.vertcat(b.link, b.mass, b.com, ca.reshape(b.inertia, 9, 1)).T for b in self._bodies_sym]
        return ca.Function("bodies", [self.p], [ca.vertcat(*rows)], ["p"], ["bodies"])

    def numeric_bodies(self, p):
        """[(label, link, mass kg, com m, inertia kg m^2)] at numeric design p."""
        M = np.array(self.f_bodies(p))
        return [(b.label, int(r[0]), float(r[1]), r[2:5].copy(), r[5:14].reshape(3, 3, order="F"))
                for b, r in zip(self._bodies_sym, M)]

    def link_totals(self, p):
        """Per link: total mass (kg) and COM (m, link frame) at numeric design p."""
        out = []
        bodies = self.numeric_bodies(p)
        for l in range(1, self.n + 1):
            bs = [b for b in bodies if b[1] == l]
            m = sum(b[2] for b in bs)
            c = sum((b[2] * b[3] for b in bs), np.zeros(3)) / m
            out.append((m, c))
        return out
