"""`codesign fit-actuator`: fit scaling-law parameters of a technology to datasheet points."""
from __future__ import annotations

import sys
from pathlib import Path

from codesign.cli.options import _catalogue, _strict_json, add_catalogue_option


def add_parser(sub):
    p = sub.add_parser("fit-actuator", help="fit scaling-law parameters of a technology to datasheet points")
    p.add_argument("file", help="fit file: [actuator] name, base, fit and [[points]] (see docs/data-files.md)")
    p.add_argument("--out", help="write the fitted [technologies.NAME] table here (a user catalogue file)")
    p.add_argument("--json", action="store_true", help="print a JSON object")
    add_catalogue_option(p)
    p.set_defaults(func=run)


def run(args):
    # lazy: numpy/casadi and modules --help does not load
    from codesign.infra.atomic import atomic_write
    from codesign.infra.transaction import check_writable_file
    from codesign.study.fit_actuator import fit, load_fit_file, technology_toml
    if args.out:
        check_writable_file(args.out)       # before any work: a folder or an unwritable place is named as --out
    cat = _catalogue(args)
    spec = load_fit_file(args.file, cat)
    res = fit(spec, cat.laws)
    snippet = technology_toml(res["technology"], f"fitted by codesign fit-actuator from {args.file}", res["motor"])
    if args.out:
        atomic_write(Path(args.out), snippet)
    if args.json:
        out = {k: v for k, v in res.items() if k not in ("technology", "motor")}
        out["technology_toml"] = snippet
        print(_strict_json(out))
        return 0
    print(f"{spec.name}: {len(spec.fit)} parameters of {spec.base.name} fitted to {len(res['points'])} datasheet values")
    for k, v in res["parameters"].items():
        print(f"  {k:<22s} {v:.6g}")
    print(f"  {'ratio':>8s} {'torque N m':>11s} {'quantity':<15s} {'datasheet':>11s} {'model':>11s} {'residual':>9s}")
    for r in res["points"]:
        print(f"  {r['ratio']:>8g} {r['torque_N_m']:>11g} {r['quantity']:<15s} {r['datasheet']:>11.5g} "
              f"{r['model']:>11.5g} {100 * r['relative_residual']:>8.2f}%")
    print(f"  RMS relative residual {100 * res['rms_relative_residual']:.3f} %, max {100 * res['max_abs_relative_residual']:.3f} %")
    if not res["identifiable"]:
        print(f"  WARNING: the data determine only {res['jacobian_rank']} of the {len(spec.fit)} parameters; "
              f"fit fewer parameters or add points at other ratios/torques", file=sys.stderr)
    if args.out:
        print(f"  wrote {args.out} (use it with --catalogue {args.out})")
    else:
        print("\n" + snippet)
    return 0
