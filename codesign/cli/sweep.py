"""`codesign sweep`: evaluate a design grid (checkpointed, resumable; local pool or Dask)."""
from __future__ import annotations

from pathlib import Path

from codesign.cli.options import (_catalogue, _floats, _int_in, _reading_pairs, add_catalogue_option, add_placement_option,
                                  add_readings_file_options, add_sample_options)
from codesign.errors import CodesignError
from codesign.metric.sampling import SampleSpec
from codesign.metric.workspace import DEFAULT_REGION


def add_parser(sub):
    p = sub.add_parser("sweep", help="evaluate a design grid (checkpointed, resumable; local pool or Dask)")
    p.add_argument("--tech", default="hd,gen1,gen2,gen3", help="comma-separated technologies")
    p.add_argument("--ratios", required=True, help="comma-separated global gearing ratios (-)")
    p.add_argument("--reach", help="comma-separated reaches (m); default the arm's own")
    p.add_argument("--wrist-position", "--wrist", dest="wrist_position",
                   help="comma-separated wrist delocalisations in [0, 1] (0 = at the wrist, 1 = at the elbow) "
                        "or 'none' (no delocalisation: actuators at their joints)")
    p.add_argument("--region", default=DEFAULT_REGION, help="comma-separated ISO/TS 15066 body regions")
    p.add_argument("--readings", action="append", help="one reading set per option, 'name=value;name=value' or 'default'")
    p.add_argument("--arm", default=None, help="arm data file or packaged name")
    add_placement_option(p)
    add_catalogue_option(p)
    add_readings_file_options(p)
    add_sample_options(p)
    p.add_argument("--out", required=True, help="sweep directory (checkpoints, sweep.csv); rerun to resume")
    p.add_argument("--scheduler", help="Dask scheduler address (default: local process pool)")
    p.add_argument("--workers", type=_int_in(1, 1024), help="local worker processes (default: CPU count)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=run)


def run(args):
    # lazy: numpy/pandas, not for --help
    from codesign.study.sweep import GridShared, check_out, grid, run_sweep
    check_out(args.out)                     # before any work: a file, an unwritable place or foreign files
    spec = SampleSpec(n_raw=args.samples, seed=args.seed)
    readings = []
    for group in args.readings or ["default"]:
        pairs = [] if group == "default" else group.split(";")
        if any("=" not in kv for kv in pairs):
            raise CodesignError(f"--readings: expected 'name=value;name=value' or 'default', got {group!r}")
        readings.append(dict(kv.split("=", 1) for kv in pairs))
    # lazy: not loaded by --help (+1 module)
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
    # lazy: not loaded by --help (+2 modules)
    from codesign.records.quantities import check
    ratios = [check("ratio", r, "--ratios") for r in _floats(args.ratios, "--ratios")]
    reaches = [None] if args.reach is None else [check("reach", r, "--reach") for r in _floats(args.reach, "--reach")]
    for w in wrists or []:
        if w is not None and not 0.0 <= w <= 1.0:
            raise CodesignError(f"--wrist-position: expected positions in [0, 1] or 'none', got {w!r}")
    cat = _catalogue(args)                  # read once, before any work (notes replacements)
    techs = [cat.technology(t.strip()).name for t in args.tech.split(",")]          # canonical spelling
    regions = [cat.region(r.strip()).name for r in args.region.split(",")]
    shared = GridShared(args.arm or "ur5e", spec, tuple(str(Path(c).resolve()) for c in args.catalogue or ()))
    pts = grid(techs, ratios, reaches=reaches, wrist_positions=wrists or [None], regions=regions, readings=readings,
               shared=shared)
    df = run_sweep(pts, args.out, scheduler=args.scheduler, workers=args.workers, progress=not args.quiet)
    print(f"{len(df)} points; table written to {args.out}/sweep.csv")
    return 0
