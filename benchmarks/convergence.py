"""Convergence of the workspace metric M_gm with the pose sample (section 2.7).

The paper states that its ~115,000-pose sample gives the same M_gm as 700,000 poses
within +-0.43 %. This script compares, for several designs, M_gm (kg) on

  * the default sample (SampleSpec(): n_raw 164,000, seed 0),
  * samples of the same size with other seeds,
  * one big sample (n_raw 1,000,000 by default, >= 700,000 poses kept),

and prints a table with the relative differences and the kept counts of every sample.
One compiled evaluator is built per technology (on a tiny sample) and reused through
`for_sample`; the big sample is processed in chunks of poses so that only one chunk's
pose regressors (230 doubles per pose for these designs) are in memory at a time.

    python benchmarks/convergence.py [--big 1000000] [--big-seed 0] [--seeds 0 1 2 3 4]
                                     [--chunk 200000] [--mr-ratios 20 57 114] [--hd-ratio 100]
"""
from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from codesign.metric.evaluator import WorkspaceEvaluator
from codesign.model import ArmModel
from codesign.metric.sampling import DEFAULT_N_RAW, PoseSample, SampleSpec, draw


def chunks(sample: PoseSample, size: int):
    """PoseSample slices of at most `size` poses (views of the parent's arrays)."""
    for a in range(0, sample.n, size):
        b = min(a + size, sample.n)
        yield PoseSample(sample.q[a:b], sample.spec, sample.n_raw, sample.det[a:b])


