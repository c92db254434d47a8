"""Benchmark: a staged refine with a [path], the metrics' curvature from the full sample against
the sub-sample's, in one process.

A [path] problem's NLP has an exact Hessian; a workspace metric's part of it is the forward
differences of its gradient (n + 1 passes over the poses per Hessian). The staged solve's refine
takes them on the sub-sample (codesign.solve.staged.CURVATURE_FROM_SUBSAMPLE); "own" takes them on
the refine's own, full sample, as before. Both run the same problem, sample, start and sub-sample;
the script prints, per variant, the refine's wall time and iterations, the whole solve's wall time,
the objective and the largest difference of the designs, with the CPU model and the load average.
The variants alternate (--repeat rounds); the first solve of the process also derives the profile's
Jacobian and Hessian (kept for the later ones), so compare the later rounds' whole-solve times.

The problem is solved as the report's cycle-time front solves it: on the default pose sample,
staged on a sub-sample of --presolve-poses, one start, at the file's cycle-time bound.

    python benchmarks/bench_refine_curvature.py [PROBLEM] [--samples N] [--presolve-poses 2000]
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_joint_solve import load, machine  # noqa: E402

DEFAULT_PROBLEM = ROOT / "problems" / "ur5e_cycle_pareto_gen2.toml"


def solved(problem, own_curvature: bool):
    from codesign.solve import staged
    from codesign.solve.multistart import solve
    staged.CURVATURE_FROM_SUBSAMPLE = not own_curvature
    t = time.perf_counter()
    res = solve(problem, progress=lambda line: None)
    return time.perf_counter() - t, res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("problem", nargs="?", default=str(DEFAULT_PROBLEM))
    ap.add_argument("--samples", type=int, default=None, help="raw poses of the sample (default: codesign's default)")
    ap.add_argument("--presolve-poses", type=int, default=2000, help="the sub-sample's floor ([solver] presolve_poses)")
    ap.add_argument("--repeat", type=int, default=2, help="rounds of the two variants, alternating")
    a = ap.parse_args(argv)
    from codesign.metric.sampling import SampleSpec
    from codesign.problem.loader import load_problem
    prob = load_problem(a.problem)
    if prob.task_path is None:
        ap.error(f"{a.problem}: expected a problem with a [path] (its NLP has the exact Hessian)")
    spec = SampleSpec() if a.samples is None else dataclasses.replace(SampleSpec(), n_raw=int(a.samples))
    prob = dataclasses.replace(prob, sample=dataclasses.replace(spec, seed=prob.sample.seed),
                               solver=dataclasses.replace(prob.solver, multistart=1, presolve_poses=a.presolve_poses))
    print(f"{machine()}; {load()}")
    out = {True: [], False: []}
    for _ in range(max(1, a.repeat)):
        for own in (True, False):
            wall, res = solved(prob, own)
            if not res.success:
                print(f"  {'own' if own else 'sub-sample'} curvature: {res.status} ({res.message})")
                return 1
            ref = [s for s in res.starts if s.stage == "refine"][-1]
            out[own].append((ref.time_s, wall, res))
            print(f"  {'full-sample (own)' if own else 'sub-sample'} curvature: refine {ref.time_s:6.2f} s, "
                  f"{ref.iterations:3d} iterations; whole solve {wall:6.2f} s; objective {res.fun:.9g} "
                  f"{res.objective_unit}  ({load()})", flush=True)
    later = slice(1 if a.repeat > 1 else 0, None)       # the first round also derived the profile's derivatives
    r_own, w_own = (float(np.median([r[k] for r in out[True][later]])) for k in (0, 1))
    r_sub, w_sub = (float(np.median([r[k] for r in out[False][later]])) for k in (0, 1))
    own, sub = out[True][-1][2], out[False][-1][2]
    print(f"  medians{' after the first round' if a.repeat > 1 else ''}: refine {r_own:.2f} s -> {r_sub:.2f} s ({r_own / r_sub:.2f}x), whole solve {w_own:.2f} s -> "
          f"{w_sub:.2f} s ({w_own / w_sub:.2f}x); objective difference {sub.fun - own.fun:+.2e} {own.objective_unit}; "
          f"largest design difference {np.max(np.abs(np.asarray(sub.x) - np.asarray(own.x))):.2e} "
          f"(SI units of the variables)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
