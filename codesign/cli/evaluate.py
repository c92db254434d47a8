"""`codesign evaluate`: workspace metrics of one fixed design."""
from __future__ import annotations

import sys

from codesign.cli.options import (_catalogue, _payload_kg, _readings_of, _strict_json, _techs, _vector3, add_design_options,
                                  add_sample_options)
from codesign.errors import CodesignError
from codesign.metric.sampling import SampleSpec, warn_if_small
from codesign.metric.workspace import DEFAULT_REGION, evaluate
from codesign.records.design_point import DesignPoint, Payload, Setup
from codesign.path.command import add_path_options, run_path


def add_parser(sub):
    p = sub.add_parser("evaluate", help="workspace metrics of one fixed design")
    add_design_options(p)
    p.add_argument("--region", default=DEFAULT_REGION, help=f"ISO/TS 15066 body region (default {DEFAULT_REGION})")
    add_sample_options(p)
    p.add_argument("--payload-kg", type=_payload_kg, default=0.0,
                   help="payload held still (kg): in the holding-torque margin and, under the reading "
                        "speed_envelope=pose_torque, in each pose's joint speed limits (default 0)")
    p.add_argument("--payload-com", type=_vector3, default=None, metavar="X,Y,Z",
                   help="payload centre from the tool point (m, flange axes; default 0,0,0)")
    p.add_argument("--no-baseline", action="store_true",
                   help="skip the arm's reference design (HD 100:1 for the UR arms) on the same sample "
                        "(the 'baseline' and 'region_effect' of the output)")
    p.add_argument("--json", action="store_true", help="print a JSON object")
    p.add_argument("--recompute", action="store_true",
                   help="evaluate anew, although this exact evaluation is stored in the cache "
                        "($CODESIGN_CACHE/evaluations; see docs/reliability.md)")
    add_path_options(p)
    p.set_defaults(func=run)


def run(args):
    # lazy: not loaded by --help (+1 module)
    from codesign.metric.evaluator_cache import EvaluatorCache, arm_record
    from codesign.cli.stored_evaluations import stored_evaluation
    readings = _readings_of(args)
    if args.path is not None:                  # the safe cycle time along a path (codesign.path)
        return run_path(args, readings, _catalogue(args), _techs(args.tech))
    catalogue = _catalogue(args)
    arm = arm_record(args.arm)                 # read once for the whole command
    if args.ratios is not None and len(args.ratios) != arm.n:
        raise CodesignError(f"--ratios: expected {arm.n} comma-separated ratios (one per joint), "
                            f"got {len(args.ratios)}")
    spec = SampleSpec(n_raw=args.samples, seed=args.seed)
    design = DesignPoint(_techs(args.tech, catalogue), ratio=args.ratio, ratios=args.ratios, reach=args.reach,
                         wrist_position=args.wrist_position)
    stored = stored_evaluation(args, arm, catalogue, readings, spec)
    res = None if args.recompute else stored.read()
    if res is None:
        cache = EvaluatorCache(catalogue)
        res = evaluate(design, region=args.region, spec=spec, setup=Setup(arm, catalogue, readings),
                       payload=Payload(args.payload_kg, args.payload_com), cache=cache)
        if not args.no_baseline:
            _add_baseline(res, args, arm, cache, spec, readings)
        _add_cap_warning(res, arm, catalogue, readings)
        stored.write(res)
    else:                                      # the warning a small sample gives when drawn or read
        warn_if_small(res["n_poses"], spec)
    if args.json:
        print(_strict_json(res))
        return 0
    _print(res)
    return 0


def _add_baseline(res, args, arm, cache, spec, readings):
    """res['baseline'] (the arm's reference design on the same sample, region, readings and payload,
    compared metric by metric) and res['region_effect'] (codesign.metric.baseline)."""
    # lazy: numpy, not for --help
    from codesign.metric.baseline import comparison, reference_metrics, region_effect
    catalogue = cache.catalogue
    region = catalogue.region(args.region)
    ref = reference_metrics(arm, readings, cache.sample(arm, spec), region, catalogue, args.payload_kg,
                            args.payload_com)
    res["baseline"] = comparison(res, ref)
    res["region_effect"] = region_effect(res["M_gm_kg"], region, catalogue, readings)


def _add_cap_warning(res, arm, catalogue, readings):
    """res['warnings']: the arm's joint speed cap governing a motor (codesign.model.speed_limits)."""
    # lazy: numpy/casadi, not for --help
    from codesign.model.speed_limits import cap_warning, capped_joints_of
    techs = [catalogue.technology(t) for t in res["technologies"]]
    w = cap_warning(capped_joints_of(arm, techs, res["design"]["gear_ratios"], readings, catalogue))
    res["warnings"] = [w] if w else []


def _print(res):
    # lazy: numpy/casadi, not for --help
    from codesign.infra.display import fmt, fmt_list
    from codesign.metric.baseline import baseline_lines
    from codesign.solve.explain import MARGIN_TOL
    d = res["design"]
    wrist = (f"  wrist actuators at {fmt(d['wrist_position'])} (0 wrist, 1 elbow)" if d["wrist_at_elbow"] else "")
    print(f"{res['arm']}  technologies {','.join(res['technologies'])}  reach {fmt(d['reach_m'])} m{wrist}")
    print(f"  gear ratios            {fmt_list(d['gear_ratios'])}  (joints 1-{len(d['gear_ratios'])})")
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
    print(f"  payload                {fmt(res['payload_kg'])} kg: {res['payload_effect']}")
    if "baseline" in res:
        print("\n".join(baseline_lines(res["baseline"], res.get("region_effect"))))
    for w in res.get("warnings", []):
        print(f"  WARNING: {w}", file=sys.stderr)
    if res["torque_margin_min"] < -MARGIN_TOL:
        print(f"  WARNING: the torque ratings do not hold the arm still at full reach (holding torques "
              f"{fmt_list(res['holding_torques_N_m'], 3)} N m, joints 1-{len(res['holding_torques_N_m'])}); "
              f"evaluate uses the arm's rated torques: size them with a solve that has a payload constraint "
              f"(see docs/solving.md)", file=sys.stderr)
    return 0
