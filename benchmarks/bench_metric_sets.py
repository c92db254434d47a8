"""Benchmark: a sweep point's two metric sets (codesign.metric.workspace.design_metrics), side by
side in one process: "all" (the report program's one pass: M_gm, its structure-only and
actuator-only forms, MRM and the per-pose speeds) and "mass" (the mass program alone: M_gm and what
follows from it), on one evaluator of the report's configuration (gen2, the report's body region,
the default sample), each on designs it has not seen (the evaluator keeps the last design's pass),
with one OpenMP thread (as a report's sweep workers run) and with the default thread count. Prints
the median of --repeat calls, the ratio, the common keys' agreement (bit for bit), the CPU model
and the load average.

    python benchmarks/bench_metric_sets.py [--samples 164000] [--repeat 7]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_joint_solve import load, machine  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=None, help="raw poses (default: the default sample's)")
    ap.add_argument("--repeat", type=int, default=7)
    a = ap.parse_args(argv)
    from codesign.metric.evaluator import WorkspaceEvaluator
    from codesign.metric.evaluator_cache import load_sample
    from codesign.metric.sampling import SampleSpec
    from codesign.metric.workspace import design_metrics
    from codesign.model import ArmModel
    from codesign.records.catalogue import default_catalogue
    from codesign.study.report.grids import REGION
    from codesign.study.report.parallel import one_thread_per_worker, serial_openmp_in_this_thread
    spec = SampleSpec() if a.samples is None else SampleSpec(n_raw=a.samples)
    print(f"{machine()}; {load()}")
    with one_thread_per_worker():                    # libgomp loaded, so the thread count can be set
        model = ArmModel("ur5e", "gen2")
        ev = WorkspaceEvaluator(model, load_sample("ur5e", spec), default_catalogue().region(REGION))
        rng = np.random.default_rng(0)
        fresh = iter([model.design(ratio=float(r)) for r in rng.uniform(30, 150, 8 * a.repeat)])

        def timed(metrics):
            ts = []
            for _ in range(a.repeat):
                p = next(fresh)
                t = time.perf_counter()
                design_metrics(ev, p, 14.0, metrics=metrics)
                ts.append(time.perf_counter() - t)
            return statistics.median(ts)
        for label, threads in (("one OpenMP thread", serial_openmp_in_this_thread), ("default threads", None)):
            if threads is None:
                t_all, t_mass = timed("all"), timed("mass")
            else:
                with threads():
                    t_all, t_mass = timed("all"), timed("mass")
            print(f"  {ev.n} poses, {label:18s}: all {1e3 * t_all:7.1f} ms, mass {1e3 * t_mass:7.1f} ms; "
                  f"all / mass = {t_all / t_mass:.2f}  ({load()})")
        p = model.design(ratio=57.0)
        full, mass = design_metrics(ev, p, 14.0), design_metrics(ev, p, 14.0, metrics="mass")
        same = all(full[k] == mass[k] for k in mass)
        print(f"  the mass set's {len(mass)} keys equal the full set's bit for bit: {same}; left out: "
              f"{', '.join(sorted(set(full) - set(mass)))}")


if __name__ == "__main__":
    main()
