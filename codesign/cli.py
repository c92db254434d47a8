"""The `codesign` command line."""
from __future__ import annotations

import argparse
import errno
import math
import os
import sys

from codesign import __version__
from codesign.errors import CodesignError

# Exit codes (docs/reliability.md)
EXIT_OK = 0
EXIT_BUG = 1             # an internal error: a bug to report (rerun with --debug)
EXIT_INPUT = 2           # a user mistake: bad option, problem or data file, unwritable output
EXIT_NOT_CONVERGED = 3   # solve: no start converged (the result says why)
EXIT_SYSTEM = 4          # the system refused: out of memory, disk full, no permission
EXIT_SIGINT = 130        # interrupted by SIGINT (Ctrl-C)
EXIT_SIGTERM = 143       # stopped by SIGTERM


def _positive_float(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return v


def _ranged(name):
    """argparse type: a number in the range where the model is finite (codesign.model.ranges)."""
    def parse(text):
        from codesign.model import ranges
        v = _positive_float(text)
        if not ranges.in_range(name, v):
            raise argparse.ArgumentTypeError(f"expected {ranges.describe(name)}, got {text!r}")
        return v
    parse.__name__ = name
    return parse


def _int_in(lo, hi):
    """argparse type: an integer in [lo, hi] (no silent coercion of 0 or negatives)."""
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"expected an integer in [{lo}, {hi}], got {text!r}")
        return v
    parse.__name__ = "integer"
    return parse


def _strict_json(obj) -> str:
    """Strict JSON text: a non-finite value is written null, and named on stderr."""
    from codesign.infra.jsonio import dumps
    nulled = []
    text = dumps(obj, nulled, indent=2)
    if nulled:
        print(f"codesign: warning: not finite, written as null: {', '.join(nulled)}", file=sys.stderr)
    return text


def cmd_actuator(args):
    from codesign.model import actuator_laws as act
    from codesign.records.catalogue import default_catalogue
    from codesign.records.readings import Readings
    cat = default_catalogue()
    tech = cat.get(args.tech)
    readings = Readings()
    mass = float(act.actuator_mass(tech, args.ratio, args.torque, readings))
    inertia = float(act.output_inertia(tech, args.ratio, args.torque, readings))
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


def _ratios(text):
    parts = text.split(",")
    return [_ranged("ratio")(x) for x in parts]


