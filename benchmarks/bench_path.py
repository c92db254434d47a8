"""Benchmark: the time-optimal profile of a 6-joint path at a fixed design, codesign.path against
toppra on the same path, in one process; and a cycle co-design (14 design variables, 3 starts).

Part 1: one joint-space segment of the UR5e through a via point (natural cubic spline), HD
100:1, a 2 kg payload, 200 grid intervals. codesign solves its full profile (torque within the
motor envelope, joint speed, ISO/TS 15066 safety, RMS torque); toppra (TOPP-RA, seidel solver)
gets the same joint speed and torque limits, the same per-point path-speed bound from the
safety row, and Pinocchio's RNEA for the torques. Printed: the times found, and the CPU
(process) and wall time of each, best of --repeat rounds (each round runs both, in turn), with
the ratio. codesign's time includes the per-point model on the grid; its one-time NLP
construction (the CasADi derivatives, once per path layout) is printed separately.
Measured (AMD EPYC, 2 cores shared, `uptime` load 2.3): codesign 0.26 s CPU (18 IPOPT
iterations) against toppra 0.076 s, 3.4x; construction 3.3 s wall (docs/path.md).

Part 2 (--codesign): `codesign solve` of the cycle problem's NLP with 14 design variables
(per-joint gearing and torques, reach, wrist position) and 3 starts, wall time.

Part 3 (--build, alone): the warm-start solver of the cycle problem's profile NLP built with
nlpsol's own derivatives against the cold solver's (codesign.path.topp.ToppNLP.warm_solver).

Part 5 (--topp-build, alone): the TOPP NLP of the cycle problem's layout at N and 2N built with the
Jacobian and Hessian assembled from one interval's (codesign.path.topp_derivatives) against nlpsol's
own of the whole graph, in turn; the cold solves of two designs on each, and whether they end alike.

Part 4 (--flags, alone): one start of the cycle co-design (problems/ur5e_cycle_gen2.toml, its
initial guess) with the per-point libraries of the earlier flags (-O0, bodies whole) against the
package's (codegen.build.PATH_FLAGS, long bodies cut: codesign.codegen.split), in turn --repeat
times after a first round that compiles what the cache lacks (its times printed apart, with each
library's generation and compile: on an empty CODESIGN_CACHE, both flag sets'): wall and CPU of the NLP's
construction and of the solve, iterations, and whether the optima are equal to the last bit.

Part 6 (--check-2n, alone): the grid-convergence check of the report's cycle section (the fixed
designs of docs/results.md section 11: HD 100:1 and each technology at its section-1 optimum): each
design's profile at 2N solved cold against started from its profile at N refined
(codesign.path.topp.ToppNLP.refined_start, the package's), in turn --repeat times: iterations,
seconds, the cycle times' relative difference.

Part 7 (--derivatives, alone): the cycle co-design NLP's Jacobian and Hessian of the profile's cheap
parts (codesign.path.joint._derived) derived against loaded from the cache (DERIVED_ON_DISK), in
turn --repeat times after one build that stores them: seconds per function (each including the
expansion and hashing both do) and the entries' sizes.

Part 8 (--pivot, alone): the cold starts of the cycle co-design (problems/ur5e_cycle_gen2.toml, its
three starts) with MUMPS's automatic fill-reducing order against QAMD (codesign.solve.nlp.
JOINT_LINEAR_OPTIONS), the two NLPs built once and their starts alternating --repeat times: per start
the wall time, IPOPT's own (print_timing_statistics) and its linear solver's share, iterations and
objective; then the medians.

Part 9 (--warm-front, alone): the report's cycle-time Pareto front (codesign.study.report.cycle_front,
four bounds) with each warm point on the full sample (codesign.solve.staged.WARM_PATH_ON_FULL_SAMPLE)
against through a sub-sample stage first, alternating --repeat times after one warm-up front:
wall and CPU, each point's stages and iterations, and the fronts' M_gm.

Part 10 (--nlp-functions, alone): the functions IPOPT calls in every iteration of the cycle
co-design (problems/ur5e_cycle_gen2.toml's NLP, built once): nlp_jac_g, nlp_hess_l, nlp_g and
nlp_grad_f, each evaluated at the start design's point (its TOPP profile, multipliers of one),
CPU ms per call, best of --repeat rounds of 10 calls each taking turns; then the sum an iteration
calls (one of each; IPOPT's own linear algebra not included).

Part 11 (--refinement, alone): as part 8, IPOPT's default of at least one iterative refinement step per
linear solve against none unless the solve's residual asks for one (min_refinement_steps 0,
codesign.solve.nlp.JOINT_LINEAR_OPTIONS); then the same choice on the fixed-design TOPP, which keeps
IPOPT's default (Gen2 and HD at four global ratios: CPU, cycle times and iterations).

    python benchmarks/bench_path.py [--repeat 3] [--codesign] [--build] [--flags] [--topp-build] [--check-2n]
        [--derivatives] [--pivot] [--warm-front] [--nlp-functions] [--refinement]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))


def _timed(funs, repeat):
    """Per function: (its last result, best CPU s, best wall s) over repeat rounds; the functions
    take turns within each round, so that a change of the machine's load hits all of them alike."""
    best = [[None, np.inf, np.inf] for _ in funs]
    for _ in range(repeat):
        for b, fun in zip(best, funs):
            c, w = time.process_time(), time.perf_counter()
            b[0] = fun()
            b[1], b[2] = min(b[1], time.process_time() - c), min(b[2], time.perf_counter() - w)
    return best


