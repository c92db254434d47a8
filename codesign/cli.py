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


def _catalogue(args):
    """The packaged catalogue with the --catalogue files merged over it (in order)."""
    from codesign.records.catalogue import load_catalogue
    return load_catalogue(*(getattr(args, "catalogue", None) or ()))


def add_catalogue_option(p):
    p.add_argument("--catalogue", action="append", metavar="FILE",
                   help="a TOML file of technologies/motors/regions merged over the packaged ones "
                        "(repeatable; later files win; see docs/data-files.md)")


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
    from codesign.records.readings import Readings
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


def _unit_interval(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}") from None
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}")
    return v


def _ratios(text):
    parts = text.split(",")
    return [_ranged("ratio")(x) for x in parts]


def _reading_pairs(items):
    """--set NAME=VALUE pairs as Readings (the defaults with those replaced)."""
    from codesign.records.readings import Readings
    return Readings().replace(**_reading_dict(items))


def _reading_dict(items):
    """--set NAME=VALUE pairs as a dict (numbers where they parse)."""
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
    return kw


def _readings_of(args):
    """Readings of a command: defaults, then --preset, then --readings-file, then --set."""
    from codesign.records.readings_file import resolve
    return resolve(getattr(args, "preset", None), getattr(args, "readings_file", None), _reading_dict(args.set))


def add_readings_file_options(p):
    p.add_argument("--preset", help="packaged readings preset, e.g. 'paper' (docs/calibration.md)")
    p.add_argument("--readings-file", help="readings file (TOML [readings] table, e.g. written by codesign calibrate)")


def add_design_options(p):
    p.add_argument("--arm", default=None, help="arm data file or packaged name (default: ur5e), a URDF "
                   "(with --placement) or a URDF placement file")
    add_placement_option(p)
    p.add_argument("--tech", default="hd", help="technology of every joint, or one comma-separated name per joint")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--ratio", type=_ranged("ratio"), help="one gearing ratio for all joints (-)")
    g.add_argument("--ratios", type=_ratios, help="one comma-separated gearing ratio per joint (-)")
    p.add_argument("--reach", type=_ranged("reach"), help="reach (m); lengths scale from the arm's own reach")
    w = p.add_mutually_exclusive_group()
    w.add_argument("--wrist-position", type=_unit_interval, metavar="X",
                   help="wrist delocalisation: move the wrist actuators towards the elbow, 0 = at the wrist, "
                        "1 = at the elbow")
    w.add_argument("--wrist-at-elbow", action="store_const", const=1.0, dest="wrist_position",
                   help="the same as --wrist-position 1")
    p.add_argument("--set", action="append", metavar="READING=VALUE",
                   help="override a model reading (see docs/model.md), e.g. collision_model=paper_eq1")
    add_catalogue_option(p)
    add_readings_file_options(p)


def add_placement_option(p):
    p.add_argument("--placement", help="placement file of a URDF arm given by --arm robot.urdf (docs/data-files.md)")


def _urdf_arm(args):
    """--arm robot.urdf --placement p.toml -> the one arm identifier the package passes around."""
    if getattr(args, "placement", None):
        from codesign.records.urdf import arm_id
        if not args.arm:
            raise CodesignError("--placement: give the URDF with --arm robot.urdf")
        args.arm = arm_id(args.arm, args.placement)
    return args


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
    readings = _readings_of(args)
    if args.ratios is not None:
        from codesign.records.arm import load_arm
        n = load_arm(args.arm).n
        if len(args.ratios) != n:
            raise CodesignError(f"--ratios: expected {n} comma-separated ratios (one per joint), got {len(args.ratios)}")
    res = evaluate(_techs(args.tech), ratio=args.ratio, ratios=args.ratios, reach=args.reach,
                   wrist_position=args.wrist_position, region=args.region,
                   spec=SampleSpec(n_raw=args.samples, seed=args.seed), readings=readings, arm=args.arm,
                   catalogue=_catalogue(args))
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
    readings = _readings_of(args)
    model = ArmModel(args.arm, _techs(args.tech), readings, args.wrist_position is not None,
                     catalogue=_catalogue(args))
    if args.ratios is not None and len(args.ratios) != model.n:
        raise CodesignError(f"--ratios: expected {model.n} comma-separated ratios, got {len(args.ratios)}")
    design = model.layout.pack(ratio=args.ratio, ratios=args.ratios, reach=args.reach,
                               wrist_position=args.wrist_position)
    with output_transaction(args.out, owned=_codegen_file) as stage:
        lib = export(model, model.catalogue.region(args.region), stage, design)
    lib = Path(args.out) / lib.name
    print(f"wrote C source, header and {lib} (see {args.out}/model.json)")
    return 0


