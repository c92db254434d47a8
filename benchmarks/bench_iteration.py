"""Benchmark: the cost of one IPOPT iteration against one value-and-gradient pass of the pose
program, at a small and at the full sample, in one process.

For each problem and sample size (the first N poses of the problem's sample, as the staged
solve's sub-sample), the script times:

  pass       one value-and-gradient pass of the objective's pose program over the poses
             (WorkspaceEvaluator.objective: the compiled batch pass, the reduction and the
             weighted reverse pass), the median of --repeat blocks of --passes, a block before
             each IPOPT run (the two figures under the same state of a shared machine);
  iteration  the wall time of IPOPT from the problem's initial guess over --iterations
             iterations, with the IPOPT options of the staged solve's stage that runs that many
             poses (its sub-sample starts', or its refine's on the full sample; --options default:
             DesignNLP's own), divided by the iterations (the median of --repeat runs), split
             into the time inside the metric
             callbacks (objective and metric constraints, pose work included), inside the task
             rows' callback (the margins over the task poses, their Jacobian, the smooth
             quantiles) and the rest (IPOPT itself, CasADi's symbolic rows, glue);

and prints iteration / pass; then, as the floor under the iteration's other work, the time an iteration
costs IPOPT alone (with CasADi's calls) on an NLP of the same size with no pose work (ipopt_alone).
--profile prints cProfile's top functions (by own time) of the runs. The CPU model and the load
average are printed with the figures (a shared machine: compare ratios).

    python benchmarks/bench_iteration.py [PROBLEM ...] [--poses 2000 0] [--iterations 20] [--starts]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_joint_solve import load, machine  # noqa: E402

DEFAULT_PROBLEMS = [ROOT / "problems" / "codesign_gen2_speed.toml", ROOT / "problems" / "ur5e_task_gen2.toml"]


def _timed_callbacks(nlp):
    """Wrap the callbacks' functions (metrics; the task rows' values and Jacobian) to add up their
    wall time: [metrics, task rows]."""
    spent = [0.0, 0.0]
    task = nlp.transcription.block("task")

    def wrap(fun, i):
        def timed(x):
            t = time.perf_counter()
            try:
                return fun(x)
            finally:
                spent[i] += time.perf_counter() - t
        return timed
    task_cbs = task.callbacks if task is not None else ()
    for cb in nlp.callbacks:
        for cached in cb.cached.caches:        # a Cached's one, a CachedParts' value and gradient
            cached.fun = wrap(cached.fun, 1 if cb in task_cbs else 0)
    return spent


def stage_options(full: bool) -> dict:
    """The IPOPT options the staged solve runs this many poses with: its refine's on the full sample,
    its sub-sample starts' otherwise (codesign.solve.staged)."""
    from codesign.solve.staged import PRESOLVE_OPTIONS, REFINE_OPTIONS
    return dict(REFINE_OPTIONS if full else PRESOLVE_OPTIONS)