def fixed_design(repeat, N=200):
    import toppra
    from codesign.model import ArmModel
    from codesign.path.cycle import PathCycle
    from codesign.path.spec import PathSpec, Segment
    from test_dynamics import _rnea, _with_payload
    from test_pinocchio_baseline import build_pinocchio
    qa, qv, qb = (np.radians(x) for x in ([0, -90, 90, -90, -90, 0], [45, -100, 80, -70, -60, 30],
                                          [90, -60, 60, -90, -90, 0]))
    payload = (2.0, (0.004, 0.004, 0.002), (0.0, 0.0, 0.05))
    spec = PathSpec(tuple(qa), (Segment(tuple(qb), (tuple(qv),), False, "chest", 0.0),), N, *payload, None, 0.01)
    model = ArmModel(None, "hd")
    p = model.design(ratio=100.0)
    t = time.perf_counter()
    cyc = PathCycle(model, spec, p)
    build = time.perf_counter() - t
    Y, D = cyc.program.values(p)
    n, gr = model.n, cyc.grids[0]
    pm, fid = build_pinocchio(model, p)
    pm = _with_payload(pm, fid, payload[0], np.diag(payload[1]), np.asarray(payload[2]))
    data = pm.createData()
    beta = Y[3 * n + 2] / Y[3 * n]
    u = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff([qa, qv, qb], axis=0), axis=1))])
    u /= u[-1]

    def run_toppra():
        path = toppra.SplineInterpolator(u, np.vstack([qa, qv, qb]), bc_type="natural")

        def vlim(s):
            lim = np.minimum(D[2 * n:3 * n], np.abs(path(s, 1)) * np.interp(s, gr.s, beta))
            return np.vstack([-lim, lim]).T
        tau = toppra.constraint.JointTorqueConstraint(lambda q, qd, qdd: _rnea(pm, data, q, qdd, qd),
                                                      np.vstack([-D[:n], D[:n]]).T, np.zeros(n))
        alg = toppra.algorithm.TOPPRA([toppra.constraint.JointVelocityConstraintVarying(vlim), tau], path,
                                      gridpoints=np.linspace(0, 1, N + 1))
        sd = alg.compute_parameterization(0, 0, return_data=True)[1]
        return float(np.sum(2 / N / (sd[:-1] + sd[1:])))
    (sol, cpu_cs, wall_cs), (t_tp, cpu_tp, wall_tp) = _timed([lambda: cyc.solve(p, warm=False)[0], run_toppra],
                                                              repeat)
    assert sol.converged, sol.status
    print(f"6-joint path, {N} grid intervals, HD 100:1, 2 kg payload, chest")
    print(f"  codesign.path  time {sol.time_s:.5f} s  ({sol.iterations} IPOPT iterations)  CPU {cpu_cs:.3f} s  "
          f"wall {wall_cs:.3f} s  (+ NLP construction once per path layout: {build:.2f} s wall)")
    print(f"  toppra         time {t_tp:.5f} s  CPU {cpu_tp:.3f} s  wall {wall_tp:.3f} s")
    print(f"  ratio codesign/toppra: CPU {cpu_cs / cpu_tp:.2f}x  wall {wall_cs / wall_tp:.2f}x;  "
          f"cycle times differ by {100 * (sol.time_s / t_tp - 1):+.2f} %")


