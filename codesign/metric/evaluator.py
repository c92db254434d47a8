"""Workspace metrics of a design on a pose sample, fast enough to sit inside an optimiser.

Per pose, the kinematic regressors (FactoredModel) are computed once; a new design
costs the coefficient vector c(p) and one compiled pass over the poses. The metric
M_gm is the median over the sample of the maximal reflected mass (section 2.7).

A "program" is a per-pose CasADi function (y, c) -> o (a few scalars) and its
vector-Jacobian product (y, c, w) -> w . do/dc (reverse mode), compiled with a batched, OpenMP-parallel driver: one pass
gives o for every pose, and another the weighted sum of the gradients over chosen
poses (all poses for a mean; the poses inside the smoothing band for a median).

The speed program's inputs are ys = [y; vec(G)] per pose and cs = [c; w] per design, w the
joint speed limits (rad/s). Under the reading speed_envelope = "pose_torque" the limits
depend on the pose (codesign.model.speed_limits): the program then takes ys = [y; vec(G); q]
and cs = [c; p] and computes the gravity torques g(q, p), the rated torques and the ratios
from the model's own symbols, so the reverse-mode pass gives the exact gradient wrt p.
"""
from __future__ import annotations

import copy
from functools import cached_property
import ctypes
import hashlib
import math
import weakref

import casadi as ca
import numpy as np

from codesign.codegen import build as codegen
from codesign.codegen import drivers
from codesign.errors import InputError
from codesign.infra.cache import cached_arrays, cached_record, digest, store_record
from codesign.infra.provenance import code_fingerprint
from codesign.model.factored import CoefficientLayout, FactoredModel
from codesign.model.speed_limits import joint_speed_limits, pose_speed_limits
from codesign.metric.sampling import PoseSample, arm_key, poses_sha256
from codesign.metric import registry
from codesign.metric.smoothing import K, dK, median_with_gradient, smooth_median

_L = ctypes.POINTER(ctypes.c_longlong)
_ptr = codegen.ptr

SPEED_OUTPUTS = registry.PROGRAM_OUTPUTS["speed"]
LIBRARY = "cs_eval"
# The pose data of this process's live evaluators, by content key (read-only arrays; weak: it keeps
# none alive). Evaluators whose configurations differ only by technology or readings (a sweep's,
# the report's) have the same pose data: one array in memory instead of one each (~150 MiB at the
# default sample), and no second read from the cache (~60 ms: its bytes and their check).
_LIVE_POSE_DATA: weakref.WeakValueDictionary = weakref.WeakValueDictionary()
# Columns of the report program (registry.report_outputs): what design_metrics reads, in one pass
# over the poses (the smooth forms of the speeds, costly powers, are left to the speed program)
MASS_REPORT = registry.report_outputs(False).names
SPEED_REPORT = registry.report_outputs(True).names[len(MASS_REPORT):]


def _driver(progs, funcs=()) -> str:
    """The evaluator library's C driver: the row maps of the pose data, each program with its
    gradient pass, and the report program (values only); funcs: the library's functions, whose
    programs then run a block of poses a call (codegen.simd; without them, the template that the
    cache key reads)."""
    names = [f"p_{k}" for k in progs] + [f"p_{k}_vjp" for k in progs] + ["p_report"]
    return drivers.driver(LIBRARY, maps=("pose_data", "pose_jac6"), programs=[(f"p_{k}", f"p_{k}_vjp") for k in progs],
                          batches=("p_report",), blocks={f.name(): f for f in funcs if f.name() in names})


def _check_widths(lib, progs, with_region: bool, lib_path):
    """Each compiled program writes as many values per pose as registry.PROGRAMS declares (the
    buffers the evaluator passes are sized from the declaration)."""
    want = {f"p_{k}": len(registry.PROGRAMS[k]) for k in progs}
    want["p_report"] = len(registry.report_outputs(with_region))
    for f, n in want.items():
        got = codegen.output_rows(lib, f)
        if got != n:
            raise RuntimeError(f"{lib_path}: {f} writes {got} values per pose, registry.PROGRAMS declares {n}")


def _checked(n):
    """A driver's return: its count, or -1 when a thread could not allocate its block rows."""
    if n < 0:
        raise MemoryError("the compiled evaluator could not allocate its work rows")
    return n


class _Program:
    def __init__(self, lib, f, g):
        self._batch = getattr(lib, f"cs_{f}_batch")
        self._wsum = getattr(lib, f"cs_{g}_wsum")
        self._batch.restype = self._wsum.restype = ctypes.c_longlong

    def batch(self, *args):
        return _checked(self._batch(*args))

    def wsum(self, *args):
        return _checked(self._wsum(*args))


