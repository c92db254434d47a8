"""Entry points: the safe cycle time of a path at a design, its gradient, per technology.

`PathCycle(model, spec)` grids the path (codesign.path.geometry), builds its per-point program
(codesign.path.pointwise) and its parametric time-optimal NLP (codesign.path.topp) once; then
`solve(p)` gives the time-optimal profile at any design p and `time_and_gradient(p)` the cycle
time with its exact gradient in p: dT/dp = (dT/dP) (dP/dp), dT/dP the IPOPT solution's
parameter multipliers (the envelope theorem: the sensitivity of the optimal value) and dP/dp
the per-point program's Jacobian. `evaluate_path` is the Python API of `codesign evaluate --path`.
"""
from __future__ import annotations

import dataclasses
from collections import OrderedDict

import numpy as np

from codesign.errors import InputError
from codesign.infra import interrupt
from codesign.infra.recent import kept_newest
from codesign.model.arm_model import ArmModel
from codesign.path.geometry import segment_grids
from codesign.path.pointwise import PathProgram
from codesign.path.profile import profile_table, segment_summary
from codesign.path.spec import load_path_file
from codesign.path.topp import ToppNLP
from codesign.records.content_key import arm_key
from codesign.records.design_point import DesignPoint, Setup, gather

# the keywords of evaluate_path: a design's and a setup's fields (the payload is the path file's)
PATH_FIELDS = ("technologies", "ratio", "ratios", "torques", "reach", "wrist_position", "wrist_at_elbow", "arm",
               "catalogue", "readings")


class NotConverged(InputError):
    """The time-optimal profile did not converge (no result is reported)."""


class PathCycle:
    def __init__(self, model, spec, p_nominal=None, grid_points=None, compiled=None, options=None, grids=None):
        """model: an ArmModel; spec: a PathSpec; p_nominal: the design at which straight segments are
        solved by IK (default the model's default design); grid_points: intervals per segment
        (default spec.grid_points); compiled: the per-point functions from C (True), CasADi's SX
        virtual machine (False) or C where a compiler works (None; PathProgram); options: IPOPT
        options of the profile NLP; grids: the segments' SegmentGrids if already solved (another
        PathCycle's `grids` of the same kinematics, reach and grid: the IK depends on nothing else)."""
        self.model, self.spec = model, spec
        self.N = int(grid_points or spec.grid_points)
        p_nominal = model.design() if p_nominal is None else np.asarray(p_nominal, dtype=float)
        self.grids = segment_grids(spec, model, p_nominal, self.N) if grids is None else grids
        self.regions = [model.catalogue.region(s.region) for s in spec.segments]
        self.program = PathProgram(model, spec.payload, self.grids, self.regions, compiled)
        self.nlp = ToppNLP.shared(model.n, [self.N] * len(spec.segments), [s.dwell_s for s in spec.segments], options)
        self.last = None
        self._memo = None

    def solve(self, p, warm=True, refine_of=None):
        """(ToppSolution, Y, D) of the time-optimal profile at numeric design p. refine_of: (a PathCycle
        of the same path on half the intervals, its ToppSolution at p): start from that profile
        refined (ToppNLP.refined_start; a cold start where it did not converge or this one does not)."""
        Y, D = self.program.values(np.asarray(p, dtype=float))
        start = None
        if refine_of is not None and refine_of[1].converged:
            start = self.nlp.refined_start(refine_of[0].nlp, refine_of[1], Y, D)
        sol = self.nlp.solve(Y, D, warm, start)
        interrupt.check()          # CasADi turns a signal during IPOPT into a stopped solve: raise it here
        self.last = (sol, Y, D)
        return sol, Y, D

    def time_and_gradient(self, p, warm=True):
        """(cycle time s, dT/dp) at numeric design p; raises NotConverged if the profile does not."""
        p = np.asarray(p, dtype=float)
        Y, J, D, DJ = self.program.jacobians(p)
        sol = self.nlp.solve(Y, D, warm)
        interrupt.check()
        self.last = (sol, Y, D)
        if not sol.converged:
            raise NotConverged(f"path: the time-optimal profile did not converge ({sol.status})")
        dY, dD = self.nlp.sensitivity(sol)
        return sol.time_s, np.einsum("rk,rkp->p", dY, J) + dD @ DJ

    def time_and_gradient_or_nan(self, p):
        """time_and_gradient, memoised on p; NaN (IPOPT then shortens its step) where the profile
        does not converge."""
        p = np.asarray(p, dtype=float)
        if self._memo is not None and np.array_equal(self._memo[0], p):
            return self._memo[1]
        try:
            out = self.time_and_gradient(p)
        except NotConverged:
            out = (float("nan"), np.zeros_like(p))
        self._memo = (p.copy(), out)
        return out

    def table(self, sol=None, Y=None, D=None):
        sol, Y, D = (sol, Y, D) if sol is not None else self.last
        return profile_table(self, sol, Y, D)

    def prices(self, sol, Y, D):
        """dT per +1 % of each requirement family (s): the permissible speeds, each joint's rated
        torque, joint speed limit and continuous torque, from the parameter multipliers."""
        n = self.model.n
        dY, dD = self.nlp.sensitivity(sol)
        out = {"permissible_speed": float(0.01 * np.sum(dY[3 * n + 2] * Y[3 * n + 2]))}
        for name, blk in (("rated_torque", 0), ("continuous_torque", 1), ("joint_speed_limit", 2)):
            vals = 0.01 * dD[blk * n:(blk + 1) * n] * D[blk * n:(blk + 1) * n]
            out[name] = [float(v) for v in vals]
        return out

    def report(self, p, sol=None):
        """The JSON-ready summary of the profile at p: time, per-segment limiting constraints, prices."""
        if sol is None:
            sol, Y, D = self.solve(p)
        else:
            _, Y, D = self.last
        table = self.table(sol, Y, D)
        return {"cycle_time_s": sol.time_s, "converged": sol.converged, "status": sol.status,
                "segment_times_s": sol.segment_times_s.tolist(),
                "dwell_s": [s.dwell_s for s in self.spec.segments], "grid_points": self.N,
                "segments": segment_summary(table, [r.name for r in self.regions]),
                "prices_s_per_percent": self.prices(sol, Y, D),
                "collision_model": self.model.readings.collision_model}, table


