"""Per-point quantities of a path at a design: CasADi functions of (q, q', q'', region, p).

At a path point with joint angles q, q' = dq/ds and q'' = d^2q/ds^2, the inverse dynamics of
codesign.model.dynamics (payload included) along the path is, with b = s_dot^2 and a = s_ddot,

    tau = A_t(q) (q' a + q'' b) + B(q'; q') b + g(q) = m(s) a + c(s) b + g(s),

m = tau(q, 0, q') - g and c = tau(q, q', q'') - g (B the Christoffel form), so the torque
coefficients come from the model's own inverse dynamics (`Dynamics.f_inverse_dynamics`).
The tool point moves at p' s_dot with p' = J_v q'. The reflected mass in the direction of
motion u = p'/|p'| (Haddadin et al. 2012) is m_u = (u^T Lambda_v^-1 u)^-1 with the payload in
the mass matrix (readings (d), (g) as everywhere: ArmModel.operational_inverse); written
m_u = (|p'|^2 + e) / (p'^T W p' + e tr(W)/3), e = 1e-12 m^2, so a point where the tool point
does not translate (|p'| = 0, no safety limit) stays finite. Its permissible speed under the
region (k N/m, m_H kg, F N: the force limit of the reading `contact`, transient = 2x
quasi-static) is v_perm = F / sqrt(k m_eff(m_u, m_H)) under the reading's collision model
(codesign.model.safety.effective_mass), and v_alt the same under the other model.

Design-only limits (SX in p): rated torque T_j (N m), continuous torque T_j / OL_j, the joint
speed limit w_j (rad/s, codesign.model.speed_limits at the motor's no-load speed, with the
arm's cap), and the joint rates at which the motor envelope's voltage-limited line starts and
reaches zero torque: w_base_j = base_speed / (r_p i_j), w_0,j = max_speed / (r_p i_j)
(codesign.model.motor_envelope).

`PathProgram` evaluates them on a whole grid (one mapped call) with exact Jacobians in p, from C
libraries of the same expressions (codesign.codegen.build, cached; CasADi's SX virtual machine
without a compiler): the per-point values dominate a cycle co-design's iteration.
"""
from __future__ import annotations

import sys
from collections import OrderedDict

import casadi as ca
import numpy as np

from codesign.codegen import build as codegen
from codesign.infra.cache import digest
from codesign.infra.provenance import code_fingerprint
from codesign.infra.recent import kept_newest
from codesign.records.content_key import arm_key
from codesign.model.dynamics import Dynamics
from codesign.model.safety import effective_mass
from codesign.model.speed_limits import joint_speed_limits
from codesign.solve.task_constraints import overload_factors

# The long per-point bodies (Jacobian, Hessian) cut into chunk functions before compiling them
# (codesign.codegen.split; compiler.py's PATH_FLAGS): benchmarks/bench_path.py --flags turns it off
# to time the whole-body libraries of the same flags.
SPLIT = True

DIRECTION_EPS = 1e-12        # m^2, regularises m_u where the tool point does not translate
POINT_ROWS = ("m", "c", "g")  # blocks of n rows each, then pnorm, m_u, v_perm, v_alt, |q'| (n)
POINT_FUNCTIONS = ("path_point", "path_point_jac", "path_point_hess")
_UNCOMPILED_WARNED = []      # the no-compiler warning is printed once per process
_LOADED = {}                 # library key -> its loaded external (once per process)
_FUNCTIONS: OrderedDict = OrderedDict()   # path_functions: content key -> PathFunctions, the newest last
FUNCTIONS_KEPT = 4           # a few models' (each some MB of SX graphs)


def point_size(n):
    return 4 * n + 4


def design_size(n):
    return 5 * n