def codesign_run():
    from codesign.problem.loader import load_problem
    from codesign.solve.multistart import solve
    prob = load_problem(ROOT / "problems" / "ur5e_cycle_gen2_full.toml")
    nx = sum(v.size for v in prob.variables)
    t = time.perf_counter()
    res = solve(prob, None, progress=lambda *a: None)
    wall = time.perf_counter() - t
    d = res.as_dict()
    obj = "none" if d["objective"] is None else f"{d['objective']:.4f} s"
    ends = ", ".join(f"{s.status} {s.objective:.4f} s" if s.objective is not None else s.status for s in res.starts)
    print(f"cycle co-design: {nx} design variables, {prob.solver.multistart} starts, status {d['status']}, "
          f"cycle time {obj} (starts: {ends}), wall {wall:.1f} s")


def warm_solver_build(repeat):
    """The warm-start solver of the shipped cycle's profile NLP (ur5e_cycle_gen2's path layout, HD
    100:1): built with nlpsol deriving its own Jacobian and Hessian, against built from the cold
    solver's (ToppNLP.warm_solver, what ToppNLP.solve uses), in turn --repeat times; both warm-start the same re-solve."""
    import casadi as ca

    from codesign.model import ArmModel
    from codesign.path.cycle import PathCycle
    from codesign.path.spec import load_path_file
    from codesign.path.topp import WARM_OPTIONS
    from codesign.problem.loader import load_problem
    file = ROOT / "problems" / "ur5e_cycle_gen2.toml"
    prob = load_problem(file)
    model = ArmModel(prob.arm, "hd", prob.readings)
    spec = load_path_file(file, model.n, model.catalogue)
    p = model.design(ratio=100.0)
    t = time.perf_counter()
    cyc = PathCycle(model, spec, p)
    nlp = cyc.nlp
    build = time.perf_counter() - t
    sol, Y, D = cyc.solve(p, warm=False)
    assert sol.converged, sol.status
    def own():       # as before: nlpsol derives the warm solver's Jacobian and Hessian itself
        return ca.nlpsol("warm_own", "ipopt", nlp._nlp, {**nlp._opts, **WARM_OPTIONS})
    (s_own, cpu_own, wall_own), (s_given, cpu_given, wall_given) = _timed([own, nlp.warm_solver], repeat)
    times = []
    for solver in (s_own, s_given):          # the same warm re-solve at the cold solution
        nlp._shared["warm_solver"] = solver
        times.append(nlp.solve(Y, D, warm=True))
    print(f"warm-start solver of {file.name}'s profile NLP ({len(spec.segments)} segments of {cyc.N} intervals; "
          f"the cold solver's construction {build:.2f} s wall)")
    print(f"  nlpsol's own derivatives   CPU {cpu_own:.2f} s  wall {wall_own:.2f} s")
    print(f"  the cold solver's          CPU {cpu_given:.2f} s  wall {wall_given:.2f} s  "
          f"({cpu_own / cpu_given:.1f}x less CPU)")
    print(f"  warm re-solve: {times[0].time_s:.9f} s in {times[0].iterations} iterations against "
          f"{times[1].time_s:.9f} s in {times[1].iterations}")