def grid_convergence(cycle, p, time_N=None, tolerance=None, coarse=None):
    """(T at N, T at 2N, relative difference, passed) of the declared grid-convergence check of a
    PathCycle at design p (time_N: its time at N if already solved; coarse: that ToppSolution, which
    gives time_N if it is not given and which the profile at 2N then starts from, refined: the same
    optimum in a third of the iterations)."""
    tol = cycle.spec.convergence_tolerance if tolerance is None else tolerance
    if time_N is None:
        coarse = coarse if coarse is not None else cycle.solve(p, warm=False)[0]
        time_N = coarse.time_s
    refine_of = None if coarse is None else (cycle, coarse)
    fine, _, _ = PathCycle(cycle.model, cycle.spec, p, 2 * cycle.N).solve(p, warm=False, refine_of=refine_of)
    if not fine.converged:
        raise NotConverged(f"path: the profile on {2 * cycle.N} intervals per segment did not converge ({fine.status})")
    rel = abs(time_N - fine.time_s) / fine.time_s
    return {"time_N_s": time_N, "time_2N_s": fine.time_s, "N": cycle.N, "relative_difference": rel,
            "tolerance": tol, "passed": bool(rel <= tol)}


def evaluate_path(path_file, design: DesignPoint | str | tuple = "hd", *, setup: Setup | None = None,
                  grid_points=None, compare_hd=True, convergence=True, **fields):
    """The safe cycle time of the path in path_file (a TOML file with a [path] table, docs/path.md)
    at one fixed design. design: a DesignPoint (technologies, gear ratio(s) -, torques N m, reach
    m, wrist position -) or the technologies alone; setup: the arm, catalogue and readings
    (Setup); fields: any field of the two as a keyword (ratio=, ratios=, torques=, reach=,
    wrist_position=, arm=, catalogue=, readings=), as codesign.evaluate takes them; the payload
    is the path file's. grid_points: intervals per segment (default: the file's). Returns (result
    dict, profile DataFrame). The result holds the cycle time (s), per-segment times and limiting
    constraints, the prices of the requirements, the grid-convergence check and, with compare_hd,
    the cycle time of HD 100:1 on the same path with the relative gain ("x % shorter cycle")."""
    design, setup, _ = gather("evaluate_path", design, setup, None, fields, accepted=PATH_FIELDS)
    arm, catalogue, readings = setup.arm, setup.catalogue, setup.readings
    model = ArmModel(arm, design.technologies, readings, design.wrist_delocalised, catalogue=catalogue)
    spec = load_path_file(path_file, model.n, model.catalogue)
    p = design.vector(model.layout)
    cycle = PathCycle(model, spec, p, grid_points)
    sol, _, _ = cycle.solve(p, warm=False)
    if not sol.converged:
        raise NotConverged(f"path {path_file}: the time-optimal profile did not converge ({sol.status})")
    res, table = cycle.report(p, sol)
    res.update({"path": str(path_file), "technologies": list(model.technologies),
                "design": model.layout.describe(p), "payload_kg": spec.payload_kg,
                "readings": model.readings.as_dict()})
    if convergence:
        res["grid_convergence"] = grid_convergence(cycle, p, coarse=sol)
    if compare_hd:
        hd = ArmModel(arm, "hd", readings, catalogue=catalogue)
        p_hd = hd.design(ratio=100.0, reach=design.reach)
        same = set(model.technologies) == {"hd"} and np.allclose(p_hd, p) and not model.wrist_delocalised
        s_hd = sol if same else PathCycle(hd, spec, p_hd, cycle.N).solve(p_hd, warm=False)[0]
        if not s_hd.converged:
            raise NotConverged(f"path {path_file}: the HD 100:1 profile did not converge ({s_hd.status})")
        res["hd_100_cycle_time_s"] = s_hd.time_s
        res["shorter_cycle_than_hd_100"] = 1.0 - sol.time_s / s_hd.time_s
    return res, table