class PathFunctions:
    """The symbolic per-point and design functions of one model and payload."""

    def __init__(self, model, payload):
        self.model = m = model
        dyn = Dynamics(m)
        m_pl, I_pl, c_pl = payload
        n = m.n
        dq, ddq = ca.SX.sym("dq", n), ca.SX.sym("ddq", n)
        reg = ca.SX.sym("region", 3)                  # k N/m, m_H kg, F N
        ID = dyn.f_inverse_dynamics
        pl = (float(m_pl), ca.DM(np.asarray(I_pl, dtype=float)), ca.DM(np.asarray(c_pl, dtype=float)))
        zero = ca.DM.zeros(n)
        g = ID(m.q, m.p, zero, zero, *pl)
        mc = ID(m.q, m.p, zero, dq, *pl) - g
        cc = ID(m.q, m.p, dq, ddq, *pl) - g
        sym = ca.vertcat(dyn.m_pl, ca.vec(dyn.I_pl), dyn.c_pl)
        val = ca.vertcat(pl[0], ca.vec(pl[1]), pl[2])
        A_t = ca.substitute(dyn.A_total, sym, val)
        W = m.operational_inverse(A_t)
        v = m.Jv @ dq
        e = DIRECTION_EPS
        m_u = (ca.dot(v, v) + e) / (ca.dot(v, W @ v) + e * ca.trace(W) / 3)
        pnorm = ca.sqrt(ca.dot(v, v))
        k, m_H, F = reg[0], reg[1], reg[2]
        alt = m.readings.replace(collision_model="paper_eq1" if m.readings.collision_model == "iso_reduced_mass"
                                 else "iso_reduced_mass")
        v_perm = F / ca.sqrt(k * effective_mass(m_u, m_H, m.readings))
        v_alt = F / ca.sqrt(k * effective_mass(m_u, m_H, alt))
        out = ca.vertcat(mc, cc, g, pnorm, m_u, v_perm, v_alt, ca.fabs(dq))
        ins, names = [m.q, dq, ddq, reg, m.p], ["q", "dq", "ddq", "region", "p"]
        self.f_point = ca.Function("path_point", ins, [out], names, ["y"])
        self.f_point_jac = ca.Function("path_point_jac", ins, [out, ca.jacobian(out, m.p)], names, ["y", "dy_dp"])
        self.f_point_hess = None                # point_function("path_point_hess") builds it on first use
        ratios, torques, _, _ = m.layout.split(m.p)
        OL = overload_factors(m)
        w_lim = joint_speed_limits(m, "no_load")
        w0, wb = [], []
        for j, t in enumerate(m.technology_records):
            motor = m.catalogue.motor_of(t)
            r = t.pre_clutch_ratio * ratios[j]
            w0.append(motor.max_speed / r)
            wb.append(motor.base_speed / r)
        d = ca.vertcat(torques, torques / ca.DM(OL), w_lim, *w0, *wb)
        self.f_design = ca.Function("path_design", [m.p], [d], ["p"], ["d"])
        self.f_design_jac = ca.Function("path_design_jac", [m.p], [d, ca.jacobian(d, m.p)], ["p"], ["d", "dd_dp"])
        self.library_keys = {}                  # _compiled's keys of these functions (serialising them costs)

    @property
    def functions(self):
        """The functions `codegen` exports."""
        return [self.f_point, self.f_point_jac, self.f_design, self.f_design_jac]

    def point_function(self, name: str) -> ca.Function:
        """The per-point function `name` (POINT_FUNCTIONS); path_point_hess (q, dq, ddq, region, p,
        mu) -> d2(mu^T y)/dp2, the per-point values' Hessian in p weighted by mu (one per row of y),
        is built on first use (the one-NLP cycle co-design needs it, a fixed design does not)."""
        if name == "path_point_hess" and self.f_point_hess is None:
            ins = self.f_point.sx_in()
            mu = ca.SX.sym("mu", self.f_point.size1_out(0))
            H = ca.hessian(ca.dot(mu, self.f_point(*ins)), ins[4])[0]
            self.f_point_hess = ca.Function("path_point_hess", ins + [mu], [H],
                                            self.f_point.name_in() + ["mu"], ["d2y_dp2"])
        return {"path_point": self.f_point, "path_point_jac": self.f_point_jac,
                "path_point_hess": self.f_point_hess}[name]


def functions_key(model, payload) -> str:
    """What PathFunctions(model, payload) depends on, without the symbolic model: the arm's record
    and files, the technologies (the catalogue's content), the readings, the wrist and the payload
    (kg; kg m^2; m), as the evaluators' libraries are keyed. A key within one process (path_functions),
    so the package's code, which cannot change there, is not part of it."""
    m_pl, I_pl, c_pl = payload
    return digest("path_functions", arm_key(model.arm), model.technologies, repr(model.technology_records),
                  model.catalogue.key, repr(model.readings), model.wrist_delocalised, float(m_pl),
                  np.asarray(I_pl, dtype=float).tolist(), np.asarray(c_pl, dtype=float).tolist())


def path_functions(model, payload) -> PathFunctions:
    """PathFunctions(model, payload), or the one this process built for a model of the same content
    (functions_key): the points of a cycle-time front, a staged solve's NLPs and the report's
    fixed-design profiles each build an ArmModel of their own, and the same per-point functions,
    their derivatives and their compiled libraries' lookups cost some 0.3 s per PathProgram."""
    return kept_newest(_FUNCTIONS, functions_key(model, payload), lambda: PathFunctions(model, payload),
                       FUNCTIONS_KEPT)


def region_vector(region, readings):
    """(k N/m, m_H kg, permissible force N) of a BodyRegion under the reading `contact`."""
    return np.array([region.k, region.m_H, region.force_limit(readings.contact)])