def measure(nlp, iterations, passes, profile=False, options=None, repeat=3, starts=None):
    """(pass, iteration, metric callbacks, task rows per iteration (s), iterations, objective
    evaluations per run). The passes are timed in blocks of `passes`, one block before each IPOPT
    run, so that both figures are taken under the same state of a shared machine (its load and
    clock drift over a minute): the pass is the median of all blocks, the iteration the median run's.
    starts: normalised start points, each solved to the stage's own convergence test in every run
    (the run's figure: its time over its iterations) instead of `iterations` iterations from the
    problem's initial guess, so that no one start's line search decides the figure."""
    from codesign.solve.ipopt import iteration_reporter  # noqa: F401  (the solve's own import path)
    p = nlp.p_of_x(nlp.x_init)
    # the stage's options, run for exactly `iterations` iterations (no convergence test can end it)
    fixed = {} if starts is not None else {"ipopt.max_iter": iterations, "ipopt.tol": 1e-14, "ipopt.acceptable_iter": 0}
    nlp.build(None, options={**(options or {}), **fixed})
    spent = _timed_callbacks(nlp)
    z0 = np.clip((nlp.x_init - nlp.lo) / np.where(nlp.hi > nlp.lo, nlp.hi - nlp.lo, 1.0), 0, 1)
    zs = [z0] if starts is None else list(starts)
    prof = None
    if profile:                            # the standard library's profiler: no extra dependency
        import cProfile
        prof = cProfile.Profile()
    t_pass, runs = [], []                  # runs: (wall, metric callbacks, task rows) per iteration, per run
    calls = 0
    for r in range(repeat):
        for k in range(passes):
            nlp.ev._memo = {}                             # a fresh design pass, not the kept one
            t = time.perf_counter()
            nlp.ev.objective(p * (1 + 1e-9 * (k + r * passes)), nlp.metric, nlp.eps)
            t_pass.append(time.perf_counter() - t)
        spent[0] = spent[1] = 0.0
        before = nlp.objective_evaluations
        if prof is not None:
            prof.enable()
        t = time.perf_counter()
        it = sum(max(nlp.solve_from(k, z).iterations, 0) for k, z in enumerate(zs))
        wall = time.perf_counter() - t
        if prof is not None:
            prof.disable()
        calls += nlp.objective_evaluations - before
        it = max(it, 1)
        runs.append((wall / it, spent[0] / it, spent[1] / it))
    if prof is not None:
        import pstats
        pstats.Stats(prof, stream=sys.stdout).sort_stats("tottime").print_stats(25)
    t_it, t_cb, t_task = sorted(runs)[len(runs) // 2]          # the median run
    return statistics.median(t_pass), t_it, t_cb, t_task, it, calls / repeat


def ipopt_alone(nx, lbg, ubg, options, repeat=5):
    """(wall time an iteration (s), iterations) of IPOPT on an NLP of the same size as the problem's
    and no pose work: nx variables in [0, 1], a chained Rosenbrock objective (a curved valley that
    takes tens of quasi-Newton iterations) and len(lbg) linear rows of the same kinds (a lower bound
    where lbg is finite, an upper where ubg is), about 1 apart from the valley's points; CasADi's SX
    functions, DesignNLP's defaults under the stage's options (the median of `repeat` runs). What an
    iteration costs IPOPT and CasADi themselves: the floor under the iteration's other work."""
    import casadi as ca
    from codesign.solve import ipopt
    from codesign.solve.nlp import DEFAULT_OPTIONS
    z = ca.SX.sym("z", nx)
    f = sum((1 - z[i]) ** 2 + 10 * (z[i + 1] - z[i] ** 2) ** 2 for i in range(nx - 1))
    A = np.random.default_rng(0).normal(size=(len(lbg), nx))
    mid = A @ np.full(nx, 0.5)
    lo = np.where(np.isfinite(lbg), mid - 1.0, -np.inf)
    hi = np.where(np.isfinite(ubg), mid + 1.0, np.inf)
    nlp = {"x": z, "f": f}
    if len(lbg):
        nlp["g"] = ca.mtimes(ca.DM(A), z)
    solver = ipopt.nlpsol("alone", nlp, ipopt.options(DEFAULT_OPTIONS, {"ipopt.print_level": 0}, options))
    runs = []
    for _ in range(repeat):
        t = time.perf_counter()
        solver(x0=np.full(nx, 0.05), lbx=0.0, ubx=1.0, **({"lbg": lo, "ubg": hi} if len(lbg) else {}))
        it = max(int(solver.stats()["iter_count"]), 1)
        runs.append(((time.perf_counter() - t) / it, it))
    return sorted(runs)[len(runs) // 2]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("problems", nargs="*", default=[str(p) for p in DEFAULT_PROBLEMS])
    ap.add_argument("--poses", type=int, nargs="+", default=[2000, 0], help="sample sizes (0: the full sample)")
    ap.add_argument("--iterations", type=int, default=20)
    ap.add_argument("--passes", type=int, default=7)
    ap.add_argument("--repeat", type=int, default=5, help="IPOPT runs per figure (the median run's is printed), "
                    "each after a block of --passes passes")
    ap.add_argument("--options", choices=["stage", "default"], default="stage",
                    help="IPOPT options: the staged solve's for the stage that runs this many poses (sub-sample "
                         "starts, or the refine on the full sample), or DesignNLP's defaults")
    ap.add_argument("--starts", action="store_true",
                    help="every start of the problem (its initial guess and Latin-hypercube points) to the stage's "
                         "convergence in each run, instead of --iterations iterations from the initial guess")
    ap.add_argument("--profile", action="store_true", help="print cProfile's top functions of the runs (by own time)")
    a = ap.parse_args(argv)
    from codesign.problem.loader import load_problem
    from codesign.solve.nlp import DesignNLP
    from codesign.solve.staged import subsample
    print(f"{machine()}; {load()}")
    for path in a.problems:
        problem = load_problem(path)
        full = DesignNLP(problem)
        for n in a.poses:
            n = full.sample.n if n <= 0 or n >= full.sample.n else n
            nlp = full if n == full.sample.n else DesignNLP(problem, evaluator=full.ev.for_sample(
                subsample(full.sample, n)), f_scale=full.f_scale)
            opts = stage_options(n == full.sample.n) if a.options == "stage" else {}
            t_pass, t_it, t_cb, t_task, it, calls = measure(nlp, a.iterations, a.passes, a.profile, opts, a.repeat,
                                                            starts=full.starts() if a.starts else None)
            mib = nlp.ev.Y.nbytes / 2 ** 20              # the pose data: the memory that grows with the poses
            print(f"  {problem.name:<22s} {n:7d} poses ({mib:6.0f} MiB pose data): pass {1e3 * t_pass:8.2f} ms; "
                  f"iteration {1e3 * t_it:8.2f} ms (metric callbacks {1e3 * t_cb:8.2f} ms, task rows "
                  f"{1e3 * t_task:7.2f} ms, IPOPT/glue {1e3 * (t_it - t_cb - t_task):7.2f} ms; {it} iterations"
                  f"{' over all starts' if a.starts else ''}, "
                  f"{calls / it:.2f} objective evaluations each); iteration / pass = {t_it / t_pass:.2f}  ({load()})",
                  flush=True)
            t_alone, it_alone = ipopt_alone(nlp.nx, nlp.lbg, nlp.ubg, opts)
            print(f"  {'':<22s} IPOPT alone on an NLP of this size ({nlp.nx} variables, {len(nlp.lbg)} rows, no pose "
                  f"work; {it_alone} iterations): {1e3 * t_alone:.2f} ms an iteration = {t_alone / t_pass:.2f} passes",
                  flush=True)


if __name__ == "__main__":
    main()