def topp_build(repeat):
    """Part 5: the TOPP NLP of the shipped cycle's layout at N and 2N (codesign.path.topp.ToppNLP, its
    cold solver) built with the Jacobian and Hessian assembled from one interval's (the package's,
    codesign.path.topp_derivatives) against nlpsol deriving them from the whole graph, in turn; then
    the cold TOPP of HD 100:1 and of Gen2 57:1 on each, its time, iterations and cycle time."""
    import statistics

    from codesign.model import ArmModel
    from codesign.path import topp
    from codesign.path.cycle import PathCycle
    from codesign.path.spec import load_path_file
    from codesign.problem.loader import load_problem
    file = ROOT / "problems" / "ur5e_cycle_gen2.toml"
    prob = load_problem(file)
    models = {"HD 100:1": ArmModel(prob.arm, "hd", prob.readings), "Gen2 57:1": ArmModel(prob.arm, "gen2", prob.readings)}
    ratios = {"HD 100:1": 100.0, "Gen2 57:1": 57.0}
    spec = load_path_file(file, 6, models["HD 100:1"].catalogue)
    routes = {"assembled from an interval's (now)": True, "nlpsol's own of the whole graph (before)": False}
    N0 = prob.task_path.grid_points
    for N in (N0, 2 * N0):
        cycles = {k: PathCycle(m, spec, m.design(ratio=ratios[k]), N) for k, m in models.items()}   # grids, programs
        nlp0 = cycles["HD 100:1"].nlp
        rows = {k: [] for k in routes}
        ends = {}
        for _ in range(repeat):
            for name, flag in routes.items():
                topp.DERIVATIVES_FROM_INTERVALS = flag
                try:
                    c, t = time.process_time(), time.perf_counter()
                    nlp = topp.ToppNLP(nlp0.n, nlp0.sizes, nlp0.dwells)
                    build = (time.perf_counter() - t, time.process_time() - c)
                finally:
                    topp.DERIVATIVES_FROM_INTERVALS = True
                solves = []
                for k, cyc in cycles.items():
                    Y, D = (np.array(v) for v in cyc.program.values(cyc.model.design(ratio=ratios[k])))
                    sol = nlp.solve(Y, D, warm=False)
                    solves.append((k, sol.seconds, sol.iterations, sol.time_s, sol.status))
                rows[name].append((build, solves))
                ends[name] = [(k, it, T, st) for k, _, it, T, st in solves]
        print(f"TOPP NLP of {file.name}'s path at {N} intervals per segment ({nlp0.K} grid points), "
              f"medians of {repeat}:")
        for name, rs in rows.items():
            wall, cpu = (statistics.median(r[0][i] for r in rs) for i in (0, 1))
            solve_txt = "; ".join(f"{k} {statistics.median(r[1][i][1] for r in rs):.3f} s, {it} it, {T:.9f} s {st}"
                                  for i, (k, it, T, st) in enumerate(ends[name]))
            print(f"  {name:42s} build {wall:5.2f} s wall {cpu:5.2f} s CPU; solves: {solve_txt}")
        a, b = (statistics.median(r[0][0] for r in rows[k]) for k in routes)
        print(f"  build ratio (before / now): {b / a:.1f}x; the same ends (iterations, cycle time to 9 digits): "
              f"{ends[list(routes)[0]] == ends[list(routes)[1]]}")


CHECK_DESIGNS = (("hd", 100.0), ("hd", 56.68), ("gen1", 50.43), ("gen2", 181.6), ("gen3", 120.0))