class PathProgram:
    """The per-point quantities of a gridded path, evaluated at designs p (numeric)."""

    def __init__(self, model, payload, grids, regions, compiled=None):
        """grids: SegmentGrid per segment; regions: the BodyRegion of each segment; compiled: the
        per-point functions from C libraries (codesign.codegen.build at PATH_FLAGS, content-keyed in
        the compile cache, each built on first use) or CasADi's SX virtual machine (False); None:
        compiled where a C compiler works, else the virtual machine with a one-line warning; True:
        compiled or a CompilerError. The values are the same either way (the same expression graph)."""
        self.model, self.grids = model, grids
        self.funcs = path_functions(model, payload)
        self.Q = np.vstack([gr.q for gr in grids]).T
        self.dQ = np.vstack([gr.dq for gr in grids]).T
        self.ddQ = np.vstack([gr.ddq for gr in grids]).T
        self.R = np.hstack([np.tile(region_vector(r, model.readings)[:, None], (1, len(gr.s)))
                            for gr, r in zip(grids, regions)])
        self.K = self.Q.shape[1]
        self.compiled = compiled
        self._point, self._maps = {}, {}
        self._design, self._design_jac = self.funcs.f_design, self.funcs.f_design_jac   # a few SX nodes

    def point_function(self, name: str, differentiable: bool = False) -> ca.Function:
        """The per-point function `name` (POINT_FUNCTIONS) of one grid point, compiled or SX (see
        __init__); a Function of MX or numbers alike, to be mapped over the grid. differentiable:
        CasADi can differentiate it (compiled: its library also holds the exact Jacobian, which
        an NLP's construction asks for; 11 s more to compile path_point, so only where needed)."""
        key = (name, differentiable)
        if key not in self._point:
            f = self.funcs.point_function(name)
            self._point[key] = f if self.compiled is False else \
                _compiled(f, required=self.compiled is True, differentiable=differentiable, keys=self.funcs.library_keys)
        return self._point[key]

    def mapped(self, name: str, differentiable: bool = False) -> ca.Function:
        """point_function(name, differentiable) mapped over the K grid points (inputs and outputs K
        columns wide)."""
        key = (name, differentiable)
        if key not in self._maps:
            self._maps[key] = self.point_function(name, differentiable).map(self.K)
        return self._maps[key]

    @property
    def n_rows(self):
        return point_size(self.model.n)

    def values(self, p):
        """(Y (4n+4, K), D (5n,)) at numeric design p: the stacked per-point rows and the design limits."""
        Y = np.array(self.mapped("path_point")(self.Q, self.dQ, self.ddQ, self.R, p))
        return Y, np.array(self._design(p)).ravel()

    def jacobians(self, p):
        """(Y, dY/dp (4n+4, K, n_p), D, dD/dp (5n, n_p)) at numeric design p."""
        Y, J = self.mapped("path_point_jac")(self.Q, self.dQ, self.ddQ, self.R, p)
        Y, J = np.array(Y), np.array(J)
        npar = self.model.n_design
        J = J.reshape(Y.shape[0], self.K, npar)
        D, DJ = self._design_jac(p)
        return Y, J, np.array(D).ravel(), np.array(DJ)


def _compiled(f: ca.Function, required: bool, differentiable: bool = False, keys: dict | None = None) -> ca.Function:
    """f from its C library as a casadi external; differentiable: the library also holds
    jac_<name>, f's exact Jacobian, which the external then offers to CasADi's AD. Without a
    usable compiler, f itself (SX) unless required.

    The library is found through a record keyed by f's serialised expression graph (0.03 to 0.1 s,
    against 0.07 to 0.8 s to generate its C and Jacobian), the compiler and the flags (PATH_FLAGS, or
    PATH_AD_FLAGS for the differentiable one), and loaded
    once per process; the library itself is verified on load (codegen.build.cached_library). keys: where
    the key is kept for the same f (its PathFunctions' library_keys: f's graph is serialised once)."""
    name = f.name() + ("_ad" if differentiable else "")
    try:
        cc = codegen.find_compiler()
        # the long bodies cut into chunks (codegen.split): -Og compiles them in seconds, not a minute;
        # the differentiable library (values and their Jacobian of every input) at -O0 (compiler.py)
        flags = codegen.PATH_AD_FLAGS if differentiable else codegen.PATH_FLAGS
        slot = (name, cc, tuple(flags), SPLIT)
        key = None if keys is None else keys.get(slot)
        if key is None:
            key = digest("path_point_library", name, f.serialize(), ca.__version__, codegen.compiler_identity(cc),
                         tuple(flags), SPLIT and code_fingerprint(("codegen/split.py",)))
            if keys is not None:
                keys[slot] = key
        if key not in _LOADED:
            lib = codegen.recorded_library("path_point_library", key, name,
                                           lambda: [f, f.jacobian()] if differentiable else [f], flags,
                                           split=SPLIT)
            _LOADED[key] = ca.external(f.name(), str(lib))
        return _LOADED[key]
    except codegen.CompilerError as exc:
        if required:
            raise
        if not _UNCOMPILED_WARNED:
            _UNCOMPILED_WARNED.append(True)
            print(f"codesign: warning: the path's per-point functions run uncompiled (slower): {exc}".splitlines()[0],
                  file=sys.stderr)
        return f