def masses_on(evaluators, designs, sample: PoseSample, chunk: int) -> dict:
    """Per-pose maximal reflected masses (kg) of every design on `sample`, chunk by chunk."""
    out = {d: [] for d in designs}
    for part in chunks(sample, chunk):
        for tech, ev in evaluators.items():
            ev_s = ev.for_sample(part)          # pose regressors of this chunk only
            for d in designs:
                if d[0] == tech:
                    out[d].append(ev_s.masses(designs[d]))
            del ev_s
    return {d: np.concatenate(v) for d, v in out.items()}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--big", type=int, default=1_000_000, help="n_raw of the big sample (default 1,000,000)")
    ap.add_argument("--big-seed", type=int, default=0, help="seed of the big sample (default 0)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4],
                    help="seeds of the default-size samples (default 0 1 2 3 4; 0 is the default sample)")
    ap.add_argument("--n-raw", type=int, default=DEFAULT_N_RAW, help=f"n_raw of the seeded samples (default {DEFAULT_N_RAW})")
    ap.add_argument("--chunk", type=int, default=200_000, help="poses per chunk (default 200,000)")
    ap.add_argument("--mr-ratios", type=float, nargs="+", default=[20.0, 57.0, 114.0],
                    help="gearing ratios of the Gen1/Gen2/Gen3 designs (default 20 57 114)")
    ap.add_argument("--hd-ratio", type=float, default=100.0, help="gearing ratio of the HD design (default 100)")
    args = ap.parse_args()
    if args.chunk < 1 or args.big < 1 or args.n_raw < 1:
        ap.error("--big, --n-raw and --chunk must be positive integers")
    t0 = time.perf_counter()

    # ---- one compiled evaluator per technology, built on a tiny sample -----------------------
    techs = ["hd", "gen1", "gen2", "gen3"]
    models = {t: ArmModel(technologies=t) for t in techs}
    tiny = draw(models["hd"], SampleSpec(n_raw=200))
    evaluators = {t: WorkspaceEvaluator(models[t], tiny) for t in techs}
    designs = {("hd", args.hd_ratio): models["hd"].design(ratio=args.hd_ratio)}
    for t in ("gen1", "gen2", "gen3"):
        for r in args.mr_ratios:
            designs[(t, r)] = models[t].design(ratio=r)
    t_prep = time.perf_counter() - t0
    print(f"prepared {len(evaluators)} compiled evaluators, {len(designs)} designs in {t_prep:.1f} s")

    # ---- samples -------------------------------------------------------------------------------
    model = models["hd"]                       # the filter uses the unit-reach arm: design-independent
    samples_info = []                          # (label, n_raw, kept, filtered fraction, seconds)
    M_seed = {}                                # seed -> {design: M_gm}
    M_default = None
    for seed in args.seeds:
        t = time.perf_counter()
        s = draw(model, SampleSpec(n_raw=args.n_raw, seed=seed))
        m = masses_on(evaluators, designs, s, args.chunk)
        M_seed[seed] = {d: float(np.median(v)) for d, v in m.items()}
        dt = time.perf_counter() - t
        samples_info.append((f"seed {seed}", s.n_raw, s.n, s.filtered_fraction, dt))
        if seed == 0 and args.n_raw == DEFAULT_N_RAW:
            M_default = M_seed[seed]
            # chunking check: the same sample in small chunks gives exactly the same medians
            mc = masses_on(evaluators, designs, s, max(1, s.n // 7))
            assert all(np.array_equal(mc[d], m[d]) for d in designs), "chunked masses differ"
        del s, m
    if M_default is None:                      # seed 0 not asked for: draw the default sample
        s = draw(model, SampleSpec())
        m = masses_on(evaluators, designs, s, args.chunk)
        M_default = {d: float(np.median(v)) for d, v in m.items()}
        samples_info.insert(0, ("default", s.n_raw, s.n, s.filtered_fraction, float("nan")))
        del s, m

    t = time.perf_counter()
    big = draw(model, SampleSpec(n_raw=args.big, seed=args.big_seed))
    t_draw = time.perf_counter() - t
    m = masses_on(evaluators, designs, big, args.chunk)
    M_big = {d: float(np.median(v)) for d, v in m.items()}
    dt = time.perf_counter() - t
    samples_info.append((f"big (seed {args.big_seed})", big.n_raw, big.n, big.filtered_fraction, dt))
    n_chunks = -(-big.n // args.chunk)
    del big, m

    # ---- report --------------------------------------------------------------------------------
    print()
    print("samples (SampleSpec ranges and det threshold at their defaults):")
    print(f"  {'sample':<16} {'n_raw':>10} {'kept':>10} {'filtered':>9} {'time s':>8}")
    for label, n_raw, kept, frac, secs in samples_info:
        print(f"  {label:<16} {n_raw:>10,} {kept:>10,} {100 * frac:>8.2f}% {secs:>8.1f}")
    print(f"  big sample: draw + filter {t_draw:.1f} s, processed in {n_chunks} chunk(s) of <= {args.chunk:,} poses")
    print()
    seeds = list(M_seed)
    print("M_gm (kg): median over the sample of the maximal reflected mass")
    print(f"  rel diff = M_gm(default)/M_gm(big) - 1;  seed spread = (max - min)/mean over seeds {seeds};")
    print("  max |seed - big| = max over seeds of |M_gm(seed)/M_gm(big) - 1|")
    head = (f"  {'design':<12} {'M_gm default':>12} {'M_gm big':>10} {'rel diff':>9} "
            f"{'seed min':>9} {'seed max':>9} {'seed spread':>11} {'max|seed-big|':>13}")
    print(head)
    print("  " + "-" * (len(head) - 2))
    worst = (0.0, 0.0)
    for d in designs:
        name = f"{d[0].upper() if d[0] == 'hd' else d[0].capitalize()} {d[1]:g}:1"
        vals = np.array([M_seed[s][d] for s in seeds])
        rel = M_default[d] / M_big[d] - 1
        spread = (vals.max() - vals.min()) / vals.mean()
        dev = np.max(np.abs(vals / M_big[d] - 1))
        worst = (max(worst[0], abs(rel)), max(worst[1], dev))
        print(f"  {name:<12} {M_default[d]:>12.5f} {M_big[d]:>10.5f} {100 * rel:>+8.3f}% "
              f"{vals.min():>9.5f} {vals.max():>9.5f} {100 * spread:>10.3f}% {100 * dev:>12.3f}%")
    print(f"  largest |rel diff| {100 * worst[0]:.3f} %, largest |seed - big| {100 * worst[1]:.3f} % "
          f"(paper: +-0.43 % between ~115,000 and 700,000 poses)")
    ref = ("hd", args.hd_ratio)
    print()
    print(f"R = 1 - M_gm/M_gm(HD {args.hd_ratio:g}:1), both on the same sample (R_100:1,HD when the HD ratio is 100);")
    print("  seed range = max - min over the seeds, in percentage points")
    head = f"  {'design':<12} {'R default':>10} {'R big':>8} {'seed min':>9} {'seed max':>9} {'seed range':>11}"
    print(head)
    print("  " + "-" * (len(head) - 2))
    for d in designs:
        if d == ref:
            continue
        name = f"{d[0].capitalize()} {d[1]:g}:1"
        R = np.array([1 - M_seed[s][d] / M_seed[s][ref] for s in seeds])
        print(f"  {name:<12} {100 * (1 - M_default[d] / M_default[ref]):>9.3f}% {100 * (1 - M_big[d] / M_big[ref]):>7.3f}% "
              f"{100 * R.min():>8.3f}% {100 * R.max():>8.3f}% {100 * (R.max() - R.min()):>8.3f} pp")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print()
    print(f"wall time {time.perf_counter() - t0:.1f} s; process peak RSS {rss:.0f} MiB")


if __name__ == "__main__":
    main()