def check_2n(repeat):
    """Part 6: the 2N profile of each fixed design cold against from its N profile refined."""
    import statistics

    from codesign.model import ArmModel
    from codesign.path.cycle import PathCycle
    from codesign.path.spec import load_path_file
    from codesign.problem.loader import load_problem
    file = ROOT / "problems" / "ur5e_cycle_gen2.toml"
    prob = load_problem(file)
    N = prob.task_path.grid_points
    rows, tot = [], {"cold": [], "refined": []}
    for tech, ratio in CHECK_DESIGNS:
        model = ArmModel(prob.arm, tech, prob.readings)
        spec = load_path_file(file, 6, model.catalogue)
        p = model.design(ratio=ratio)
        coarse = PathCycle(model, spec, p, N)
        fine = PathCycle(model, spec, p, 2 * N)
        sol = coarse.solve(p, warm=False)[0]
        got = {"cold": [], "refined": []}
        for _ in range(repeat):
            for how in got:
                s = fine.solve(p, warm=False, refine_of=(coarse, sol) if how == "refined" else None)[0]
                got[how].append((s.seconds, s.iterations, s.time_s, s.status))
        med = {h: statistics.median(g[0] for g in v) for h, v in got.items()}
        for h in tot:
            tot[h].append(med[h])
        rel = abs(got["refined"][0][2] - got["cold"][0][2]) / got["cold"][0][2]
        rows.append(f"  {tech} {ratio:g}:1  cold {got['cold'][0][1]:3d} it {med['cold']:.3f} s; refined "
                    f"{got['refined'][0][1]:3d} it {med['refined']:.3f} s ({got['refined'][0][3]}); "
                    f"cycle times differ by {rel:.1e} (relative)")
    print(f"the 2N profile ({2 * N} intervals per segment) of {file.name}'s path, medians of {repeat}:")
    print("\n".join(rows))
    print(f"  all five: cold {sum(tot['cold']):.2f} s, refined {sum(tot['refined']):.2f} s, "
          f"{sum(tot['cold']) / sum(tot['refined']):.2f}x")


def derivatives(repeat):
    """Part 7: the joint NLP's derivatives derived against loaded from the cache."""
    import dataclasses
    import statistics

    from codesign.infra.cache import cache_root
    from codesign.path import joint
    from codesign.problem.loader import load_problem
    from codesign.solve.nlp import DesignNLP
    prob = load_problem(ROOT / "problems" / "ur5e_cycle_gen2.toml")
    prob = dataclasses.replace(prob, solver=dataclasses.replace(prob.solver, multistart=1))
    original, times = joint._derived, {}

    def timed(f, kind, make):
        t = time.perf_counter()
        out = original(f, kind, make)
        times.setdefault((how, kind), []).append(time.perf_counter() - t)
        return out
    joint._derived = timed
    try:
        how = "first (stores)"
        DesignNLP(prob).build()
        for _ in range(repeat):
            for how, on_disk in (("derived", False), ("loaded", True)):
                joint._DERIVED.clear()
                joint.DERIVED_ON_DISK = on_disk
                DesignNLP(prob).build()
    finally:
        joint._derived, joint.DERIVED_ON_DISK = original, True
    print(f"the derivatives of {prob.name}'s NLP ({prob.task_path.grid_points} intervals per segment), "
          f"medians of {repeat}:")
    for kind in ("jacobian", "hessian"):
        d, ld = (statistics.median(times[h, kind]) for h in ("derived", "loaded"))
        print(f"  {kind}: derived {d:.2f} s, loaded {ld:.2f} s ({d / ld:.1f}x)")
    sizes = sorted(p.stat().st_size for p in (cache_root() / "joint_derivatives").glob("*.casadi.z"))
    print(f"  entries in the cache: {', '.join(f'{b / 1e6:.1f} MB' for b in sizes)}")


def pivot_order(repeat):
    """Part 8: the cycle co-design's cold starts, MUMPS's automatic order against QAMD."""
    from codesign.solve import nlp as nlp_module
    kept = dict(nlp_module.JOINT_LINEAR_OPTIONS)
    rest = {k: v for k, v in kept.items() if k != "ipopt.mumps_pivot_order"}
    _linear_options_ab(repeat, (("automatic", rest), ("QAMD", kept)))


def refinement_steps(repeat):
    """Part 11: the cycle co-design's cold starts, IPOPT's default of one iterative refinement step per
    linear solve at least against none unless the residual asks for it (min_refinement_steps 0)."""
    from codesign.solve import nlp as nlp_module
    kept = dict(nlp_module.JOINT_LINEAR_OPTIONS)
    rest = {k: v for k, v in kept.items() if k != "ipopt.min_refinement_steps"}
    _linear_options_ab(repeat, (("refine 1", rest), ("refine 0", {**rest, "ipopt.min_refinement_steps": 0})))
    _topp_refinement(repeat)