def cmd_solve(args):
    from pathlib import Path
    from codesign.problem.loader import load_problem
    from codesign.solve import solve
    problem = load_problem(args.problem, extra_catalogues=args.catalogue or ())
    if args.samples is not None or args.seed is not None:
        import dataclasses
        spec = problem.sample
        spec = dataclasses.replace(spec, **{k: v for k, v in (("n_raw", args.samples), ("seed", args.seed))
                                            if v is not None})
        problem = dataclasses.replace(problem, sample=spec)
    if args.multistart is not None:
        import dataclasses
        problem = dataclasses.replace(problem, solver=dataclasses.replace(problem.solver, multistart=args.multistart))
    if args.preset or args.readings_file:
        import dataclasses
        from codesign.records.readings_file import base_overrides
        problem = dataclasses.replace(problem, readings=problem.readings.replace(
            **base_overrides(args.preset, args.readings_file)))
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
        print(f"  M_gm {m['M_gm_kg']:.4f} kg, R_100:1,HD {m['R_100_HD']:.4f} x, safe speed "
              f"{m['safe_speed_m_s']:.4f} m/s ({m['region']}), reachable in {100 * m['reachable_fraction']:.1f} % "
              f"of poses, median achievable {m['median_achievable_safe_speed_m_s']:.4f} m/s")
        _print_explanation(res)
        print(f"  wrote {out}/result.json, design.csv, starts.csv, solve.log, distribution.png")
        return 0
    print(f"NOT CONVERGED: {res.status} ({res.message}; see {out}/result.json and solve.log)",
          file=sys.stderr)
    return EXIT_NOT_CONVERGED


def cmd_pareto(args):
    import dataclasses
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
    return 0 if all(r["status"] == "converged" for r in rows) else 3


def _print_explanation(res):
    """Masses, active bounds and constraints with their prices, and warnings (codesign.solve.explain)."""
    e = res.explanation
    if e:
        base = f", {e['actuator_mass_on_base_kg']:.3g} kg of it on the base" if e["actuators_on_base"] else ""
        print(f"  arm mass {e['total_arm_mass_kg']:.3f} kg (structure {e['structure_mass_kg']:.3f} kg, actuators "
              f"{e['actuator_mass_kg']:.3f} kg{base})")
        for b in e["variables_on_bounds"]:
            print(f"  on {b['bound']} bound: {b['variable']} = {b['value']:.4g} {b['unit']}  "
                  f"(price {b['price_per_unit']:+.3g} {b['price_unit']})")
        for c in e["active_constraints"]:
            print(f"  active: {c['constraint']}  (price {c['price_per_unit']:+.3g} {c['price_unit']})")
    for w in res.warnings:
        print(f"  WARNING: {w}")


def _floats(text, option):
    try:
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise CodesignError(f"{option}: expected comma-separated numbers, got {text!r}") from None


