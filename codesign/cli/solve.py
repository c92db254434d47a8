"""`codesign solve`: solve a declared design problem, and print the explanation of its result."""
from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from codesign.cli.exit_codes import EXIT_NOT_CONVERGED
from codesign.cli.options import _int_in, _reading_dict, add_catalogue_option, add_readings_file_options
from codesign.errors import InputError
from codesign.metric.sampling import MAX_N_RAW


def add_parser(sub):
    p = sub.add_parser("solve", help="solve a declared design problem (TOML) with IPOPT")
    p.add_argument("problem", help="problem file, e.g. problems/default.toml")
    p.add_argument("--out", help="output directory (default results/<problem name>)")
    p.add_argument("--samples", type=_int_in(1, MAX_N_RAW), help="override the problem's Latin-hypercube size")
    p.add_argument("--seed", type=_int_in(0, 2**32 - 1), help="override the problem's sampling seed")
    p.add_argument("--multistart", type=_int_in(1, 10_000), help="override the number of starts")
    p.add_argument("--arm", help="override [problem] arm: a packaged arm name (codesign arms), an arm file or a "
                                 "URDF placement file")
    p.add_argument("--tech", help="override [problem] technology: one name, or one comma-separated name per joint")
    p.add_argument("--set", action="append", metavar="READING=VALUE",
                   help="override a model reading over the problem's (repeatable; docs/model.md), "
                        "e.g. --set collision_model=paper_eq1")
    p.add_argument("--presolve-poses", type=_int_in(0, MAX_N_RAW), metavar="N",
                   help="override [solver] presolve_poses: the floor of the staged solve's sub-sample "
                        "(0: every start on the full sample)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    add_catalogue_option(p)
    add_readings_file_options(p)
    p.set_defaults(func=run)


def load_with_overrides(args):
    """The problem file with the command line's overrides applied, and the record of them (the
    `overrides` of result.json: only what was given)."""
    # lazy: numpy, not for --help
    from codesign.problem.loader import load_problem
    over, record = {}, {}
    if args.arm:
        arm = str(Path(args.arm).resolve()) if Path(args.arm).is_file() else args.arm
        over["arm"], record["arm"] = arm, args.arm
    if args.tech:
        names = [t.strip() for t in args.tech.split(",")]
        over["technology"] = names[0] if len(names) == 1 else names
        record["technology"] = over["technology"]
    problem = load_problem(args.problem, extra_catalogues=args.catalogue or (), overrides=over)
    if args.catalogue:
        record["catalogue"] = list(args.catalogue)
    if args.samples is not None or args.seed is not None:
        spec = dataclasses.replace(problem.sample, **{k: v for k, v in (("n_raw", args.samples), ("seed", args.seed))
                                                      if v is not None})
        problem = dataclasses.replace(problem, sample=spec)
        record.update({k: v for k, v in (("samples", args.samples), ("seed", args.seed)) if v is not None})
    if args.multistart is not None:
        problem = dataclasses.replace(problem, solver=dataclasses.replace(problem.solver, multistart=args.multistart))
        record["multistart"] = args.multistart
    if args.presolve_poses is not None:
        problem = dataclasses.replace(problem, solver=dataclasses.replace(problem.solver,
                                                                          presolve_poses=args.presolve_poses))
        record["presolve_poses"] = args.presolve_poses
    if args.preset or args.readings_file:
        # lazy: not loaded by --help (+32 modules)
        from codesign.records.readings_file import base_overrides
        problem = dataclasses.replace(problem, readings=problem.readings.replace(
            **base_overrides(args.preset, args.readings_file)))
        record.update({k: v for k, v in (("preset", args.preset), ("readings_file", args.readings_file)) if v})
    if args.set:
        sets = _reading_dict(args.set)
        try:
            problem = dataclasses.replace(problem, readings=problem.readings.replace(**sets))
        except InputError as exc:
            raise InputError(f"--set: {exc}") from None
        record["readings"] = {k: getattr(problem.readings, k) for k in sets}
    return problem, record


def run(args):
    # lazy: numpy/casadi, not for --help
    from codesign.solve import solve
    problem, overrides = load_with_overrides(args)
    out = Path(args.out) if args.out else Path("results") / problem.name
    # lazy: numpy/casadi and modules --help does not load
    from codesign.infra.transaction import check_writable
    from codesign.solve.outputs import OUTPUT_FILES
    check_writable(out, owned=OUTPUT_FILES)     # before any work; a folder of other files is not replaced
    if not args.out:
        print(f"writing results to {out}/")
    if overrides:
        print(f"over the problem file: {', '.join(f'{k} = {v}' for k, v in overrides.items())}")
    res = solve(problem, out, progress=(lambda *a: None) if args.quiet else print, overrides=overrides)
    if res.success:
        # lazy: numpy, not for --help
        from codesign.infra.display import fmt, fmt_list
        from codesign.metric.baseline import baseline_lines
        m = res.metrics
        print(f"{res.status}: {res.objective_kind} = {fmt(res.fun)} {res.objective_unit} "
              f"({res.solver['n_converged']}/{res.solver['multistart']} starts converged; best is start "
              f"{res.best_start})")
        units = {"reach": " m", "torques": " N m"}          # ratios and the wrist position are pure numbers
        for k, v in res.design.items():
            print(f"  {k:<16s} {fmt_list(v) if isinstance(v, list) else fmt(v)}{units.get(k, '')}"
                  f"{f'  (joints 1-{len(v)})' if isinstance(v, list) else ''}")
        print(f"  M_gm {m['M_gm_kg']:.4f} kg, R_100:1,HD {m['R_100_HD']:.4f} x, safe speed "
              f"{m['safe_speed_m_s']:.4f} m/s ({m['region']})"
              + (f", reachable in {100 * m['reachable_fraction']:.1f} % of poses, median achievable "
                 f"{m['median_achievable_safe_speed_m_s']:.4f} m/s" if "reachable_fraction" in m else ""))
        print(f"  payload {fmt(m['task_payload_kg'])} kg: {m['payload_effect']}")
        if res.baseline is not None:
            print("\n".join(baseline_lines(res.baseline, res.region_effect)))
        if "path" in m:
            pa = m["path"]
            print(f"  cycle time {pa['cycle_time_s']:.4f} s (time-optimal profile at this design, {pa['grid_points']} "
                  f"intervals per segment); yardstick HD 100:1 on the same arm and path {pa['hd_100_cycle_time_s']:.4f} s: "
                  f"ratio {pa['cycle_time_ratio_to_hd_100']:.4f}, {100 * pa['shorter_cycle_than_hd_100']:.1f} % shorter cycle")
        _print_explanation(res)
        print(f"  wrote {out}/result.json, design.csv, starts.csv, solve.log, distribution.png")
        return 0
    print(f"NOT CONVERGED: {res.status} ({res.message}; see {out}/result.json and solve.log)",
          file=sys.stderr)
    return EXIT_NOT_CONVERGED


def _print_explanation(res):
    """Masses, active bounds and constraints with their prices, and warnings (codesign.solve.explain)."""
    # lazy: numpy, not for --help
    from codesign.infra.display import fmt
    e = res.explanation
    if e:
        base = f", {fmt(e['actuator_mass_on_base_kg'], 3)} kg of it on the base" if e["actuators_on_base"] else ""
        print(f"  arm mass {e['total_arm_mass_kg']:.3f} kg (structure {e['structure_mass_kg']:.3f} kg, actuators "
              f"{e['actuator_mass_kg']:.3f} kg{base})")
        for b in e["variables_on_bounds"]:
            unit = "" if b["unit"] in ("", "-") else f" {b['unit']}"         # a ratio or share has none
            print(f"  on {b['bound']} bound: {b['variable']} = {fmt(b['value'])}{unit}  "
                  f"(price {b['price_per_unit']:+.3g} {b['price_unit']})")
            if b.get("reason"):
                print(f"    why this bound: {b['reason']}")
        for c in e["active_constraints"]:
            print(f"  active: {c['constraint']}  (price {c['price_per_unit']:+.3g} {c['price_unit']})")
        for r in e.get("requirement_prices", []):
            print(f"  requirement {r['requirement']} = {fmt(r['value'])} {r['unit']}: one {r['unit']} more changes "
                  f"the objective by {r['price_per_unit']:+.3g} {r['price_unit'].split(' per ')[0]}")
    for w in res.warnings:
        print(f"  WARNING: {w}")