def _reading_pairs(items):
    from codesign.records.readings import Readings
    kw = {}
    for item in items or []:
        if "=" not in item:
            raise CodesignError(f"--set: expected NAME=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        try:
            v = float(v)
        except ValueError:
            pass
        kw[k] = v
    return Readings().replace(**kw)


def add_design_options(p):
    p.add_argument("--arm", default=None, help="arm data file or packaged name (default: ur5e)")
    p.add_argument("--tech", default="hd", help="technology of every joint, or six comma-separated names")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--ratio", type=_ranged("ratio"), help="one gearing ratio for all joints (-)")
    g.add_argument("--ratios", type=_ratios, help="six comma-separated gearing ratios (-)")
    p.add_argument("--reach", type=_ranged("reach"), help="reach (m); lengths scale from the arm's own reach")
    p.add_argument("--wrist-at-elbow", action="store_true", help="delocalise the wrist actuators to the elbow")
    p.add_argument("--set", action="append", metavar="READING=VALUE",
                   help="override a model reading (see docs/model.md), e.g. collision_model=paper_eq1")


def add_sample_options(p):
    from codesign.metric.sampling import DEFAULT_N_RAW, DEFAULT_SEED, MAX_N_RAW
    p.add_argument("--samples", type=_int_in(1, MAX_N_RAW), default=DEFAULT_N_RAW,
                   help=f"Latin-hypercube size before the |det J| filter (default {DEFAULT_N_RAW})")
    p.add_argument("--seed", type=_int_in(0, 2**32 - 1), default=DEFAULT_SEED, help="sampling seed")


def _techs(text):
    from codesign.records.catalogue import default_catalogue
    cat = default_catalogue()
    parts = [cat.technology(t.strip()).name for t in text.split(",")]     # canonical spelling (HD -> hd)
    return parts[0] if len(parts) == 1 else tuple(parts)


def cmd_evaluate(args):
    from codesign.metric.sampling import SampleSpec
    from codesign.metric.workspace import evaluate
    readings = _reading_pairs(args.set)
    ratios = args.ratios
    if ratios is not None and len(ratios) != 6:
        raise CodesignError(f"--ratios: expected 6 comma-separated ratios, got {len(ratios)}")
    res = evaluate(_techs(args.tech), ratio=args.ratio, ratios=ratios, reach=args.reach,
                   wrist_at_elbow=args.wrist_at_elbow, region=args.region,
                   spec=SampleSpec(n_raw=args.samples, seed=args.seed), readings=readings, arm=args.arm)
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
    print(f"  R_100:1,HD             {100 * res['R_100_HD']:.2f} %  (reference M_gm {res['M_gm_reference_kg']:.4f} kg)")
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


def _codegen_file(name: str) -> bool:
    """Is `name` a file `codesign codegen` writes (so a rerun may replace the folder)?"""
    return name in ("manifest.json", "model.json", "codesign_driver.h") or name.startswith(
        ("codesign_model", "libcodesign_model"))


def cmd_codegen(args):
    from pathlib import Path
    from codesign.codegen.export import export
    from codesign.infra.transaction import check_writable, output_transaction
    from codesign.model.arm_model import ArmModel
    check_writable(args.out, owned=_codegen_file)        # before any work
    readings = _reading_pairs(args.set)
    model = ArmModel(args.arm, _techs(args.tech), readings, args.wrist_at_elbow)
    if args.ratios is not None and len(args.ratios) != model.n:
        raise CodesignError(f"--ratios: expected {model.n} comma-separated ratios, got {len(args.ratios)}")
    design = model.layout.pack(ratio=args.ratio, ratios=args.ratios, reach=args.reach)
    with output_transaction(args.out, owned=_codegen_file) as stage:
        lib = export(model, model.catalogue.region(args.region), stage, design)
    lib = Path(args.out) / lib.name
    print(f"wrote C source, header and {lib} (see {args.out}/model.json)")
    return 0


def cmd_solve(args):
    from pathlib import Path
    from codesign.problem.loader import load_problem
    from codesign.solve import solve
    problem = load_problem(args.problem)
    if args.samples is not None or args.seed is not None:
        import dataclasses
        spec = problem.sample
        spec = dataclasses.replace(spec, **{k: v for k, v in (("n_raw", args.samples), ("seed", args.seed))
                                            if v is not None})
        problem = dataclasses.replace(problem, sample=spec)
    if args.multistart is not None:
        import dataclasses
        problem = dataclasses.replace(problem, solver=dataclasses.replace(problem.solver, multistart=args.multistart))
    out = Path(args.out) if args.out else Path("results") / problem.name
    from codesign.infra.transaction import check_writable
    from codesign.solve.outputs import OUTPUT_FILES
    check_writable(out, owned=OUTPUT_FILES)     # before any work; a folder of other files is not replaced
    if not args.out:
        print(f"writing results to {out}/")
    res = solve(problem, out, progress=(lambda *a: None) if args.quiet else print)
    if res.success:
        m = res.metrics
        print(f"{res.status}: {res.objective_kind} = {res.fun:.6g} {res.objective_unit} "
              f"({res.solver['n_converged']}/{res.solver['multistart']} starts converged)")
        for k, v in res.design.items():
            print(f"  {k:<16s} {v if not isinstance(v, list) else ', '.join(format(a, '.5g') for a in v)}")
        print(f"  M_gm {m['M_gm_kg']:.4f} kg, R_100:1,HD {100 * m['R_100_HD']:.2f} %, safe speed "
              f"{m['safe_speed_m_s']:.4f} m/s ({m['region']}), reachable in {100 * m['reachable_fraction']:.1f} % "
              f"of poses, median achievable {m['median_achievable_safe_speed_m_s']:.4f} m/s")
        print(f"  wrote {out}/result.json, design.csv, starts.csv, solve.log, distribution.png")
        return 0
    print(f"NOT CONVERGED: {res.status} ({res.message}; see {out}/result.json and solve.log)",
          file=sys.stderr)
    return EXIT_NOT_CONVERGED


def _floats(text, option):
    try:
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise CodesignError(f"{option}: expected comma-separated numbers, got {text!r}") from None


def cmd_sweep(args):
    from codesign.metric.sampling import SampleSpec
    from codesign.study.sweep import grid, run_sweep
    spec = SampleSpec(n_raw=args.samples, seed=args.seed)
    readings = []
    for group in args.readings or ["default"]:
        pairs = [] if group == "default" else group.split(";")
        if any("=" not in kv for kv in pairs):
            raise CodesignError(f"--readings: expected 'name=value;name=value' or 'default', got {group!r}")
        readings.append(dict(kv.split("=", 1) for kv in pairs))
    for rd in readings:
        for k, v in list(rd.items()):
            try:
                rd[k] = float(v)
            except ValueError:
                pass
        _reading_pairs([f"{k}={v}" for k, v in rd.items()])      # validate before any work
    wrists = None
    if args.wrist is not None:
        wrists = [None if w.strip() == "none" else _floats(w, "--wrist")[0] for w in args.wrist.split(",")]
    from codesign.model import ranges
    from codesign.records.catalogue import default_catalogue
    ratios = [ranges.check("ratio", r, "--ratios") for r in _floats(args.ratios, "--ratios")]
    reaches = [None] if args.reach is None else [ranges.check("reach", r, "--reach") for r in _floats(args.reach, "--reach")]
    for w in wrists or []:
        if w is not None and not 0.0 <= w <= 1.0:
            raise CodesignError(f"--wrist: expected positions in [0, 1] or 'none', got {w!r}")
    cat = default_catalogue()
    techs = [cat.technology(t.strip()).name for t in args.tech.split(",")]          # canonical spelling
    regions = [cat.region(r.strip()).name for r in args.region.split(",")]
    pts = grid(techs, ratios, reaches, wrists or [None], regions, readings, args.arm or "ur5e", spec)
    df = run_sweep(pts, args.out, scheduler=args.scheduler, workers=args.workers, progress=not args.quiet)
    print(f"{len(df)} points; table written to {args.out}/sweep.csv")
    return 0


def cmd_report(args):
    from codesign.study.report.legacy import build_report
    from codesign.metric.sampling import DEFAULT_N_RAW, DEFAULT_SEED, SampleSpec
    cmd = f"codesign report --out {args.out}"
    cmd += f" --samples {args.samples}" if args.samples != DEFAULT_N_RAW else ""
    cmd += f" --seed {args.seed}" if args.seed != DEFAULT_SEED else ""
    cmd += f" --docs {args.docs}" if args.docs else ""
    build_report(args.out, SampleSpec(n_raw=args.samples, seed=args.seed), docs_page=args.docs,
                 scheduler=args.scheduler, workers=args.workers, progress=not args.quiet, command=cmd)
    return 0


def build_parser():
    ap = argparse.ArgumentParser(prog="codesign", description=__doc__)
    ap.add_argument("--version", action="version", version=f"codesign {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    a = sub.add_parser("actuator", help="mass and output inertia of one actuator")
    a.add_argument("tech", help="technology name (see codesign/data/actuators.toml)")
    a.add_argument("--ratio", type=_ranged("ratio"), required=True, help="gearing ratio i (-)")
    a.add_argument("--torque", type=_ranged("torque"), required=True, help="indicated torque T_a,ind (N m)")
    a.add_argument("--json", action="store_true", help="print a JSON object")
    a.set_defaults(func=cmd_actuator)
    from codesign.metric.workspace import DEFAULT_REGION
    e = sub.add_parser("evaluate", help="workspace metrics of one fixed design")
    add_design_options(e)
    e.add_argument("--region", default=DEFAULT_REGION, help=f"ISO/TS 15066 body region (default {DEFAULT_REGION})")
    add_sample_options(e)
    e.add_argument("--json", action="store_true", help="print a JSON object")
    e.set_defaults(func=cmd_evaluate)
    c = sub.add_parser("codegen", help="generate and compile C evaluators of the model")
    add_design_options(c)
    c.add_argument("--region", default=DEFAULT_REGION, help="ISO/TS 15066 body region of v_safe")
    c.add_argument("--out", required=True, help="output directory")
    c.set_defaults(func=cmd_codegen)
    s = sub.add_parser("solve", help="solve a declared design problem (TOML) with IPOPT")
    s.add_argument("problem", help="problem file, e.g. problems/default.toml")
    s.add_argument("--out", help="output directory (default results/<problem name>)")
    from codesign.metric.sampling import MAX_N_RAW
    s.add_argument("--samples", type=_int_in(1, MAX_N_RAW), help="override the problem's Latin-hypercube size")
    s.add_argument("--seed", type=_int_in(0, 2**32 - 1), help="override the problem's sampling seed")
    s.add_argument("--multistart", type=_int_in(1, 10_000), help="override the number of starts")
    s.add_argument("--quiet", action="store_true", help="no progress lines")
    s.set_defaults(func=cmd_solve)
    w = sub.add_parser("sweep", help="evaluate a design grid (checkpointed, resumable; local pool or Dask)")
    w.add_argument("--tech", default="hd,gen1,gen2,gen3", help="comma-separated technologies")
    w.add_argument("--ratios", required=True, help="comma-separated global gearing ratios (-)")
    w.add_argument("--reach", help="comma-separated reaches (m); default the arm's own")
    w.add_argument("--wrist", help="comma-separated wrist positions in [0, 1] (delocalised) or 'none' (actuators at their joints)")
    w.add_argument("--region", default="hands_and_fingers", help="comma-separated ISO/TS 15066 body regions")
    w.add_argument("--readings", action="append", help="one reading set per option, 'name=value;name=value' or 'default'")
    w.add_argument("--arm", default=None, help="arm data file or packaged name")
    add_sample_options(w)
    w.add_argument("--out", required=True, help="sweep directory (checkpoints, sweep.csv); rerun to resume")
    w.add_argument("--scheduler", help="Dask scheduler address (default: local process pool)")
    w.add_argument("--workers", type=_int_in(1, 1024), help="local worker processes (default: CPU count)")
    w.add_argument("--quiet", action="store_true")
    w.set_defaults(func=cmd_sweep)
    r = sub.add_parser("report", help="regenerate every analysis: figures, tables and the results page")
    r.add_argument("--out", required=True, help="output directory (figures/, tables/, sweeps/, results.md); rerun resumes")
    add_sample_options(r)
    r.add_argument("--docs", help="also write the page here (e.g. docs/results.md), PNGs to its figures/ folder")
    r.add_argument("--scheduler", help="Dask scheduler address (default: local process pool)")
    r.add_argument("--workers", type=_int_in(1, 1024), help="local worker processes (default: CPU count)")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    r.set_defaults(func=cmd_report)
    return ap


def _add_debug(ap):
    ap.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                    help="show the Python traceback of an error (also CODESIGN_DEBUG=1)")
    for action in ap._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sp in action.choices.values():
                sp.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                                help="show the Python traceback of an error (also CODESIGN_DEBUG=1)")


