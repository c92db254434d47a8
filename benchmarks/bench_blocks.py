"""Benchmark: the evaluator's compiled passes over the poses with the block drivers
(codesign.codegen.simd: several poses a call, vectorised) against the per-pose drivers
(CODESIGN_BLOCKS=0), side by side in one process on the same sample and design.

Two evaluators of one configuration (default: gen2 with the report's body region, the default
sample), one built with each driver; for every program (mass, mrm, speed) the value pass
(cs_<p>_batch) and the gradient pass (cs_<p>_vjp_wsum, every pose weighted), then the report
program; each the median of --repeat calls, on one OpenMP thread (as a report's workers and
lanes run) and with the default thread count. Prints both times, the ratio per-pose / blocks,
whether the values are equal bit for bit (the gradient sums to 1e-12: the threads' partial sums
split the poses differently), the CPU model, the vector target and the load average.

    python benchmarks/bench_blocks.py [--tech gen2] [--no-region] [--samples N] [--repeat 7]
"""
from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_joint_solve import load, machine  # noqa: E402


def _median_ms(fn, repeat):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return 1e3 * statistics.median(ts)


def _evaluator(blocks: bool, model, sample, region):
    from codesign.metric.evaluator import WorkspaceEvaluator
    old = os.environ.get("CODESIGN_BLOCKS")
    os.environ["CODESIGN_BLOCKS"] = "1" if blocks else "0"
    try:
        return WorkspaceEvaluator(model, sample, region)
    finally:
        if old is None:
            os.environ.pop("CODESIGN_BLOCKS")
        else:
            os.environ["CODESIGN_BLOCKS"] = old


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tech", default="gen2")
    ap.add_argument("--no-region", action="store_true", help="no body region (no speed program)")
    ap.add_argument("--samples", type=int, default=None, help="raw poses (default: the default sample's)")
    ap.add_argument("--repeat", type=int, default=7)
    a = ap.parse_args(argv)
    from codesign.codegen.simd import LANES, target
    from codesign.metric.evaluator_cache import load_sample
    from codesign.metric.sampling import SampleSpec
    from codesign.model import ArmModel
    from codesign.records.catalogue import default_catalogue
    from codesign.study.report.grids import REGION
    from codesign.study.report.parallel import one_thread_per_worker, serial_openmp_in_this_thread
    spec = SampleSpec() if a.samples is None else SampleSpec(n_raw=a.samples)
    print(f"{machine()}; vector target {target() or 'the compiler default'}, {LANES} lanes; {load()}")
    with one_thread_per_worker():                    # libgomp loaded, so the thread count can be set
        model = ArmModel("ur5e", a.tech)
        sample = load_sample("ur5e", spec)
        region = None if a.no_region else default_catalogue().region(REGION)
        ev_scalar, ev_block = _evaluator(False, model, sample, region), _evaluator(True, model, sample, region)
        p = model.design(ratio=57.0)
        print(f"{a.tech}, region {region.name if region is not None else 'none'}, {ev_block.n:,} poses; "
              f"median of {a.repeat} calls (ms)")
        print(f"{'pass':<22}{'threads':>8}{'per pose':>10}{'blocks':>9}{'ratio':>8}  equal")
        for threads in ("1", "default"):
            ctx = serial_openmp_in_this_thread() if threads == "1" else contextlib.nullcontext()
            with ctx:
                for prog in ev_block.programs:
                    c, _ = ev_block.coefficients(p, speed=(prog == "speed"))
                    O = [ev._run_uncached(prog, c) for ev in (ev_scalar, ev_block)]
                    W = np.random.default_rng(0).normal(size=O[0].shape)
                    eye = np.eye(c.size)
                    g = [ev._wsum(prog, c, eye, W) for ev in (ev_scalar, ev_block)]
                    for label, fns, same in (
                            (f"{prog} value", [lambda ev=ev: ev._run_uncached(prog, c) for ev in (ev_scalar, ev_block)],
                             np.array_equal(O[0], O[1], equal_nan=True)),
                            (f"{prog} gradient", [lambda ev=ev: ev._wsum(prog, c, eye, W) for ev in (ev_scalar, ev_block)],
                             bool(np.allclose(g[0], g[1], rtol=1e-12, atol=1e-12 * np.max(np.abs(g[0])))))):
                        t0, t1 = (_median_ms(fn, a.repeat) for fn in fns)
                        print(f"{label:<22}{threads:>8}{t0:>10.1f}{t1:>9.1f}{t0 / t1:>7.2f}x  {same}")
                r = [ev.report(p) for ev in (ev_scalar, ev_block)]
                same = all(np.array_equal(r[0][k], r[1][k], equal_nan=True) for k in r[0])
                t0, t1 = (_median_ms(lambda ev=ev: ev.report(p), a.repeat) for ev in (ev_scalar, ev_block))
                print(f"{'report value':<22}{threads:>8}{t0:>10.1f}{t1:>9.1f}{t0 / t1:>7.2f}x  {same}")
    print(f"after: {load()}")


if __name__ == "__main__":
    main()
