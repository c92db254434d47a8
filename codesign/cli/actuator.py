"""`codesign actuator`: mass and output inertia of one actuator."""
from __future__ import annotations

import math

from codesign.cli.options import _catalogue, _ranged, _strict_json, add_catalogue_option
from codesign.errors import CodesignError
from codesign.records.readings import Readings


def add_parser(sub):
    p = sub.add_parser("actuator", help="mass and output inertia of one actuator")
    p.add_argument("tech", help="technology name (see codesign/data/actuators.toml)")
    p.add_argument("--ratio", type=_ranged("ratio"), required=True, help="gearing ratio i (-)")
    p.add_argument("--torque", type=_ranged("torque"), required=True, help="indicated torque T_a,ind (N m)")
    p.add_argument("--json", action="store_true", help="print a JSON object")
    add_catalogue_option(p)
    p.set_defaults(func=run)


def run(args):
    # lazy: numpy/casadi, not for --help
    from codesign.model import actuator_laws as act
    cat = _catalogue(args)
    tech = cat.get(args.tech)
    readings = Readings()
    mass = float(act.actuator_mass(tech, args.ratio, args.torque, readings, cat.laws))
    inertia = float(act.output_inertia(tech, args.ratio, args.torque, readings, cat.laws))
    if not (math.isfinite(mass) and math.isfinite(inertia) and mass > 0 and inertia > 0):
        raise CodesignError(f"{tech.name} at ratio {args.ratio:g}, torque {args.torque:g} N m: mass {mass:g} kg, "
                            f"inertia {inertia:g} kg m^2 are not finite and positive (outside the model's range)")
    out = {"technology": tech.name, "kind": tech.kind, "ratio": args.ratio, "torque_N_m": args.torque,
           "mass_kg": mass, "output_inertia_kg_m2": inertia,
           "torque_to_mass_N_m_per_kg": args.torque / mass, "torque_to_inertia_N_m_per_kg_m2": args.torque / inertia}
    if args.json:
        print(_strict_json(out))
    else:
        print(f"{tech.name} ({tech.description})")
        print(f"  gearing ratio i        {args.ratio:g}")
        print(f"  torque T_a,ind         {args.torque:g} N m")
        print(f"  mass                   {mass:.6g} kg")
        print(f"  output inertia         {inertia:.6g} kg m^2")
        print(f"  torque-to-mass         {out['torque_to_mass_N_m_per_kg']:.6g} N m/kg")
        print(f"  torque-to-inertia      {out['torque_to_inertia_N_m_per_kg_m2']:.6g} N m/(kg m^2)")
    return 0
