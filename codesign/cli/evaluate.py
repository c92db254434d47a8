"""`codesign evaluate`: workspace metrics of one fixed design."""
from __future__ import annotations

import sys

from codesign.cli.options import (_catalogue, _payload_kg, _readings_of, _strict_json, _techs, _vector3, add_design_options,
                                  add_sample_options)
from codesign.errors import CodesignError


def add_parser(sub):
    from codesign.metric.workspace import DEFAULT_REGION
    p = sub.add_parser("evaluate", help="workspace metrics of one fixed design")
    add_design_options(p)
    p.add_argument("--region", default=DEFAULT_REGION, help=f"ISO/TS 15066 body region (default {DEFAULT_REGION})")
    add_sample_options(p)
    p.add_argument("--payload-kg", type=_payload_kg, default=0.0,
                   help="payload held still (kg): in the holding-torque margin and, under the reading "
                        "speed_envelope=pose_torque, in each pose's joint speed limits (default 0)")
    p.add_argument("--payload-com", type=_vector3, default=None, metavar="X,Y,Z",
                   help="payload centre from the tool point (m, flange axes; default 0,0,0)")
    p.add_argument("--json", action="store_true", help="print a JSON object")
    from codesign.path.command import add_path_options
    add_path_options(p)
    p.set_defaults(func=run)


def run(args):
    from codesign.metric.sampling import SampleSpec
    from codesign.metric.workspace import evaluate
    readings = _readings_of(args)
    if args.path is not None:                  # the safe cycle time along a path (codesign.path)
        from codesign.path.command import run_path
        return run_path(args, readings, _catalogue(args), _techs(args.tech))
    if args.ratios is not None:
        from codesign.records.arm import load_arm
        n = load_arm(args.arm).n
        if len(args.ratios) != n:
            raise CodesignError(f"--ratios: expected {n} comma-separated ratios (one per joint), got {len(args.ratios)}")
    res = evaluate(_techs(args.tech), ratio=args.ratio, ratios=args.ratios, reach=args.reach,
                   wrist_position=args.wrist_position, region=args.region,
                   spec=SampleSpec(n_raw=args.samples, seed=args.seed), readings=readings, arm=args.arm,
                   catalogue=_catalogue(args), payload_kg=args.payload_kg, payload_com=args.payload_com)
    if args.json:
        print(_strict_json(res))
        return 0
    d = res["design"]
    print(f"{res['arm']}  technologies {','.join(res['technologies'])}  reach {d['reach_m']:.4g} m"
          f"{'  wrist actuators at ' + format(d['wrist_position'], 'g') + ' (0 wrist, 1 elbow)' if d['wrist_at_elbow'] else ''}")
    print(f"  gear ratios            {', '.join(format(x, 'g') for x in d['gear_ratios'])}")
    print(f"  poses                  {res['n_poses']} kept of {res['n_raw']} ({100 * res['filtered_fraction']:.1f}% filtered)")
    print(f"  M_gm                   {res['M_gm_kg']:.4f} kg  (structure only {res['M_gm_structure_kg']:.4f}, "
          f"actuators only {res['M_gm_actuator_kg']:.4f})")
    print(f"  MRM                    {res['MRM_kg']:.4f} kg")
    print(f"  R_100:1,HD (Eq 54)     {res['R_100_HD']:.4f} x  (M_gm reduction {100 * res['M_gm_reduction']:.2f} %, "
          f"reference M_gm {res['M_gm_reference_kg']:.4f} kg)")
    print(f"  safe speed at M_gm     {res['safe_speed_m_s']:.4f} m/s  ({res['region']}, "
          f"{res['readings']['collision_model']}, {res['readings']['contact']})")
    print(f"  under motor limits     safe speed reachable in {100 * res['reachable_fraction']:.1f} % of poses; "
          f"median achievable {res['median_achievable_safe_speed_m_s']:.4f} m/s")
    if res["torque_margin_min"] < 0:
        print(f"  WARNING: the torque ratings do not hold the arm still at full reach (holding torques "
              f"{', '.join(format(t, '.1f') for t in res['holding_torques_N_m'])} N m); evaluate uses the arm's "
              f"rated torques: size them with a solve that has a payload constraint (see docs/solving.md)",
              file=sys.stderr)
    return 0
