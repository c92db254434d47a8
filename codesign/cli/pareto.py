"""`codesign pareto`: objective against one [task] requirement or the [path] cycle-time bound, warm-started along the front."""
from __future__ import annotations

import dataclasses

from codesign.cli.exit_codes import EXIT_NOT_CONVERGED
from codesign.cli.options import _floats, _int_in
from codesign.metric.sampling import MAX_N_RAW


def add_parser(sub):
    p = sub.add_parser("pareto", help="objective against one [task] requirement or the [path] cycle-time bound, warm-started along the front")
    p.add_argument("problem", help="problem file with a [task] (or, for max_cycle_time_s, a [path]) section, e.g. problems/ur5e_task_gen2.toml")
    p.add_argument("--quantity", default="payload_kg",
                   help="requirement swept: payload_kg, acceleration_m_s2, speed_m_s, reach_m ([task]) or max_cycle_time_s ([path])")
    p.add_argument("--values", required=True, help="comma-separated values of the requirement (SI)")
    p.add_argument("--out", required=True, help="front directory (point_KK/, pareto.csv/json/png); rerun resumes")
    p.add_argument("--samples", type=_int_in(1, MAX_N_RAW), help="override the problem's Latin-hypercube size")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=run)


def run(args):
    # lazy: numpy/casadi, not for --help
    from codesign.problem.loader import load_problem
    from codesign.study.pareto import trace
    problem = load_problem(args.problem)
    if args.samples is not None:
        problem = dataclasses.replace(problem, sample=dataclasses.replace(problem.sample, n_raw=args.samples))
    rows = trace(problem, args.quantity, _floats(args.values, "--values"), args.out,
                 progress=(lambda *a: None) if args.quiet else print)
    for r in rows:
        obj = "-" if r["objective"] is None else f"{r['objective']:.5g} {r['objective_unit']}"
        print(f"  {args.quantity} = {r[args.quantity]:g}: {r['status']}, {r['objective_kind']} {obj}")
    print(f"  wrote {args.out}/pareto.csv, pareto.json, pareto.png")
    # lazy: numpy/casadi, not for --help
    from codesign.solve.ipopt import CONVERGED
    return 0 if all(r["status"] == CONVERGED for r in rows) else EXIT_NOT_CONVERGED
