"""Benchmark: the heaviest parts of `codesign report`, each alone in this process (one OpenMP thread,
as the report's workers run), with their CPU time, so that a change to one part can be measured
without the noise of the whole report's five processes on two cores.

  front    the cycle-time Pareto front (codesign.study.report.cycle_front.front_record), with the
           time spent building NLPs (DesignNLP.build) and in IPOPT (DesignNLP.solve_from), per
           stage and sample size;
  sweeps   the global-ratio, wrist and reach grids, then the sensitivity windows, each as one
           sweep with one worker process (codesign.study.report.context.ReportContext.sweep);
  figures  the figures of sections 1 to 7 (Figures 8 to 11, the safe speeds, the reachable safe
           speed, the distribution), after the grids' sweep: their drawing functions' inputs kept,
           then each drawn to PNG and PDF --repeat times with minor ticks on the global-ratio axes
           and without (codesign.study.report.style.RATIO_MINOR_TICKS), in turn: CPU per round.

Each part runs on an empty output folder (a temporary one), so nothing is resumed; the compile
cache is the user's (warm after one run). Prints the CPU model and the load average.

    python benchmarks/bench_report_parts.py [front] [sweeps] [figures] [--samples 164000] [--repeat 3]
"""
from __future__ import annotations

import argparse
import collections
import resource
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_joint_solve import load, machine  # noqa: E402


def _cpu() -> float:
    """CPU seconds of this process and its finished children (a sweep's worker)."""
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def _timed_nlp():
    """Wrap DesignNLP.build and solve_from to add up their wall time per stage and sample size."""
    from codesign.solve import nlp as nlp_module
    spent, calls = collections.defaultdict(float), collections.Counter()
    build, solve_from = nlp_module.DesignNLP.build, nlp_module.DesignNLP.solve_from

    def timed_build(self, *args, **kw):
        t = time.perf_counter()
        try:
            return build(self, *args, **kw)
        finally:
            key = f"build, {self.ev.n} poses"
            spent[key] += time.perf_counter() - t
            calls[key] += 1

    def timed_solve(self, index, z0, *args, **kw):
        t = time.perf_counter()
        try:
            return solve_from(self, index, z0, *args, **kw)
        finally:
            key = f"IPOPT, {kw.get('stage', 'full')} stage, {self.ev.n} poses"
            spent[key] += time.perf_counter() - t
            calls[key] += 1
    nlp_module.DesignNLP.build, nlp_module.DesignNLP.solve_from = timed_build, timed_solve
    return spent, calls


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("parts", nargs="*", help="front, sweeps, figures (default: front and sweeps)")
    ap.add_argument("--samples", type=int, default=None, help="raw poses (default: the report's default sample)")
    ap.add_argument("--repeat", type=int, default=3, help="figures: rounds of each way")
    a = ap.parse_args(argv)
    a.parts = a.parts or ["front", "sweeps"]
    if set(a.parts) - {"front", "sweeps", "figures"}:
        ap.error(f"parts: expected front, sweeps or figures, got {' '.join(a.parts)}")
    from codesign.metric.sampling import SampleSpec
    from codesign.study.report.context import ReportContext
    from codesign.study.report.cycle_front import front_record
    from codesign.study.report.global_ratio import global_points, global_ratio
    from codesign.study.report.grids import GRIDS, ReportGrid
    from codesign.study.report.parallel import one_thread_per_worker, serial_openmp_in_this_thread
    from codesign.study.report.reach import reach_map, reach_points
    from codesign.study.report.sensitivity import SENS, sensitivity_points
    from codesign.study.report.wrist import wrist_points
    spec = SampleSpec() if a.samples is None else SampleSpec(n_raw=a.samples)
    print(f"{machine()}; {load()}")
    with tempfile.TemporaryDirectory() as out, one_thread_per_worker(), serial_openmp_in_this_thread():
        ctx = ReportContext(out, spec, ReportGrid(), None, 1, False, {})
        ctx.sample()
        if "front" in a.parts:
            spent, calls = _timed_nlp()
            t, c = time.perf_counter(), _cpu()
            front_record(ctx)
            print(f"  cycle-time front: wall {time.perf_counter() - t:6.1f} s, CPU {_cpu() - c:6.1f} s  ({load()})")
            for key in sorted(spent):
                print(f"    {key:<40s} {calls[key]:3d} calls {spent[key]:7.2f} s")
        if "sweeps" in a.parts:
            t, c = time.perf_counter(), _cpu()
            ctx.sweep(GRIDS, global_points(ctx) + wrist_points(ctx) + reach_points(ctx), chunk=10 ** 6)
            print(f"  grids sweep (one worker): wall {time.perf_counter() - t:6.1f} s, CPU {_cpu() - c:6.1f} s  "
                  f"({load()})")
            gr, rm = global_ratio(ctx), reach_map(ctx)
            t, c = time.perf_counter(), _cpu()
            ctx.sweep(SENS, sensitivity_points(ctx, gr, rm), chunk=6)
            print(f"  sensitivity sweep (one worker): wall {time.perf_counter() - t:6.1f} s, CPU {_cpu() - c:6.1f} s  "
                  f"({load()})")
        if "figures" in a.parts:
            figures(ctx, a.repeat, swept="sweeps" in a.parts)


def figures(ctx, repeat, swept=False):
    """Part figures: sections 1 to 7's figures drawn again and again, global-ratio minor ticks on and off."""
    import statistics

    from codesign.study.report import style
    from codesign.study.report.distribution import distribution
    from codesign.study.report.global_ratio import global_points, global_ratio
    from codesign.study.report.grids import GRIDS
    from codesign.study.report.reach import reach_map, reach_points
    from codesign.study.report.reachable import reachable
    from codesign.study.report.safety import safe_speeds
    from codesign.study.report.wrist import wrist_at_elbow, wrist_points
    if not swept:
        ctx.sweep(GRIDS, global_points(ctx) + wrist_points(ctx) + reach_points(ctx), chunk=10 ** 6)
    ctx.defer_figures = True                     # the drawing functions and their inputs, kept
    gr = global_ratio(ctx)
    wrist_at_elbow(ctx, gr)
    reach_map(ctx)
    safe_speeds(ctx, gr)
    reachable(ctx, gr)
    distribution(ctx, gr)
    drawings = list(ctx._deferred)
    ctx._deferred.clear()
    kept = style.RATIO_MINOR_TICKS
    cpu = {True: [], False: []}
    try:
        for fn, args in drawings[:1]:            # matplotlib's imports and font cache, unmeasured
            fn(ctx, *args)
        for _ in range(repeat):
            for minor in (True, False):
                style.RATIO_MINOR_TICKS = minor
                c = time.process_time()
                for fn, args in drawings:
                    fn(ctx, *args)
                cpu[minor].append(time.process_time() - c)
    finally:
        style.RATIO_MINOR_TICKS = kept
    names = ", ".join(getattr(fn, "__name__", "?") for fn, _ in drawings)
    print(f"  {len(drawings)} figures ({names}), PNG and PDF each, CPU per round ({load()}):")
    for minor in (True, False):
        print(f"    global-ratio minor ticks {'on ' if minor else 'off'}: "
              f"{', '.join(f'{x:.2f}' for x in cpu[minor])} s; median {statistics.median(cpu[minor]):.2f} s")
    print(f"    on / off: {statistics.median(cpu[True]) / statistics.median(cpu[False]):.2f}x")


if __name__ == "__main__":
    main()