def cmd_sweep(args):
    from pathlib import Path
    from codesign.metric.sampling import SampleSpec
    from codesign.study.sweep import grid, run_sweep
    spec = SampleSpec(n_raw=args.samples, seed=args.seed)
    readings = []
    for group in args.readings or ["default"]:
        pairs = [] if group == "default" else group.split(";")
        if any("=" not in kv for kv in pairs):
            raise CodesignError(f"--readings: expected 'name=value;name=value' or 'default', got {group!r}")
        readings.append(dict(kv.split("=", 1) for kv in pairs))
    from codesign.records.readings_file import base_overrides
    base = {k: (tuple(v) if isinstance(v, list) else v)
            for k, v in base_overrides(args.preset, args.readings_file).items()}
    for i, rd in enumerate(readings):
        for k, v in list(rd.items()):
            try:
                rd[k] = float(v)
            except ValueError:
                pass
        _reading_pairs([f"{k}={v}" for k, v in rd.items()])      # validate before any work
        readings[i] = {**base, **rd}
    wrists = None
    if args.wrist_position is not None:
        wrists = [None if w.strip() == "none" else _floats(w, "--wrist-position")[0]
                  for w in args.wrist_position.split(",")]
    from codesign.model import ranges
    ratios = [ranges.check("ratio", r, "--ratios") for r in _floats(args.ratios, "--ratios")]
    reaches = [None] if args.reach is None else [ranges.check("reach", r, "--reach") for r in _floats(args.reach, "--reach")]
    for w in wrists or []:
        if w is not None and not 0.0 <= w <= 1.0:
            raise CodesignError(f"--wrist-position: expected positions in [0, 1] or 'none', got {w!r}")
    cat = _catalogue(args)                  # read once, before any work (notes replacements)
    techs = [cat.technology(t.strip()).name for t in args.tech.split(",")]          # canonical spelling
    regions = [cat.region(r.strip()).name for r in args.region.split(",")]
    pts = grid(techs, ratios, reaches, wrists or [None], regions, readings, args.arm or "ur5e", spec,
               catalogue=tuple(str(Path(c).resolve()) for c in args.catalogue or ()))
    df = run_sweep(pts, args.out, scheduler=args.scheduler, workers=args.workers, progress=not args.quiet)
    print(f"{len(df)} points; table written to {args.out}/sweep.csv")
    return 0


def cmd_fit_actuator(args):
    from codesign.infra.atomic import atomic_write
    from codesign.study.fit_actuator import fit, load_fit_file, technology_toml
    cat = _catalogue(args)
    spec = load_fit_file(args.file, cat)
    res = fit(spec, cat.laws)
    snippet = technology_toml(res["technology"], f"fitted by codesign fit-actuator from {args.file}")
    if args.out:
        from pathlib import Path
        atomic_write(Path(args.out), snippet)
    if args.json:
        out = {k: v for k, v in res.items() if k != "technology"}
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


def cmd_arms(args):
    from codesign.records.arm import load_arm
    from codesign.records.fields import package_data_path
    arms = [load_arm(p.stem) for p in sorted(package_data_path("arms").glob("*.toml"))]
    rows = [{"name": _stem(a.path), "label": a.name, "reach_m": a.reach, "dof": a.n,
             "published_tensors": all(l.inertia is not None for l in a.links), "source": a.source} for a in arms]
    if args.json:
        print(_strict_json(rows))
        return 0
    print(f"{'arm':<8s} {'reach':>7s} {'DOF':>4s} {'tensors':>8s}  source")
    for r in rows:
        print(f"{r['name']:<8s} {r['reach_m']:>6.3g}m {r['dof']:>4d} {'yes' if r['published_tensors'] else 'no':>8s}  {r['source']}")
    return 0


def _stem(path):
    from pathlib import Path
    return Path(path).stem