def _topp_refinement(repeat):
    """The same choice on the fixed-design TOPP (which keeps IPOPT's default): the shipped cycle's
    profiles of Gen2 and HD at four global ratios each (the first cold, the rest warm), both solvers
    alternating repeat times after a warm-up: CPU, and each profile's cycle time and iterations."""
    import statistics

    from codesign.model import ArmModel
    from codesign.path.cycle import PathCycle
    from codesign.problem.loader import load_problem
    spec = load_problem(ROOT / "problems" / "ur5e_cycle_gen2.toml").task_path
    cpu = {}
    print("the fixed-design TOPP (N = 50), Gen2 and HD at ratios 20, 50, 100 and 150:")
    for tech in ("gen2", "hd"):
        model = ArmModel(technologies=tech)
        designs = [model.design(ratio=r) for r in (20.0, 50.0, 100.0, 150.0)]
        cycles = {name: PathCycle(model, spec, options=opts) for name, opts in
                  (("refine 1", {}), ("refine 0", {"ipopt.min_refinement_steps": 0}))}
        for c in cycles.values():
            c.solve(designs[0], warm=False)
        for _ in range(repeat):
            for name, c in cycles.items():
                t = time.process_time()
                sols = [c.solve(p, warm=k > 0)[0] for k, p in enumerate(designs)]
                cpu.setdefault(name, []).append(time.process_time() - t)
                print(f"  {tech:4s} {name}: {cpu[name][-1]:.3f} s CPU; cycle times "
                      f"{', '.join(f'{s.time_s:.12f}' for s in sols)} s; iterations {[s.iterations for s in sols]}",
                      flush=True)
    print("  medians: " + ", ".join(f"{name} {statistics.median(v):.3f} s CPU" for name, v in cpu.items()))


def _linear_options_ab(repeat, variants):
    """The cycle co-design's cold starts (problems/ur5e_cycle_gen2.toml, its three), one NLP built per
    (name, JOINT_LINEAR_OPTIONS) variant and their starts alternating repeat times: per start the wall
    time, IPOPT's own (print_timing_statistics), its linear solver's and back solves' shares,
    iterations and the cycle time; then the medians."""
    import dataclasses
    import re
    import statistics
    import tempfile

    from codesign.problem.loader import load_problem
    from codesign.solve import nlp as nlp_module
    prob = load_problem(ROOT / "problems" / "ur5e_cycle_gen2.toml")
    prob = dataclasses.replace(prob, solver=dataclasses.replace(
        prob.solver, print_level=0, ipopt={**prob.solver.ipopt, "print_timing_statistics": "yes"}))
    logs = Path(tempfile.mkdtemp(prefix="bench-linear-"))
    kept, nlps = dict(nlp_module.JOINT_LINEAR_OPTIONS), {}
    try:
        for k, (name, opts) in enumerate(variants):
            nlp_module.JOINT_LINEAR_OPTIONS.clear()
            nlp_module.JOINT_LINEAR_OPTIONS.update(opts)
            nlps[name] = nlp_module.DesignNLP(prob)
            nlps[name].build(log_file=logs / f"{k}.log")
    finally:
        nlp_module.JOINT_LINEAR_OPTIONS.clear()
        nlp_module.JOINT_LINEAR_OPTIONS.update(kept)
    zs = next(iter(nlps.values())).starts()
    rows = {name: [] for name in nlps}

    def last(pattern, text):
        return float(re.findall(pattern + r"\.+:\s+([\d.]+)", text)[-1])
    for _ in range(repeat):
        for k, (name, nlp) in enumerate(nlps.items()):
            for i, z0 in enumerate(zs):
                t = time.perf_counter()
                st = nlp.solve_from(i, z0)
                wall = time.perf_counter() - t
                log = (logs / f"{k}.log").read_text()
                rows[name].append((wall, last("OverallAlgorithm", log), last("StdAugSystemSolverMultiSolve", log),
                                   last("LinearSystemBackSolve", log)))
                r = rows[name][-1]
                print(f"  {name:9s} start {i + 1}: {wall:.2f} s, IPOPT {r[1]:.2f} s, of it the linear solver {r[2]:.2f} s "
                      f"(back solves {r[3]:.2f} s); {st.iterations} it, cycle time {st.objective!r} s", flush=True)
    print(f"medians over {repeat} x {len(zs)} starts:")
    for name, r in rows.items():
        print(f"  {name:9s}: start {statistics.median(x[0] for x in r):.2f} s, IPOPT "
              f"{statistics.median(x[1] for x in r):.2f} s, linear solver {statistics.median(x[2] for x in r):.2f} s, "
              f"back solves {statistics.median(x[3] for x in r):.2f} s")


