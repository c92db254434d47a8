"""The paper's reach-scaling rule checked against real arms (issue 10, item 8).

The paper's Figure 10 scales the UR5e between the UR3e's and the UR10e's reach. This script
compares the scaled UR5e at 0.5 m and 1.3 m (for several structure-mass exponents e, reading
structure_mass_exponent) with the real UR3e and UR10e arm files: M_gm with HD at 100:1, and
per technology the global gearing ratio that minimises M_gm and its R = M_gm(HD 100:1) /
M_gm(tech, i*) (the paper's Eq 54 factor) against the same arm at the same reach. The scaled UR5e is evaluated with the
UR5e's rated torques (the paper scales lengths and structure, not the actuators) and with the
real arm's rated torques (to separate the structure scaling from the actuator sizes).
Prints a Markdown table and, per e, the RMS of log(M_gm scaled / M_gm real) over the two arms.

    python benchmarks/reach_scaling_vs_real.py [--samples 40000] [--exponents 0,1,2,3]
"""
from __future__ import annotations

import argparse
import math

import numpy as np
from scipy.optimize import minimize_scalar

from codesign.metric.sampling import SampleSpec
from codesign.metric.evaluator_cache import EvaluatorCache
from codesign.model.arm_model import ArmModel
from codesign.records.readings import Readings

TECHS = ("hd", "gen1", "gen2", "gen3")
BOUNDS = {"hd": (20.0, 200.0), "gen1": (5.0, 200.0), "gen2": (5.0, 200.0), "gen3": (5.0, 200.0)}


def M_gm(ev, ratio, reach, torques=None):
    return float(np.median(ev.masses(ev.model.layout.pack(ratio=ratio, reach=reach, torques=torques))))


def optimum(ev, tech, reach, torques=None):
    """Global ratio (-) minimising M_gm (bounded Brent on log i) and its M_gm (kg)."""
    lo, hi = BOUNDS[tech]
    res = minimize_scalar(lambda u: M_gm(ev, math.exp(u), reach, torques), bounds=(math.log(lo), math.log(hi)),
                          method="bounded", options={"xatol": 1e-3})
    return math.exp(res.x), float(res.fun)


def row(arm, reach, readings, spec, torques=None):
    model = ArmModel(arm)
    cache = EvaluatorCache(model.catalogue)
    evs = {t: cache.evaluator(model.arm, (t,) * 6, readings, False, spec) for t in TECHS}
    ref = M_gm(evs["hd"], 100.0, reach, torques)
    out = {"M_gm_hd100": ref}
    for t in TECHS:
        i, m = optimum(evs[t], t, reach, torques)
        out[t] = (i, ref / m)              # Eq 54: a factor
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=40000)
    ap.add_argument("--exponents", default="0,1,2,3")
    args = ap.parse_args()
    spec = SampleSpec(n_raw=args.samples)
    exps = [float(x) for x in args.exponents.split(",")]
    rows = []
    for arm, reach in (("ur3e", 0.5), ("ur10e", 1.3)):
        rows.append((f"{arm} (real)", None, reach, row(arm, None, Readings(), spec)))
        own = ArmModel(arm).arm.rated_torques
        for mode, torques in (("UR5e torques", None), (f"{arm} torques", own)):
            for e in exps:
                rows.append((f"ur5e scaled to {reach} m, {mode}", (mode == "UR5e torques", e), reach,
                             row("ur5e", reach, Readings(structure_mass_exponent=e), spec, torques)))
    head = "| arm | e | M_gm HD 100:1 (kg) | " + " | ".join(f"{t}: i*, R" for t in TECHS) + " |"
    print(head)
    print("|" + "---|" * (3 + len(TECHS)))
    for name, e, reach, r in rows:
        cells = [f"{r[t][0]:.1f}, {r[t][1]:.2f}×" for t in TECHS]
        print(f"| {name} | {'—' if e is None else format(e[1], 'g')} | {r['M_gm_hd100']:.3f} | " + " | ".join(cells) + " |")
    print()
    real = {reach: r for name, e, reach, r in rows if e is None}
    print("| torques of the scaled UR5e | e | RMS log(M_gm scaled / real), HD 100:1 | RMS log(R scaled / real) over gen1-3 | RMS log(i* scaled / real) over gen1-3 |")
    print("|---|---|---|---|---|")
    for key in [(m, e) for m in (True, False) for e in exps]:
        d_m, d_r, d_i = [], [], []
        for name, ee, reach, r in rows:
            if ee != key:
                continue
            rr = real[reach]
            d_m.append(math.log(r["M_gm_hd100"] / rr["M_gm_hd100"]))
            for t in TECHS[1:]:
                d_r.append(math.log(r[t][1] / rr[t][1]))
                d_i.append(math.log(r[t][0] / rr[t][0]))
        rms = lambda v: math.sqrt(sum(x * x for x in v) / len(v))
        print(f"| {'UR5e' if key[0] else 'real arm'} | {key[1]:g} | {rms(d_m):.3f} | {rms(d_r):.3f} | {rms(d_i):.3f} |")
    print(f"\n(samples n_raw = {args.samples}, seed {spec.seed})")


if __name__ == "__main__":
    main()