def cmd_report(args):
    from codesign.study.report import build_report
    from codesign.metric.sampling import DEFAULT_N_RAW, DEFAULT_SEED, SampleSpec
    cmd = f"codesign report --out {args.out}"
    cmd += f" --samples {args.samples}" if args.samples != DEFAULT_N_RAW else ""
    cmd += f" --seed {args.seed}" if args.seed != DEFAULT_SEED else ""
    cmd += f" --docs {args.docs}" if args.docs else ""
    cmd += f" --preset {args.preset}" if args.preset else ""
    cmd += f" --readings-file {args.readings_file}" if args.readings_file else ""
    cmd += f" --fidelity {args.fidelity}" if args.fidelity else ""
    from codesign.records.readings_file import base_overrides
    readings = base_overrides(args.preset, args.readings_file)
    spec = SampleSpec(n_raw=args.samples, seed=args.seed)
    tables = build_report(args.out, spec, docs_page=args.docs, scheduler=args.scheduler, workers=args.workers,
                          progress=not args.quiet, command=cmd, readings=readings)
    if args.fidelity:
        _report_fidelity(args, spec, cmd, readings, tables)
    return 0


def _report_fidelity(args, spec, cmd, readings, tables):
    """--fidelity FILE: the same report under the paper preset (OUT/preset_paper/), then the
    side-by-side page (codesign.study.report.fidelity)."""
    from pathlib import Path
    from codesign.errors import InputError
    from codesign.records.readings_file import base_overrides
    from codesign.study.report import build_report
    from codesign.study.report.fidelity import write_fidelity
    if readings:
        raise InputError("--fidelity compares the default model with the paper preset: give it without "
                         "--preset/--readings-file")
    preset = base_overrides("paper")
    out2 = Path(args.out) / "preset_paper"
    t2 = build_report(out2, spec, scheduler=args.scheduler, workers=args.workers, progress=not args.quiet,
                      command=cmd + "   (second run: --preset paper, into OUT/preset_paper)", readings=preset)
    write_fidelity(args.fidelity, tables, t2, preset, cmd, Path(args.out) / "fidelity.md")
    if not args.quiet:
        print(f"wrote {args.fidelity}")


