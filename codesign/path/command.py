"""`codesign evaluate --path FILE`: the safe cycle time of a path at one fixed design (docs/path.md)."""
from __future__ import annotations

import sys
from pathlib import Path

from codesign.cli.exit_codes import EXIT_NOT_CONVERGED
from codesign.cli.options import _strict_json
from codesign.errors import CodesignError
from codesign.records.design_point import DesignPoint, Setup


def add_path_options(p):
    """The path options of `codesign evaluate`."""
    p.add_argument("--path", metavar="FILE", default=None,
                   help="the safe cycle time along the [path] of FILE (a problem or path file, docs/path.md) "
                        "instead of the workspace metrics")
    p.add_argument("--grid-points", type=int, default=None, metavar="N",
                   help="with --path: grid intervals per segment (default the file's path.grid_points)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="with --path: output folder for path.json, profile.csv, profile.png "
                        "(default results/path-<file stem>-<technologies>)")


def run_path(args, readings, catalogue, techs):
    # lazy: numpy/casadi and modules --help does not load
    from codesign.infra.transaction import check_writable
    from codesign.path.cycle import NotConverged, evaluate_path
    from codesign.path.outputs import PATH_FILES, write_path_result
    if args.grid_points is not None and not 4 <= args.grid_points <= 5000:
        raise CodesignError(f"--grid-points: expected an integer in [4, 5000], got {args.grid_points}")
    label = "-".join(dict.fromkeys(techs if isinstance(techs, (list, tuple)) else [techs]))
    out = Path(args.out) if args.out else Path("results") / f"path-{Path(args.path).stem}-{label}"
    check_writable(out, owned=PATH_FILES)               # before any work
    try:
        design = DesignPoint(techs, ratio=args.ratio, ratios=args.ratios, reach=args.reach,
                             wrist_position=args.wrist_position)
        res, table = evaluate_path(args.path, design, setup=Setup(args.arm, catalogue, readings),
                                   grid_points=args.grid_points)
    except NotConverged as exc:
        print(f"NOT CONVERGED: {exc}; nothing written", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    write_path_result(out, res, table, f"{Path(args.path).name}: {', '.join(dict.fromkeys(res['technologies']))}")
    if args.json:
        print(_strict_json(res))
        return 0
    print(format_path_result(res))
    print(f"  wrote {out}/path.json, profile.csv, profile.png")
    return 0


def format_path_result(res) -> str:
    r = res["readings"]
    lines = [f"path {res['path']}  technologies {','.join(dict.fromkeys(res['technologies']))}  payload "
             f"{res['payload_kg']:g} kg  ({r['collision_model']}, {r['contact']})"]
    hd = ""
    if "hd_100_cycle_time_s" in res:
        hd = (f"  (HD 100:1 {res['hd_100_cycle_time_s']:.4f} s: "
              f"{100 * res['shorter_cycle_than_hd_100']:.1f} % shorter cycle)")
    lines.append(f"  cycle time             {res['cycle_time_s']:.4f} s{hd}")
    for seg, dwell in zip(res["segments"], res["dwell_s"]):
        lim = ", ".join(f"{k} {100 * v:.0f} %" for k, v in list(seg["limiting_shares"].items())[:3])
        lines.append(f"  segment {seg['segment']:<3d}{seg['region']:<28s}{seg['time_s']:.4f} s"
                     f"{f' + dwell {dwell:g} s' if dwell else ''}  limited by {lim}")
    gc = res.get("grid_convergence")
    if gc:
        lines.append(f"  grid convergence       N = {gc['N']}: {gc['time_N_s']:.4f} s, 2N: {gc['time_2N_s']:.4f} s "
                     f"({100 * gc['relative_difference']:.2f} %, tolerance {100 * gc['tolerance']:g} %) "
                     f"{'passed' if gc['passed'] else 'FAILED'}")
    pr = res["prices_s_per_percent"]
    worst = lambda v: max(range(len(v)), key=lambda j: abs(v[j]))          # noqa: E731
    jt, jw = worst(pr["rated_torque"]), worst(pr["joint_speed_limit"])
    lines.append(f"  prices (s per +1 %)    permissible speed {pr['permissible_speed']:+.4f}; rated torque joint "
                 f"{jt + 1} {pr['rated_torque'][jt]:+.4f}; joint speed limit joint {jw + 1} "
                 f"{pr['joint_speed_limit'][jw]:+.4f}")
    return "\n".join(lines)
