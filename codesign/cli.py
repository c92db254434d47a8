"""The `codesign` command line."""
from __future__ import annotations

import argparse
import json
import math
import sys

from . import __version__
from .errors import CodesignError


def _positive_float(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return v


def cmd_actuator(args):
    from . import actuators as act
    from .readings import Readings
    cat = act.default_catalogue()
    tech = cat.get(args.tech)
    readings = Readings()
    mass = float(act.actuator_mass(tech, args.ratio, args.torque, readings))
    inertia = float(act.output_inertia(tech, args.ratio, args.torque, readings))
    out = {"technology": tech.name, "kind": tech.kind, "ratio": args.ratio, "torque_N_m": args.torque,
           "mass_kg": mass, "output_inertia_kg_m2": inertia,
           "torque_to_mass_N_m_per_kg": args.torque / mass, "torque_to_inertia_N_m_per_kg_m2": args.torque / inertia}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{tech.name} ({tech.description})")
        print(f"  gearing ratio i        {args.ratio:g}")
        print(f"  torque T_a,ind         {args.torque:g} N m")
        print(f"  mass                   {mass:.6g} kg")
        print(f"  output inertia         {inertia:.6g} kg m^2")
        print(f"  torque-to-mass         {out['torque_to_mass_N_m_per_kg']:.6g} N m/kg")
        print(f"  torque-to-inertia      {out['torque_to_inertia_N_m_per_kg_m2']:.6g} N m/(kg m^2)")
    return 0


def build_parser():
    ap = argparse.ArgumentParser(prog="codesign", description=__doc__)
    ap.add_argument("--version", action="version", version=f"codesign {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    a = sub.add_parser("actuator", help="mass and output inertia of one actuator")
    a.add_argument("tech", help="technology name (see codesign/data/actuators.toml)")
    a.add_argument("--ratio", type=_positive_float, required=True, help="gearing ratio i (-)")
    a.add_argument("--torque", type=_positive_float, required=True, help="indicated torque T_a,ind (N m)")
    a.add_argument("--json", action="store_true", help="print a JSON object")
    a.set_defaults(func=cmd_actuator)
    return ap


def main(argv=None):
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        return args.func(args)
    except CodesignError as exc:
        print(f"codesign: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
