"""`codesign calibrate`: fit free readings to published targets."""
from __future__ import annotations

import dataclasses
import sys

from codesign.cli.exit_codes import EXIT_NOT_CONVERGED
from codesign.cli.options import _int_in, _reading_dict, add_catalogue_option
from codesign.metric.sampling import MAX_N_RAW


def add_parser(sub):
    p = sub.add_parser("calibrate", help="fit free readings to published targets (weighted least squares, IPOPT)")
    p.add_argument("problem", help="calibration-problem file, e.g. problems/calibrate_paper_table4.toml")
    p.add_argument("--out", required=True, help="output directory (result.json, targets.csv, parameters.csv, readings.toml)")
    p.add_argument("--free", help="comma-separated subset of the declared parameters to fit")
    p.add_argument("--set", action="append", metavar="READING=VALUE", help="fix a reading, e.g. reflected_mass=orientation_held")
    p.add_argument("--samples", type=_int_in(1, MAX_N_RAW), help="override the problem's Latin-hypercube size")
    p.add_argument("--seed", type=_int_in(0, 2**32 - 1), help="override the problem's sampling seed")
    p.add_argument("--multistart", type=_int_in(1, 10_000), help="override the number of starts")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    add_catalogue_option(p)
    p.set_defaults(func=run)


def run(args):
    # lazy: numpy/casadi/scipy/pandas and modules --help does not load
    from codesign.calibrate.fit import fit
    from codesign.calibrate.problem import load_calibration_problem
    from codesign.calibrate.writer import OUTPUT_FILES, write
    from codesign.infra.transaction import check_writable
    prob = load_calibration_problem(args.problem, extra_catalogues=args.catalogue or ())
    check_writable(args.out, owned=OUTPUT_FILES)     # before any work; a folder of other files is not replaced
    if args.set:
        prob = prob.with_readings(**_reading_dict(args.set))
    if args.free:
        prob = prob.select([x.strip() for x in args.free.split(",")])
    if args.samples is not None or args.seed is not None:
        spec = dataclasses.replace(prob.sample, **{k: v for k, v in (("n_raw", args.samples), ("seed", args.seed))
                                                   if v is not None})
        prob = dataclasses.replace(prob, sample=spec)
    if args.multistart is not None:
        prob = dataclasses.replace(prob, solver=dataclasses.replace(prob.solver, multistart=args.multistart))
    say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    say(f"calibrating {', '.join(f.name for f in prob.free)} against {len(prob.targets)} targets "
        f"({prob.sample.n_raw} raw poses, seed {prob.sample.seed}, {prob.solver.multistart} starts)")
    res = fit(prob, progress=say)
    cmd = " ".join(["codesign", "calibrate"] + sys.argv[2:]) if sys.argv[1:2] == ["calibrate"] else ""
    out = write(prob, res, args.out, cmd)
    if res.status != "converged":
        print(f"FAILED: no start converged (see {args.out}/result.json)", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    print(f"converged: chi^2 {res.chi2:.4g} ({len(prob.targets)} targets, {len(prob.free)} parameters)")
    for t in out["targets"]:
        extra = f" at {t['ratio_opt']:.4g}:1" if t["ratio_opt"] == t["ratio_opt"] and t["ratio_opt"] is not None else ""
        print(f"  {t['target']:<34s} model {t['model']:.4g}{extra}  target {t['value']:.4g}  "
              f"residual {t['residual']:+.3g} ({100 * t['relative_residual']:+.1f} %)")
    for r in out["parameters"]:
        print(f"  {r['parameter']:<34s} {r['value']:.5g} +- {r['std']:.2g}{'  (at bound)' if r['at_bound'] else ''}")
    print(f"  singular values (range-scaled) {', '.join(format(x, '.3g') for x in res.singular_values)}")
    print(f"  wrote {args.out}/result.json, targets.csv, parameters.csv, readings.toml")
    return 0