def build_parser():
    ap = argparse.ArgumentParser(prog="codesign", description=__doc__)
    ap.add_argument("--version", action="version", version=f"codesign {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    a = sub.add_parser("actuator", help="mass and output inertia of one actuator")
    a.add_argument("tech", help="technology name (see codesign/data/actuators.toml)")
    a.add_argument("--ratio", type=_ranged("ratio"), required=True, help="gearing ratio i (-)")
    a.add_argument("--torque", type=_ranged("torque"), required=True, help="indicated torque T_a,ind (N m)")
    a.add_argument("--json", action="store_true", help="print a JSON object")
    add_catalogue_option(a)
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
    add_catalogue_option(s)
    add_readings_file_options(s)
    s.set_defaults(func=cmd_solve)
    pa = sub.add_parser("pareto", help="objective against one [task] requirement, warm-started along the front")
    pa.add_argument("problem", help="problem file with a [task] section, e.g. problems/ur5e_task_gen2.toml")
    pa.add_argument("--quantity", default="payload_kg",
                    help="task requirement swept: payload_kg, acceleration_m_s2, speed_m_s or reach_m")
    pa.add_argument("--values", required=True, help="comma-separated values of the requirement (SI)")
    pa.add_argument("--out", required=True, help="front directory (point_KK/, pareto.csv/json/png); rerun resumes")
    pa.add_argument("--samples", type=int, help="override the problem's Latin-hypercube size")
    pa.add_argument("--quiet", action="store_true", help="no progress lines")
    pa.set_defaults(func=cmd_pareto)
    w = sub.add_parser("sweep", help="evaluate a design grid (checkpointed, resumable; local pool or Dask)")
    w.add_argument("--tech", default="hd,gen1,gen2,gen3", help="comma-separated technologies")
    w.add_argument("--ratios", required=True, help="comma-separated global gearing ratios (-)")
    w.add_argument("--reach", help="comma-separated reaches (m); default the arm's own")
    w.add_argument("--wrist-position", "--wrist", dest="wrist_position",
                   help="comma-separated wrist delocalisations in [0, 1] (0 = at the wrist, 1 = at the elbow) "
                        "or 'none' (no delocalisation: actuators at their joints)")
    w.add_argument("--region", default=DEFAULT_REGION, help="comma-separated ISO/TS 15066 body regions")
    w.add_argument("--readings", action="append", help="one reading set per option, 'name=value;name=value' or 'default'")
    w.add_argument("--arm", default=None, help="arm data file or packaged name")
    add_placement_option(w)
    add_catalogue_option(w)
    add_readings_file_options(w)
    add_sample_options(w)
    w.add_argument("--out", required=True, help="sweep directory (checkpoints, sweep.csv); rerun to resume")
    w.add_argument("--scheduler", help="Dask scheduler address (default: local process pool)")
    w.add_argument("--workers", type=_int_in(1, 1024), help="local worker processes (default: CPU count)")
    w.add_argument("--quiet", action="store_true")
    w.set_defaults(func=cmd_sweep)
    fa = sub.add_parser("fit-actuator", help="fit scaling-law parameters of a technology to datasheet points")
    fa.add_argument("file", help="fit file: [actuator] name, base, fit and [[points]] (see docs/data-files.md)")
    fa.add_argument("--out", help="write the fitted [technologies.NAME] table here (a user catalogue file)")
    fa.add_argument("--json", action="store_true", help="print a JSON object")
    add_catalogue_option(fa)
    fa.set_defaults(func=cmd_fit_actuator)
    up = sub.add_parser("urdf-placement", help="print a placement-file skeleton for a URDF arm (docs/data-files.md)")
    up.add_argument("urdf", help="the URDF file")
    up.add_argument("--base-link", required=True, help="URDF link of the fixed base")
    up.add_argument("--tool-link", required=True, help="URDF link of the tool point (the flange)")
    up.set_defaults(func=cmd_urdf_placement)
    ar = sub.add_parser("arms", help="list the packaged arms: reach, degrees of freedom, source")
    ar.add_argument("--json", action="store_true", help="print a JSON list")
    ar.set_defaults(func=cmd_arms)
    r = sub.add_parser("report", help="regenerate every analysis: figures, tables and the results page")
    r.add_argument("--out", required=True, help="output directory (figures/, tables/, sweeps/, results.md); rerun resumes")
    add_sample_options(r)
    r.add_argument("--docs", help="also write the page here (e.g. docs/results.md), PNGs to its figures/ folder")
    r.add_argument("--scheduler", help="Dask scheduler address (default: local process pool)")
    r.add_argument("--workers", type=_int_in(1, 1024), help="local worker processes (default: CPU count)")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    add_readings_file_options(r)
    r.add_argument("--fidelity", help="also run the report under the paper preset (into OUT/preset_paper) and "
                   "write the default-vs-preset comparison page here (e.g. docs/fidelity.md)")
    r.set_defaults(func=cmd_report)
    k = sub.add_parser("calibrate", help="fit free readings to published targets (weighted least squares, IPOPT)")
    k.add_argument("problem", help="calibration-problem file, e.g. problems/calibrate_paper_table4.toml")
    k.add_argument("--out", required=True, help="output directory (result.json, targets.csv, parameters.csv, readings.toml)")
    k.add_argument("--free", help="comma-separated subset of the declared parameters to fit")
    k.add_argument("--set", action="append", metavar="READING=VALUE", help="fix a reading, e.g. reflected_mass=orientation_held")
    k.add_argument("--samples", type=int, help="override the problem's Latin-hypercube size")
    k.add_argument("--seed", type=int, help="override the problem's sampling seed")
    k.add_argument("--multistart", type=int, help="override the number of starts")
    k.add_argument("--quiet", action="store_true", help="no progress lines")
    k.set_defaults(func=cmd_calibrate)
    return ap


def cmd_calibrate(args):
    import dataclasses
    from codesign.calibrate.fit import fit
    from codesign.calibrate.problem import load_calibration_problem
    from codesign.calibrate.writer import write
    prob = load_calibration_problem(args.problem)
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
        return 3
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


def cmd_urdf_placement(args):
    from codesign.records.urdf import placement_skeleton
    print(placement_skeleton(args.urdf, args.base_link, args.tool_link), end="")
    return 0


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
            _urdf_arm(args)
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