def _os_error(exc: OSError) -> tuple[str, int]:
    where = f"{exc.filename}: " if exc.filename else ""
    what = exc.strerror or str(exc)
    code = EXIT_SYSTEM if exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.ENOMEM, errno.EIO) else EXIT_INPUT
    if exc.errno == errno.ENOSPC:
        what += " (the disk is full: free space or choose another --out or CODESIGN_CACHE)"
    return f"{where}{what}", code


def main(argv=None):
    from codesign.infra import interrupt
    with interrupt.handling():
        try:
            ap = build_parser()         # imports the model: a signal during it is handled too
            _add_debug(ap)
        except KeyboardInterrupt as exc:
            print(f"codesign: {exc or 'interrupted by SIGINT'}", file=sys.stderr)
            return exc.exit_code if isinstance(exc, interrupt.Interrupted) else EXIT_SIGINT
        args = ap.parse_args(argv)
        debug = getattr(args, "debug", False) or os.environ.get("CODESIGN_DEBUG", "") not in ("", "0")
        try:
            return args.func(args)
        except KeyboardInterrupt as exc:
            code = exc.exit_code if isinstance(exc, interrupt.Interrupted) else EXIT_SIGINT
            print(f"codesign: {exc or 'interrupted by SIGINT'}; nothing was written that claims a result "
                  f"(earlier results are as they were)", file=sys.stderr)
            if debug:
                raise
            return code
        except CodesignError as exc:
            if debug:
                raise
            print(f"codesign: error: {exc}", file=sys.stderr)
            return EXIT_INPUT
        except MemoryError:
            if debug:
                raise
            print("codesign: error: out of memory (use a smaller --samples or fewer --workers)", file=sys.stderr)
            return EXIT_SYSTEM
        except OSError as exc:
            if debug:
                raise
            msg, code = _os_error(exc)
            print(f"codesign: error: {msg}", file=sys.stderr)
            return code
        except Exception as exc:
            if debug:
                raise
            print(f"codesign: internal error: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''} "
                  f"(a bug: rerun with --debug or CODESIGN_DEBUG=1 and report the traceback)", file=sys.stderr)
            return EXIT_BUG


if __name__ == "__main__":
    sys.exit(main())