def translation_rates(J):
    """Joint rates (rad/m, (poses, n, 3)) per unit end-effector velocity along x, y, z with the
    orientation held, for 6 x n Jacobians J (poses, 6, n). n > 6: the minimum-norm rates
    J^T (J J^T)^-1 [I3; 0] (Moore-Penrose); n < 6 cannot hold the orientation in general."""
    npose, _, nj = J.shape
    if nj < 6:
        raise InputError(f"speed metrics with motion = translation need at least 6 joints, got {nj}; "
                         f"use the reading motion = min_norm")
    rhs = np.broadcast_to(np.eye(6)[:, :3], (npose, 6, 3))
    return np.swapaxes(J, 1, 2) @ np.linalg.solve(J @ np.swapaxes(J, 1, 2), rhs)


def _payload(payload_kg, payload_com):
    """(kg, m or None) after checks: the payload of the pose_torque speed limits."""
    if isinstance(payload_kg, bool) or not isinstance(payload_kg, (int, float, np.floating)) \
            or not math.isfinite(payload_kg) or payload_kg < 0:
        raise InputError(f"payload_kg: expected a finite number >= 0 (kg), got {payload_kg!r}")
    if payload_com is None:
        return float(payload_kg), None
    com = np.asarray(payload_com, dtype=float) if np.size(payload_com) == 3 else None
    if com is None or not np.all(np.isfinite(com)):
        raise InputError(f"payload_com: expected 3 finite numbers (m, flange axes) or None, got {payload_com!r}")
    return float(payload_kg), tuple(float(x) for x in com.ravel())


def _frozen(*arrays):
    """The arrays, made read-only: kept results are shared by every caller at their design."""
    for a in arrays:
        a.setflags(write=False)
    return arrays