_YARDSTICKS: OrderedDict = OrderedDict()   # hd_100_yardstick: its cycle time per arm, readings, catalogue, path, grid
YARDSTICKS_KEPT = 8


def hd_100_yardstick(model, spec, grid_points, time_s):
    """The yardstick of a cycle answer: the cycle time (s) of HD 100:1 (the arm's rated torques, its
    own reach) on the same arm, readings, catalogue and path, on the same grid, and the answer's
    time as a ratio of it. Raises NotConverged if that profile does not converge. Its time is kept
    per process for the same inputs (the bound max_cycle_time_s aside): every point of a cycle-time
    front asks for the same one."""
    def solved():
        hd = ArmModel(model.arm.path, "hd", model.readings, catalogue=model.catalogue)
        p_hd = hd.design(ratio=100.0)
        sol = PathCycle(hd, spec, p_hd, grid_points).solve(p_hd, warm=False)[0]
        if not sol.converged:
            raise NotConverged(f"path: the HD 100:1 profile did not converge ({sol.status})")
        return float(sol.time_s)
    key = (arm_key(model.arm), model.readings, model.catalogue, dataclasses.replace(spec, max_cycle_time_s=None),
           int(grid_points))
    t_hd = kept_newest(_YARDSTICKS, key, solved, YARDSTICKS_KEPT)
    return {"hd_100_cycle_time_s": t_hd, "cycle_time_ratio_to_hd_100": time_s / t_hd,
            "shorter_cycle_than_hd_100": 1.0 - time_s / t_hd}


_CYCLES = {}
_CYCLES_KEPT = 4


def cycle_for(model, spec, p_nominal):
    """The PathCycle of one model object and path, built once (the staged solve's sub-sample NLP
    shares its model with the full one); the bound max_cycle_time_s does not change the profile."""
    key = (id(model), dataclasses.replace(spec, max_cycle_time_s=None))
    if key not in _CYCLES or _CYCLES[key].model is not model:
        while len(_CYCLES) >= _CYCLES_KEPT:
            _CYCLES.pop(next(iter(_CYCLES)))
        _CYCLES[key] = PathCycle(model, spec, p_nominal)
    return _CYCLES[key]