def warm_front(repeat):
    """Part 9: the report's cycle-time front, warm points on the full sample against through a sub-sample."""
    import os
    import tempfile

    import pandas as pd

    from codesign.metric.sampling import SampleSpec
    from codesign.solve import staged
    from codesign.study.report.context import ReportContext
    from codesign.study.report.cycle_front import front_record
    from codesign.study.report.grids import ReportGrid
    kept = staged.WARM_PATH_ON_FULL_SAMPLE
    try:
        for round_ in ["warm-up"] + ["sub-sample first", "full sample"] * repeat:
            staged.WARM_PATH_ON_FULL_SAMPLE = round_ != "sub-sample first"
            with tempfile.TemporaryDirectory() as d:
                ctx = ReportContext(d, SampleSpec(), ReportGrid(), None, None, False, None)
                t, c = time.perf_counter(), time.process_time()
                front_record(ctx)
                wall, cpu = time.perf_counter() - t, time.process_time() - c
                points = sorted(Path(d).glob("solves/*/point_*/starts.csv"))
                stages = [" + ".join(f"{st} {it}" for st, it in zip(df["stage"], df["iterations"]))
                          for df in map(pd.read_csv, points)]
                m_gm = [pd.read_csv(f)["objective"].iloc[-1] for f in points]
            print(f"  {round_:16s}: wall {wall:.1f} s, CPU {cpu:.1f} s, load {os.getloadavg()[0]:.1f}; points "
                  f"{'; '.join(stages)}; M_gm {', '.join(f'{m:.7f}' for m in m_gm)} kg", flush=True)
    finally:
        staged.WARM_PATH_ON_FULL_SAMPLE = kept


def per_point_flags(repeat):
    """Part 4: the cycle co-design's start with the per-point libraries of two flag sets, in turn."""
    import statistics

    import codesign.codegen.build as build
    from codesign.path import pointwise
    from codesign.problem.loader import load_problem
    from codesign.solve.nlp import DesignNLP
    prob = load_problem(ROOT / "problems" / "ur5e_cycle_gen2.toml")
    variants = {"-O0, whole bodies (before)": (("-O0", "-fPIC", "-shared", "-fno-math-errno"), False),
                f"{' '.join(build.PATH_FLAGS)}, long bodies cut": (build.PATH_FLAGS, True)}
    flags0, split0, build0 = build.PATH_FLAGS, pointwise.SPLIT, build.build_library
    times = {k: [] for k in variants}
    ends = {}
    compiled = []                      # (library, s) built in this round: the first round's compiles

    def timed_build(functions, name, *args, **kw):
        t = time.perf_counter()
        try:
            return build0(functions, name, *args, **kw)
        finally:
            compiled.append((name, time.perf_counter() - t))
    build.build_library = timed_build
    try:
        for r in range(repeat + 1):
            for name, (flags, split) in variants.items():
                build.PATH_FLAGS, pointwise.SPLIT = flags, split
                c, t = time.process_time(), time.perf_counter()
                nlp = DesignNLP(prob)
                nlp.build(None)
                z0 = nlp.starts()[0]                              # the problem's initial guess
                c1, t1 = time.process_time(), time.perf_counter()
                st = nlp.solve_from(0, z0)
                c2, t2 = time.process_time(), time.perf_counter()
                row = (t1 - t, c1 - c, t2 - t1, c2 - c1, st.iterations)
                if r == 0:
                    libs = ", ".join(f"{lib} {s:.1f} s" for lib, s in compiled) or "none"
                    print(f"  first round {name}: construction {row[0]:.1f} s wall, solve {row[2]:.2f} s wall; "
                          f"libraries generated and compiled in it: {libs}", flush=True)
                else:
                    times[name].append(row)
                compiled.clear()
                ends[name] = (st.status, st.objective, tuple(st.x))
    finally:
        build.PATH_FLAGS, pointwise.SPLIT, build.build_library = flags0, split0, build0
    for name, rows in times.items():
        med = [statistics.median(col) for col in zip(*rows)]
        print(f"  {name:45s} construction {med[0]:6.2f} s wall {med[1]:6.2f} s CPU; one start {med[2]:6.2f} s "
              f"wall {med[3]:6.2f} s CPU, {int(med[4])} iterations, {ends[name][0]}, cycle time {ends[name][1]!r} s "
              f"(medians of {len(rows)})")
    a, b = (times[k] for k in variants)
    print(f"  solve ratio (before / now, medians of wall): {statistics.median(r[2] for r in a) / statistics.median(r[2] for r in b):.2f}; "
          f"the same optimum to the last bit: {len(set(ends.values())) == 1}")