class WorkspaceEvaluator:
    """Metrics of designs of one ArmModel on one PoseSample, through compiled C.

    region/smoothing: when a body region is given, the speed program (ISO safe speed,
    reachable speed under the motor speed limits, achievable safe speed) is compiled too.
    payload_kg (kg, >= 0) / payload_com (m, 3 numbers in flange axes from the tool point, or
    None: the tool point): the payload whose gravity torque the reading speed_envelope =
    "pose_torque" counts in each pose's joint speed limits (the task's payload), and that the reading
    payload_in_effective_mass adds to the reflected mass of the safe speed; unused by the other
    readings. The compiled library is keyed by its generated source, which holds them, and found
    again from its inputs (_library) without generating that source.
    """

    def __init__(self, model, sample: PoseSample, region=None, smoothing=0.02, flags=codegen.DEFAULT_FLAGS,
                 payload_kg=0.0, payload_com=None):
        self.model = model
        self.region, self.smoothing = region, smoothing
        self.payload_kg, self.payload_com = _payload(payload_kg, payload_com)
        self.pose_torque = region is not None and model.readings.speed_envelope == "pose_torque"
        progs = ("mass", "mrm") + (("speed",) if region is not None else ())
        lib_path, built = self._library(progs, flags)
        self.lib_path = lib_path
        lib = codegen.load(lib_path)
        self.programs = {k: _Program(lib, f"p_{k}", f"p_{k}_vjp") for k in progs}
        self._report_batch = lib.cs_p_report_batch
        self._report_batch.restype = ctypes.c_longlong
        self.n_y, self.n_terms = built["n_y"], built["n_terms"]
        self.coef_layout = CoefficientLayout(self.n_terms, model.n)
        _check_widths(lib, progs, region is not None, lib_path)
        self._pose_data_funcs = built["pose_funcs"]
        self._map_pose_data = codegen.row_map(lib, "pose_data", self.n_y)
        self._map_jac6 = codegen.row_map(lib, "pose_jac6", 6 * model.n)
        self.lib = lib
        self._coef_jac = built.get("f_coef_jac") or ca.Function.deserialize(built["coef_jac"])
        if region is not None and not self.pose_torque:
            wl = joint_speed_limits(model)
            self._speed_limits = ca.Function("w", [model.p], [wl, ca.densify(ca.jacobian(wl, model.p))])
        self._set_sample(sample)

    @cached_property
    def factored(self) -> FactoredModel:
        """The model's design/pose split (symbolic; built when the library is compiled, or on demand)."""
        return FactoredModel(self.model)

    # ---- the compiled library -------------------------------------------------------
    def _library(self, progs, flags):
        """(library path, its record): the record (`evaluators/`) names the compiled library and
        holds the design-side coefficient function, keyed by what decides the generated source
        (_inputs_key), so a warm start finds both without building the symbolic model or the C
        source. The library is verified as always (codegen.build); a bad one is rebuilt."""
        key = self._inputs_key(progs, flags)
        built = {}

        def compile_now():
            built.update(self._compile(progs, flags))
            return {k: v for k, v in built.items() if k != "f_coef_jac"}
        record = cached_record("evaluators", key, compile_now,
                               valid=lambda r: {"entry", "library_key", "n_y", "n_terms", "pose_funcs",
                                                "coef_jac"} <= set(r))
        lib = codegen.cached_library(record["entry"], record["library_key"], LIBRARY)
        if lib is None:                   # damaged or deleted since: compile again, record again
            built.update(self._compile(progs, flags))
            record = {k: v for k, v in built.items() if k != "f_coef_jac"}
            store_record("evaluators", key, record)
            lib = codegen.cached_library(record["entry"], record["library_key"], LIBRARY)
        return lib, (built or record)

    def _inputs_key(self, progs, flags) -> str:
        """Everything the generated library and the coefficient function depend on, without the
        symbolic model: the arm's files, the technologies (the catalogue's content), the readings,
        the wrist, the region, the smoothing, the payload, the programs, the driver's C source,
        the package's code, CasADi's version, the compiler and the flags."""
        m = self.model
        driver = _driver(progs)
        cc = codegen.find_compiler()
        return digest("evaluator", arm_key(m.arm), m.technologies, repr(m.technology_records), m.catalogue.key,
                      repr(m.readings), m.wrist_delocalised, repr(self.region), self.smoothing, self.payload_kg,
                      self.payload_com, progs, driver, drivers.block_templates(),
                      code_fingerprint(("records", "model", "metric", "codegen")),
                      ca.__version__, codegen.compiler_identity(cc), tuple(flags))

    def _report_function(self, y, c, pose_outs, speed):
        """p_report(y, [c; (w or p); c_structure; c_actuator]) -> registry.report_outputs: the
        per-pose values of design_metrics in one pass. The masked coefficient vectors
        are inputs of their own (a renaming of c), so each column is the same expression, hence the
        same number, as in the separate programs; but in the actuator-only column the structure
        coefficients, which the mask zeroes, are the constant 0, so CasADi drops the terms they
        multiply (A_a is diagonal): x + 0 y = x exactly for finite y, so the values are the masked
        program's bit for bit (tests/test_report_pass.py), and an `all` design takes 12 % less time
        (117 against 134 ms over 115,232 poses on one thread, `python benchmarks/bench_metric_sets.py`,
        AMD EPYC, load 2.7)."""
        c_s, c_a = ca.SX.sym("c_s", c.shape[0]), ca.SX.sym("c_a", c.shape[0])
        c_a_only = ca.SX(c_a)
        c_a_only[self.factored.coef_layout.structure] = 0     # what CoefficientLayout.mask(..., "actuator") zeroes
        m_max = pose_outs["m_max"]
        outs = {**pose_outs, "m_max_structure": ca.substitute(m_max, c, c_s),
                "m_max_actuator": ca.substitute(m_max, c, c_a_only)}
        yy, cc = y, c
        if speed is not None:
            yy, cc, speed_outs = speed
            outs = {**speed_outs, **outs}
        o = ca.densify(ca.vertcat(*registry.report_outputs(speed is not None).ordered(outs)))
        return ca.Function("p_report", [yy, ca.vertcat(cc, c_s, c_a)], [o], ["y", "c"], ["o"])

    def _compile(self, progs, flags) -> dict:
        """Build the symbolic programs, generate and compile (or find) the library."""
        model, F, region = self.model, self.factored, self.region
        y, c, _, _ = F.pose_expressions
        pose_outs = F.pose_outputs
        outs_of = {"mass": pose_outs, "mrm": pose_outs}
        if region is not None:
            G = ca.SX.sym("G", model.n, 3)
            if self.pose_torque:     # limits of q and p: the pose's angles and the design ride along
                w = pose_speed_limits(model, self.payload_kg, self.payload_com)
                ys = ca.vertcat(y, ca.vec(G), model.q)
                cs = F.coef_layout.join(c, model.p)
            else:
                w = ca.SX.sym("w", model.n)
                ys = ca.vertcat(y, ca.vec(G))
                cs = F.coef_layout.join(c, w)
            _, _, outs_of["speed"] = F.speed_expressions(region, G, w, self.smoothing, self.payload_kg)
        funcs = []
        for name in progs:
            yy, cc = (ys, cs) if name == "speed" else (y, c)
            o = ca.densify(ca.vertcat(*registry.PROGRAMS[name].ordered(outs_of[name])))     # the declared order
            funcs.append(ca.Function(f"p_{name}", [yy, cc], [o], ["y", "c"], ["o"]))
            wo = ca.SX.sym("w", o.shape[0])
            funcs.append(ca.Function(f"p_{name}_vjp", [yy, cc, wo], [ca.densify(ca.gradient(ca.dot(wo, o), cc))],
                                     ["y", "c", "w"], ["g"]))
        funcs.append(F.f_pose_data)
        jac6 = ca.Function("pose_jac6", [model.q], [ca.densify(ca.vec(ca.substitute(
            model.J, model.p, ca.DM(model.design()))))], ["q"], ["J"])
        funcs.append(jac6)
        speed = (ys, cs, outs_of["speed"]) if region is not None else None
        funcs.append(self._report_function(y, c, pose_outs, speed))
        _, entry = codegen.build_library(funcs, LIBRARY, _driver(progs, funcs), flags)
        return {"entry": entry.name, "library_key": entry.name[len(LIBRARY) + 1:], "n_y": F.n_y,
                "n_terms": F.n_terms,
                # the pose functions' own content: another technology shares the pose data
                "pose_funcs": hashlib.sha256((F.f_pose_data.serialize() + jac6.serialize()).encode()).hexdigest(),
                "coef_jac": F.f_coef_jac.serialize(), "f_coef_jac": F.f_coef_jac}

    # ---- sample-side (design-independent) data --------------------------------------
    def _set_sample(self, sample: PoseSample, rows_of=None):
        """The design-independent pose data of a sample, once: regressors Y and the joint-rate
        map G. rows_of: an evaluator whose sample starts with this one's poses (a sub-sample):
        its rows are shared. Otherwise Y comes from the cache (`pose_data`), keyed by the
        poses' bytes and the per-pose functions that made it, else it is computed and kept."""
        self.sample = sample
        self._memo = {}
        if rows_of is not None:
            self.Y = rows_of.Y[:sample.n]
            return
        q = np.ascontiguousarray(sample.q, dtype=float)
        key = self._pose_data_key(q, sample.poses_digest())
        Y = _LIVE_POSE_DATA.get(key)
        if Y is None:
            # an entry of another width (another column selection) is recomputed, never read as Y
            Y = cached_arrays("pose_data", key, lambda: {"Y": self._pose_data(q)}, large=True,
                              valid=lambda a: a["Y"].shape == (q.shape[0], self._width()))["Y"]
            Y = np.ascontiguousarray(Y, dtype=float)
            Y.setflags(write=False)            # shared by every evaluator of the same pose data
            _LIVE_POSE_DATA[key] = Y
        self.Y = Y

    def _pose_data_key(self, q, poses_digest=None) -> str:
        """Content key of the pose data of poses q: the poses, the per-pose functions (their
        serialised expression graphs) and the choices that shape the rows."""
        poses = poses_digest or poses_sha256(q)       # the sample's stored digest, if known
        return digest("pose_data", poses, q.shape, self._pose_data_funcs,
                      self.model.readings.motion, self.region is not None, self.pose_torque,
                      code_fingerprint(("metric/evaluator.py",)))

    def _width(self) -> int:
        """Columns of Y per pose: the stored pose regressors (n_y: the distinct ones that are not
        zero, FactoredModel), G (with a region, 3 n) and q (pose_torque, n)."""
        nj = self.model.n
        return self.n_y + (3 * nj if self.region is not None else 0) + (nj if self.pose_torque else 0)

    def _pose_data(self, q) -> np.ndarray:
        """Y (poses x width): the pose regressors, then (with a region) the joint-rate map G
        column-major per pose, then (pose_torque) the joint angles."""
        n, ny = q.shape[0], self.n_y
        nj = self.model.n
        Y = np.empty((n, self._width()))
        if self.region is None:
            return self._map_pose_data(q, Y)
        Y[:, :ny] = self._map_pose_data(q)
        J = self._map_jac6(q).reshape(n, nj, 6).transpose(0, 2, 1)        # column-major -> (n, 6, nj)
        if self.model.readings.motion == "translation" and nj == 6:
            G = np.linalg.solve(J, np.broadcast_to(np.eye(6)[:, :3], (n, 6, 3)))
        elif self.model.readings.motion == "translation":
            G = translation_rates(J)
        else:
            Jv = J[:, :3, :]
            G = np.swapaxes(Jv, 1, 2) @ np.linalg.inv(Jv @ np.swapaxes(Jv, 1, 2))
        Y[:, ny:ny + 3 * nj] = G.transpose(0, 2, 1).reshape(n, 3 * nj)   # column-major nj x 3 per pose
        if self.pose_torque:
            Y[:, ny + 3 * nj:] = q
        return Y

    def for_sample(self, sample: PoseSample) -> "WorkspaceEvaluator":
        """An evaluator of the same compiled model on another sample (no recompilation; a
        sample made of this one's first poses, as staged.subsample makes, shares its rows)."""
        other = copy.copy(self)
        other._memo = {}
        prefix = sample.n <= self.n and np.array_equal(sample.q, self.sample.q[:sample.n])
        other._set_sample(sample, rows_of=self if prefix else None)
        return other

    @property
    def n(self):
        return self.sample.n

    # ---- design-side --------------------------------------------------------------
    def coefficients(self, p, speed=False):
        """Design-side program input and its Jacobian wrt p: c (and, speed=True, the joint speed
        limits w in rad/s, or p itself under pose_torque, with the identity as Jacobian). The last
        design's are kept (an objective and a metric row ask at the same design)."""
        p = np.asarray(p, dtype=float)
        return self._kept(("coefficients", bool(speed)), p.tobytes(), lambda: _frozen(*self._coefficients(p, speed)))

    def _kept(self, slot, key, compute):
        """compute() for `key`, kept in `slot` until another key is asked there: the objective and
        the constraints of an NLP iterate, and IPOPT's value then gradient requests, evaluate the
        same design (one slot per kind of work, the last design each)."""
        memo = self.__dict__.setdefault("_memo", {})
        kept = memo.get(slot)
        if kept is None or kept[0] != key:
            kept = memo[slot] = (key, compute())
        return kept[1]

    def _coefficients(self, p, speed):
        c, dc = self._coef_jac(np.asarray(p, dtype=float))
        c, dc = np.asarray(c, dtype=float).ravel(), np.asarray(dc, dtype=float)
        if speed and self.pose_torque:
            p = np.asarray(p, dtype=float).ravel()
            c = self.coef_layout.join(c, p)
            dc = np.vstack([dc, np.eye(p.size)])
        elif speed:
            w, dw = self._speed_limits(np.asarray(p, dtype=float))
            c = self.coef_layout.join(c, np.asarray(w, dtype=float).ravel())
            dc = np.vstack([dc, np.asarray(dw)])
        return c, dc

    def _run(self, prog, c):
        """The per-pose outputs of program prog at c (the last pass of each program kept)."""
        return self._kept(prog, c.tobytes(), lambda: _frozen(self._run_uncached(prog, c))[0])

    def _run_uncached(self, prog, c):
        pr = self.programs[prog]
        n_out = len(registry.PROGRAMS[prog])
        O = np.empty((self.n, n_out))
        pr.batch(_ptr(self.Y), ctypes.c_longlong(self.Y.shape[1]), ctypes.c_longlong(self.n), _ptr(c), _ptr(O))
        return O

    def _wsum(self, prog, c, dc, W):
        """Gradient wrt p of sum_i sum_j W[i, j] o_j(pose i) (W: n x n_out, sparse rows)."""
        idx = np.flatnonzero(np.any(W != 0, axis=1)).astype(np.int64)
        Wsel = np.ascontiguousarray(W[idx])
        g = np.zeros(c.size)
        self.programs[prog].wsum(_ptr(self.Y), ctypes.c_longlong(self.Y.shape[1]), ctypes.c_longlong(idx.size),
                                 idx.ctypes.data_as(_L), _ptr(Wsel), _ptr(c), _ptr(g))
        return g @ dc

    def masses(self, p, part="total"):
        """Maximal reflected mass (kg) of every pose. part: 'total', 'structure' (A_s alone)
        or 'actuator' (A_a alone), as in the paper's Figures 8a-8c."""
        c, _ = self.coefficients(p)
        return self._run("mass", self.coef_layout.mask(c, part))[:, registry.PROGRAMS["mass"].column("m_max")]

    def masses_and_mrm(self, p):
        """Maximal and direction-averaged reflected mass (kg) of every pose."""
        c, _ = self.coefficients(p)
        cols = registry.PROGRAMS["mrm"].columns(self._run("mrm", c))
        return cols["m_max"], cols["mrm"]

    def report(self, p) -> dict:
        """Per pose, in one pass: MASS_REPORT (kg: maximal reflected mass, direction-averaged,
        structure only, actuators only) and, with a region, SPEED_REPORT (m/s)."""
        c, _ = self.coefficients(p, speed=self.region is not None)
        lay = self.coef_layout
        base, _ = lay.split(c)
        c_all = np.ascontiguousarray(np.concatenate([c, lay.mask(base, "structure"), lay.mask(base, "actuator")]))
        outs = registry.report_outputs(self.region is not None)
        O = np.empty((self.n, len(outs)))
        _checked(self._report_batch(_ptr(self.Y), ctypes.c_longlong(self.Y.shape[1]), ctypes.c_longlong(self.n),
                                    _ptr(c_all), _ptr(O)))
        return outs.columns(O)

    def speeds(self, p) -> dict:
        """Per pose (SPEED_OUTPUTS): m_max kg, v_safe, v_reach, achievable m/s (+ smooth forms)."""
        self._need_speed()
        c, _ = self.coefficients(p, speed=True)
        return registry.PROGRAMS["speed"].columns(self._run("speed", c))

    def joint_speed_limits(self, p) -> np.ndarray:
        """Joint speed limits (rad/s, poses x n) of design p on this sample: the same limits at
        every pose, except under the reading speed_envelope = "pose_torque" (from the speed
        program's own symbolic limits, evaluated pose by pose)."""
        self._need_speed()
        p = np.asarray(p, dtype=float)
        if not self.pose_torque:
            w = np.asarray(self._speed_limits(p)[0], dtype=float).ravel()
            return np.broadcast_to(w, (self.n, w.size)).copy()
        f = self.__dict__.get("_f_pose_limits")
        if f is None:
            m = self.model
            f = ca.Function("w_pose", [m.q, m.p], [pose_speed_limits(m, self.payload_kg, self.payload_com)])
            self._f_pose_limits = f
        return np.asarray(f.map(self.n)(self.sample.q.T, p), dtype=float).T

    def _need_speed(self):
        if self.region is None:
            raise InputError("speed metrics need an evaluator built with a body region")

    def objective(self, p, metric="M_gm_smooth", eps=0.02):
        """(value, gradient wrt p) of a registered workspace metric (codesign.metric.registry),
        by name or alias ('median', 'median_smooth', 'mrm', 'mean'). eps: relative band of the
        smooth median, or the band of the smoothed fraction."""
        spec, c, dc, O, val, w = self._reduced(p, metric, eps)
        W = np.zeros((self.n, O.shape[1]))
        W[:, spec.column] = w
        return val, self._wsum(spec.program, c, dc, W)

    def objective_value(self, p, metric="M_gm_smooth", eps=0.02) -> float:
        """The value of objective(p, metric, eps) alone: the pass over the poses and its reduction,
        without the gradient's reverse pass (a line search's trial points). The pass is kept, so
        objective() at the same design then costs the reverse pass only."""
        return self._reduced(p, metric, eps)[4]

    def _reduced(self, p, metric, eps):
        """(metric spec, c, dc/dp, the program's per-pose outputs, the metric's value, its weights
        on the poses' values of the metric's column)."""
        spec = registry.metric(metric)
        if spec.needs_region:
            self._need_speed()
        p = np.asarray(p, dtype=float)
        # IPOPT asks for the value at a trial point, then for the gradient at the accepted one; one
        # slot per metric: an objective and a metric row alternate
        return self._kept(("reduced", spec.name), (float(eps), p.tobytes()), lambda: self._reduce(spec, p, eps))

    def _reduce(self, spec, p, eps):
        c, dc = self.coefficients(p, speed=spec.needs_region)
        O = self._run(spec.program, c)
        x = O[:, spec.column]
        n = self.n
        if spec.reduction == "median":
            val, w = median_with_gradient(x)
        elif spec.reduction == "smooth_median":
            # v_safe is monotone in m, so the median of v_safe is v_safe at the median m
            val, w = smooth_median(x, eps)
        elif spec.reduction == "mean":
            val, w = float(x.mean()), np.full(n, 1.0 / n)
        else:                                                   # smooth_fraction
            val, w = float(K(x / eps).mean()), dK(x / eps) / (eps * n)
        return spec, c, dc, O, float(val), w
