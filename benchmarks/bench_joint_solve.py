"""Benchmark: the joint co-design solves, full-sample multistart against the staged solve, in one process.

"full" solves every start on the problem's full pose sample (what `codesign solve` did
before the staged solve); "staged" solves every start on a small sub-sample and refines
the best sub-sample optimum on the full sample (codesign.solve.multistart, `[solver]
presolve_poses`). Both use the same problem, sample and starts; the script prints, per
problem and approach, wall time, objective, and the design, then the difference of the
objectives next to the metric's sampling error (the spread of the objective at the full
optimum over independent samples of the same size), and the ratio of the wall times, with
the CPU model and the load average (`uptime`) before and after each solve: timings on a
shared machine are only comparable side by side.

    python benchmarks/bench_joint_solve.py [PROBLEM ...] [--approach full staged] [--seeds 3] [--samples N]
"""
from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from codesign.problem.loader import load_problem

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_PROBLEMS = [ROOT / "problems" / "codesign_gen2_speed.toml", ROOT / "problems" / "codesign_gen3_speed.toml"]


def machine() -> str:
    """The CPU model and core count (Linux /proc/cpuinfo; else the platform's word)."""
    import os
    import platform
    try:
        with open("/proc/cpuinfo") as fh:
            model = next(ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name"))
    except (OSError, StopIteration):
        model = platform.processor() or platform.machine()
    return f"{model}, {os.cpu_count()} cores"


def load() -> str:
    """The 1, 5 and 15 minute load averages."""
    import os
    try:
        return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "load average unknown"


def run(problem, approach):
    from codesign.solve.multistart import solve
    if approach == "full":
        problem = dataclasses.replace(problem, solver=dataclasses.replace(problem.solver, presolve_poses=0))

    t = time.perf_counter()
    res = solve(problem, progress=lambda line: print("   ", line, flush=True))
    return time.perf_counter() - t, res


def sampling_error(problem, x, seeds):
    """Standard deviation of the objective at x over `seeds` independent full-size samples."""
    from codesign.solve.nlp import DesignNLP
    vals = []
    for s in range(1, seeds + 1):
        pr = dataclasses.replace(problem, sample=dataclasses.replace(problem.sample, seed=problem.sample.seed + s))
        nlp = DesignNLP(pr)
        vals.append(nlp.metric_value(np.asarray(x))[0])
    return float(np.std(vals, ddof=1)) if len(vals) > 1 else float("nan"), vals


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("problems", nargs="*", default=[str(p) for p in DEFAULT_PROBLEMS])
    ap.add_argument("--approach", nargs="+", default=["full", "staged"], choices=["full", "staged"])
    ap.add_argument("--seeds", type=int, default=3, help="independent samples for the sampling error (0: skip)")
    ap.add_argument("--samples", type=int, help="override the problems' Latin-hypercube size (as codesign solve --samples)")
    a = ap.parse_args(argv)
    for path in a.problems:
        problem = load_problem(path)
        if a.samples:
            problem = dataclasses.replace(problem, sample=dataclasses.replace(problem.sample, n_raw=a.samples))
        print(f"== {problem.name} ({machine()})")
        out, wall = {}, {}
        for approach in a.approach:
            before = load()
            dt, res = run(problem, approach)
            out[approach], wall[approach] = res, dt
            obj = "none" if res.fun is None else f"{res.fun:.7g} {res.objective_unit}"
            print(f"  {approach:7s} wall {dt:7.1f} s  objective {obj}  status {res.status}  "
                  f"({before} before, {load()} after)")
            if res.design:
                print("          design", {k: np.round(v, 4).tolist() for k, v in res.design.items()})
        if len(out) == 2 and all(r.success for r in out.values()):
            d = out["staged"].fun - out["full"].fun
            dx = np.max(np.abs(out["staged"].x - out["full"].x) / np.maximum(np.abs(out["full"].x), 1e-12))
            print(f"  staged - full = {d:+.4g} {out['full'].objective_unit}; largest relative design difference {dx:.2g}")
        if len(wall) == 2:
            print(f"  full / staged wall time = {wall['full'] / wall['staged']:.1f}x")
        ok = [r for r in out.values() if r.success]
        if ok and a.seeds > 1:
            sd, vals = sampling_error(problem, ok[0].x, a.seeds)
            print(f"  sampling error of the objective at the {list(out)[0]} optimum: sd {sd:.4g} over {a.seeds} "
                  f"independent samples ({', '.join(f'{v:.5g}' for v in vals)})")


if __name__ == "__main__":
    main()