def nlp_functions(repeat):
    """Part 10: CPU per call of the functions an iteration of the cycle co-design's NLP calls."""
    from codesign.problem.loader import load_problem
    from codesign.solve.nlp import DesignNLP
    prob = load_problem(ROOT / "problems" / "ur5e_cycle_gen2.toml")
    nlp = DesignNLP(prob)
    solver = nlp.build()
    joint = nlp.built.joint
    z0 = nlp.starts()[0]
    x = nlp.start_with_profile(z0)
    p = joint.parameter_values()
    ng = len(nlp.lbg)
    args = {"nlp_jac_g": (x, p), "nlp_g": (x, p), "nlp_grad_f": (x, p), "nlp_hess_l": (x, p, 1.0, np.ones(ng))}
    funs = {name: solver.get_function(name) for name in args}
    calls = 10
    best = _timed([(lambda f=f, a=args[n]: [f(*a) for _ in range(calls)]) for n, f in funs.items()], repeat)
    print(f"{prob.name}: {nlp.nx} design variables, {x.size} variables with the profile's, {ng} rows; "
          f"CPU per call, best of {repeat} rounds of {calls} calls:")
    total = 0.0
    for (name, _), (_, cpu, _) in zip(funs.items(), best):
        total += cpu / calls
        print(f"  {name:11s} {cpu / calls * 1e3:7.2f} ms")
    print(f"  one of each (an iteration's function work, without IPOPT's linear algebra): {total * 1e3:.2f} ms")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--codesign", action="store_true")
    ap.add_argument("--build", action="store_true", help="only the warm-start solver's construction")
    ap.add_argument("--flags", action="store_true", help="only the per-point libraries' flags, in a co-design start")
    ap.add_argument("--topp-build", action="store_true", help="only the TOPP NLP's construction, both derivative routes")
    ap.add_argument("--check-2n", action="store_true", help="only the 2N check, cold against refined from N")
    ap.add_argument("--derivatives", action="store_true", help="only the joint NLP's derivatives, derived or loaded")
    ap.add_argument("--pivot", action="store_true", help="only the co-design's starts, MUMPS's automatic order or QAMD")
    ap.add_argument("--warm-front", action="store_true", help="only the cycle-time front, warm points on the full sample or not")
    ap.add_argument("--nlp-functions", action="store_true", help="only the co-design NLP's functions, CPU per call")
    ap.add_argument("--refinement", action="store_true",
                    help="only the co-design's starts, at least one iterative refinement step per linear solve or none")
    args = ap.parse_args()
    import os
    import subprocess
    cpu = subprocess.run(["grep", "-m1", "model name", "/proc/cpuinfo"], capture_output=True, text=True).stdout.strip()
    print(f"{cpu}; load {os.getloadavg()[0]:.2f} (1 min)")
    # the parts that run alone, by option
    alone = {"build": warm_solver_build, "flags": per_point_flags, "topp_build": topp_build, "check_2n": check_2n,
             "derivatives": derivatives, "pivot": pivot_order, "warm_front": warm_front,
             "nlp_functions": nlp_functions, "refinement": refinement_steps}
    for option, part in alone.items():
        if getattr(args, option):
            part(args.repeat)
            return
    fixed_design(args.repeat)
    if args.codesign:
        codesign_run()


if __name__ == "__main__":
    main()
