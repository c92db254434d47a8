"""Benchmark: the Jacobian of a problem's [task] rows, two ways, in one process.

"mx_map": CasADi's own AD through the per-pose SX function mapped over the task poses inside
the MX graph (what the NLP did before); "callback": the rows read one VectorCallback that
evaluates the per-pose function and its explicit SX Jacobian over the task poses with a
two-thread map (codesign.solve.task_constraints.TaskRequirement.stacked, what the NLP does
now). Both give the same numbers (checked); the script prints the time per Jacobian and the ratio.

    python benchmarks/bench_task_rows.py [PROBLEM] [--repeat 20]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("problem", nargs="?", default=str(ROOT / "problems" / "ur5e_task_gen2.toml"))
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    import dataclasses
    from codesign.problem.loader import load_problem
    from codesign.solve.nlp import DesignNLP
    prob = load_problem(args.problem)
    prob = dataclasses.replace(prob, sample=dataclasses.replace(prob.sample, n_raw=2000))   # the rows do not use it
    nlp = DesignNLP(prob)
    tr, m, poses = nlp.task_requirement, nlp.model, nlp.task_poses
    K = len(poses)
    p = ca.MX.sym("p", m.n_design)
    Q = ca.DM(np.asarray(poses, dtype=float).T)
    ways = {"mx_map": ca.vec(tr._f_stack.map(K)(Q, p)),
            "callback": ca.vertcat(*[ca.vec(b) for b in tr.stacked(p, poses)])}
    # the callback's blocks are the same entries as the map's, reordered by block: compare sorted
    p0 = np.asarray(nlp.p_of_x(nlp.x_init), dtype=float)
    print(f"{Path(args.problem).name}: {K} task poses, {m.n_design} design variables, "
          f"{tr.n_stack * m.n} stacked entries per pose")
    times, jacs = {}, {}
    for name, expr in ways.items():
        J = ca.Function(f"jac_{name}", [p], [ca.jacobian(expr, p)])
        J(p0)                                             # warm-up (builds derivative functions)
        t0 = time.perf_counter()
        for k in range(args.repeat):
            out = J(p0 * (1 + 1e-9 * k))                  # a new design each time: no cached value
        times[name] = (time.perf_counter() - t0) / args.repeat
        jacs[name] = np.sort(np.array(out).ravel())
        print(f"  {name:9s} {1e3 * times[name]:8.2f} ms per Jacobian")
    err = np.max(np.abs(jacs["mx_map"] - jacs["callback"])) / max(1.0, np.max(np.abs(jacs["mx_map"])))
    print(f"  ratio mx_map / callback: {times['mx_map'] / times['callback']:.2f}  (same entries to {err:.1e})")


if __name__ == "__main__":
    main()
