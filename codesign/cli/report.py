"""`codesign report`: regenerate every analysis (figures, tables, the results page); with --fidelity,
also the comparison with the paper preset."""
from __future__ import annotations

from pathlib import Path

from codesign.cli.options import _int_in, add_readings_file_options, add_sample_options
from codesign.errors import InputError
from codesign.metric.sampling import DEFAULT_N_RAW, DEFAULT_SEED, SampleSpec


def add_parser(sub):
    p = sub.add_parser("report", help="regenerate every analysis: figures, tables and the results page")
    p.add_argument("--out", required=True, help="output directory (figures/, tables/, sweeps/, results.md); rerun resumes")
    add_sample_options(p)
    p.add_argument("--docs", help="also write the page here (e.g. docs/results.md), PNGs to its figures/ folder")
    p.add_argument("--scheduler", help="Dask scheduler address (default: local process pool)")
    p.add_argument("--workers", type=_int_in(1, 1024), help="local worker processes (default: CPU count)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    add_readings_file_options(p)
    which = p.add_mutually_exclusive_group()
    which.add_argument("--paper-only", action="store_true",
                       help="only the paper's analyses (sections 1 to 9 and the timing; no task problems, payload "
                            "front or safe cycle time)")
    which.add_argument("--no-cycle", action="store_true",
                       help="sections 1 to 10 (the paper's analyses and the task problems with their payload front): "
                            "no safe cycle time (section 11, most of the report's IPOPT work)")
    p.add_argument("--fidelity", help="also run the paper's analyses (sections 1 to 9) under the paper preset "
                   "(into OUT/preset_paper) and write the default-vs-preset comparison page here (e.g. docs/fidelity.md)")
    p.set_defaults(func=run)


def run(args):
    # lazy: not loaded by --help (+14 modules)
    from codesign.infra.transaction import check_writable, check_writable_file
    check_writable(args.out)                   # before any work: nothing is sampled, compiled or solved
    for option, target in (("--docs", args.docs), ("--fidelity", args.fidelity)):
        if target:
            check_writable_file(target, option=option)
    # lazy: numpy/casadi/pandas, not for --help
    from codesign.study.report import ReportGrid, ReportRun, build_report
    cmd = f"codesign report --out {args.out}"
    cmd += f" --samples {args.samples}" if args.samples != DEFAULT_N_RAW else ""
    cmd += f" --seed {args.seed}" if args.seed != DEFAULT_SEED else ""
    cmd += f" --docs {args.docs}" if args.docs else ""
    cmd += f" --preset {args.preset}" if args.preset else ""
    cmd += f" --readings-file {args.readings_file}" if args.readings_file else ""
    cmd += " --paper-only" if args.paper_only else ""
    cmd += " --no-cycle" if args.no_cycle else ""
    cmd += f" --fidelity {args.fidelity}" if args.fidelity else ""
    # lazy: not loaded by --help (+32 modules)
    from codesign.records.readings_file import base_overrides
    readings = base_overrides(args.preset, args.readings_file)
    if args.fidelity and readings:     # before the default report, not after its minutes of work
        raise InputError("--fidelity compares the default model with the paper preset: give it without "
                         "--preset/--readings-file")
    spec = SampleSpec(n_raw=args.samples, seed=args.seed)
    grid = ReportGrid(beyond_paper=not args.paper_only, cycle_section=not args.no_cycle)
    tables = build_report(args.out, ReportRun(sample=spec, docs_page=args.docs, scheduler=args.scheduler,
                                              workers=args.workers, progress=not args.quiet, command=cmd,
                                              readings=readings, grid=grid))
    if args.fidelity:
        _report_fidelity(args, spec, cmd, tables)
    return 0


def _report_fidelity(args, spec, cmd, tables):
    """--fidelity FILE: the paper's analyses (sections 1 to 9: all that the comparison reads) under
    the paper preset (OUT/preset_paper/), then the side-by-side page (codesign.study.report.fidelity)."""
    # lazy: numpy/casadi/pandas and modules --help does not load
    from codesign.records.readings_file import base_overrides
    from codesign.study.report import ReportGrid, ReportRun, build_report
    from codesign.study.report.fidelity import write_fidelity
    preset = base_overrides("paper")
    out2 = Path(args.out) / "preset_paper"
    # the paper's analyses only: the comparison reads no task or cycle table (ReportGrid.beyond_paper)
    t2 = build_report(out2, ReportRun(sample=spec, scheduler=args.scheduler, workers=args.workers,
                                      progress=not args.quiet, readings=preset, grid=ReportGrid(beyond_paper=False),
                                      command=cmd + "   (second run: --preset paper, the paper's analyses "
                                                    "(sections 1 to 9), into OUT/preset_paper)"))
    write_fidelity(args.fidelity, tables, t2, preset, cmd, Path(args.out) / "fidelity.md")
    if not args.quiet:
        print(f"wrote {args.fidelity}")
