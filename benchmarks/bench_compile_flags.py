"""Benchmark: compiler flags, compile time against run time, in one process on a private empty cache.

Part 1, the pose programs (codesign.metric.evaluator, codegen.DEFAULT_FLAGS): the Gen2 evaluator
with a body region compiled at each of --pose-flags, then, on the sample (--samples raw poses),
the median wall time of one objective value-and-gradient pass plus one report pass at a new
design, and whether the values and gradients equal the first flag's bit for bit.

Part 2, the [task] rows (codesign.solve.task_constraints, codegen.build.SERIAL_FLAGS): the
compiled rows of PROBLEM (default problems/default.toml) at each of --row-flags, the median
time of one pass over the task poses, and whether the output equals the first flag's.

Part 3, the per-point functions of a [path] (codesign.path.pointwise, codegen.build.PATH_FLAGS):
the values, Jacobian and weighted Hessian of --cycle's path in CasADi's SX virtual machine and at
each of --path-flags, each compiled whole and with its long bodies cut into chunk functions
(codegen.split, as the package compiles them; a body too short to cut is the same library),
one mapped call over the grid each (--path: this part alone).

Each compile is timed from the symbolic model to the loaded library (codesign's own build path,
content-keyed, so a flag never reuses another's library). The CPU model and load are printed.

    python benchmarks/bench_compile_flags.py [PROBLEM] [--samples 164000] [--repeat 5] [--path]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
COMMON = ("-fPIC", "-shared", "-fno-math-errno")


def _cpu():
    try:
        name = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        name = "unknown CPU"
    return f"{name}, {os.cpu_count()} cores; load {os.getloadavg()[0]:.2f}"


def pose_programs(levels, n_raw, repeat):
    import numpy as np

    from codesign.metric.evaluator import WorkspaceEvaluator
    from codesign.metric.evaluator_cache import EvaluatorCache
    from codesign.metric.sampling import SampleSpec
    from codesign.model import ArmModel
    from codesign.records.catalogue import default_catalogue
    cat = default_catalogue()
    model = ArmModel(None, "gen2", catalogue=cat)
    sample = EvaluatorCache(cat).sample(model.arm, SampleSpec(n_raw=n_raw))
    region = cat.region("chest")
    print(f"pose programs: gen2, chest, {sample.n} poses")
    # the sample's pose data (shared by every library's evaluator) first, untimed: an -O0 build
    WorkspaceEvaluator(model, sample, region, flags=("-O0", *COMMON))
    first = None
    for level in levels:
        t = time.perf_counter()
        ev = WorkspaceEvaluator(model, sample, region, flags=(level, *COMMON, "-fopenmp"))
        build = time.perf_counter() - t
        p = model.design(ratio=57.0)
        times = []
        for k in range(repeat):
            pk = p * (1.0 + 1e-9 * (k + 1))              # a new design each pass: no reuse of the last
            t = time.perf_counter()
            val, grad = ev.objective(pk, "M_gm_smooth")
            rep = ev.report(pk)
            times.append(time.perf_counter() - t)
        out = (val, grad, rep["m_max"])
        first = first or out
        same = out[0] == first[0] and np.array_equal(out[1], first[1]) and np.array_equal(out[2], first[2],
                                                                                       equal_nan=True)
        print(f"  {level:4s} compile and load {build:6.1f} s   pass {1e3 * statistics.median(times):7.1f} ms   "
              f"same as {levels[0]}: {same}")


def task_rows(problem_file, levels, repeat):
    import numpy as np

    from codesign.codegen.batch import BatchFunction
    from codesign.problem.loader import load_problem
    from codesign.solve.task_constraints import TaskRequirement
    from codesign.model import ArmModel
    prob = load_problem(problem_file)
    model = ArmModel(prob.arm, prob.technologies, prob.readings, prob.wrist_delocalised, catalogue=prob.catalogue)
    req = TaskRequirement(model, prob.task)
    f = req._rows_function()
    rng = np.random.default_rng(0)
    Y = rng.uniform(-1.0, 1.0, (32, f.size1_in(0)))
    c = np.concatenate([model.design(), rng.uniform(0.5, 2.0, f.size1_in(1) - model.layout.size)])
    print(f"task rows of {Path(problem_file).name}: {f.size1_out(0)} outputs per pose, 32 poses")
    first = None
    for level in levels:
        t = time.perf_counter()
        fn = BatchFunction.find("task_rows", f"bench-{level}", lambda: f, flags=(level, *COMMON))
        build = time.perf_counter() - t
        times = []
        for _ in range(repeat * 6):
            t = time.perf_counter()
            out = fn(Y, c)
            times.append(time.perf_counter() - t)
        first = out if first is None else first
        print(f"  {level:4s} compile and load {build:6.1f} s   pass {1e3 * statistics.median(times):7.2f} ms   "
              f"same as {levels[0]}: {bool(np.array_equal(out, first, equal_nan=True))}")


def path_functions(problem_file, levels, repeat):
    """Part 3: the per-point functions of a [path] (codesign.path.pointwise, codegen.build.PATH_FLAGS):
    CasADi's SX virtual machine, then each flag's library (compiled and loaded), one mapped call over
    the path's grid each, and whether the output equals the virtual machine's bit for bit."""
    import casadi as ca
    import numpy as np

    from codesign.codegen import build
    from codesign.model import ArmModel
    from codesign.path.geometry import segment_grids
    from codesign.path.pointwise import POINT_FUNCTIONS, PathProgram
    from codesign.path.spec import load_path_file
    from codesign.problem.loader import load_problem
    prob = load_problem(problem_file)
    model = ArmModel(prob.arm, prob.technologies, prob.readings, prob.wrist_delocalised, catalogue=prob.catalogue)
    spec = load_path_file(problem_file, model.n, model.catalogue)
    # the path's grid and regions as the solves have them; its SX functions are the baseline
    prog = PathProgram(model, spec.payload, segment_grids(spec, model, model.design(), spec.grid_points),
                       [model.catalogue.region(seg.region) for seg in spec.segments], compiled=False)
    K = prog.K
    P = np.tile(np.asarray(model.design()).reshape(-1, 1), (1, K))
    mu = np.random.default_rng(0).normal(size=(prog.n_rows, K))
    print(f"path per-point functions of {Path(problem_file).name}: {K} grid points, one mapped call each")

    def run(f):
        args = [prog.Q, prog.dQ, prog.ddQ, prog.R, P] + ([mu] if f.n_in() == 6 else [])
        m = f.map(K)
        out = m(*args)
        times = []
        for _ in range(repeat):
            t = time.perf_counter()
            m(*args)
            times.append(time.perf_counter() - t)
        out = out if isinstance(out, tuple) else (out,)
        return 1e3 * statistics.median(times), [np.array(o) for o in out]
    for name in POINT_FUNCTIONS:
        f = prog.point_function(name)
        ms, ref = run(f)
        line = [f"  {name:16s} SX {ms:7.1f} ms"]
        for level in levels:
            for split in (False, True):
                t = time.perf_counter()
                lib, _ = build.build_library([f], f"{name}_{level.strip('-')}_{'cut' if split else 'whole'}",
                                             flags=(level, *COMMON, "-ffp-contract=off"), split=split)
                ext = ca.external(name, str(lib))
                built = time.perf_counter() - t
                ms, out = run(ext)
                same = all(np.array_equal(a, b) for a, b in zip(out, ref))
                line.append(f"{level} {'cut' if split else 'whole'} {ms:6.1f} ms (compile {built:5.1f} s, same: {same})")
        print("\n      ".join(line), flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("problem", nargs="?", default=str(ROOT / "problems" / "default.toml"))
    ap.add_argument("--samples", type=int, default=164000, help="raw poses of the pose sample (default 164000)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--pose-flags", default="-O3,-O1,-Og")
    ap.add_argument("--row-flags", default="-O1,-Og,-O0")
    ap.add_argument("--path", action="store_true", help="only part 3, the per-point functions of CYCLE's [path]")
    ap.add_argument("--cycle", default=str(ROOT / "problems" / "ur5e_cycle_gen2.toml"))
    ap.add_argument("--path-flags", default="-O0,-Og")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="codesign-flags-") as cache:
        os.environ["CODESIGN_CACHE"] = cache             # every library compiled here, none reused
        os.environ.pop("CODESIGN_CFLAGS", None)
        print(_cpu())
        if not a.path:
            pose_programs(a.pose_flags.split(","), a.samples, a.repeat)
            task_rows(a.problem, a.row_flags.split(","), a.repeat)
        path_functions(a.cycle, a.path_flags.split(","), a.repeat)
        print(_cpu())


if __name__ == "__main__":
    sys.exit(main())
