"""`codesign codegen`: generate and compile C evaluators of the model."""
from __future__ import annotations

from pathlib import Path

from codesign.cli.options import _catalogue, _readings_of, _techs, add_design_options
from codesign.errors import CodesignError
from codesign.metric.workspace import DEFAULT_REGION


def add_parser(sub):
    p = sub.add_parser("codegen", help="generate and compile C evaluators of the model")
    add_design_options(p)
    p.add_argument("--region", default=DEFAULT_REGION, help="ISO/TS 15066 body region of v_safe")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--path", metavar="FILE", default=None,
                   help="also export the per-point path functions (libcodesign_path.so: the torque coefficients, "
                        "the reflected mass in the direction of motion and the permissible speeds, docs/path.md) "
                        "with the payload of the [path] of FILE (a problem or path file)")
    p.set_defaults(func=run)


def run(args):
    # lazy: numpy/casadi and modules --help does not load
    from codesign.codegen.export import export
    from codesign.infra.transaction import check_writable, output_transaction
    from codesign.model.arm_model import ArmModel
    check_writable(args.out, owned=_codegen_file)        # before any work
    readings = _readings_of(args)
    catalogue = _catalogue(args)
    model = ArmModel(args.arm, _techs(args.tech, catalogue), readings, args.wrist_position is not None,
                     catalogue=catalogue)
    if args.ratios is not None and len(args.ratios) != model.n:
        raise CodesignError(f"--ratios: expected {model.n} comma-separated ratios, got {len(args.ratios)}")
    design = model.layout.pack(ratio=args.ratio, ratios=args.ratios, reach=args.reach,
                               wrist_position=args.wrist_position)
    payload = None
    if args.path is not None:            # validated, like every input, before anything is written
        # lazy: not loaded by --help (+2 modules)
        from codesign.path.spec import load_path_file
        payload = load_path_file(args.path, model.n, catalogue).payload
    with output_transaction(args.out, owned=_codegen_file) as stage:
        lib = export(model, model.catalogue.region(args.region), stage, design, path_payload=payload)
    lib = Path(args.out) / lib.name
    also = f" and {Path(args.out) / 'libcodesign_path.so'}" if payload is not None else ""
    print(f"wrote C source, header and {lib}{also} (see {args.out}/model.json)")
    return 0


def _codegen_file(name: str) -> bool:
    """Is `name` a file `codesign codegen` writes (so a rerun may replace the folder)?"""
    return name in ("manifest.json", "model.json", "codesign_driver.h") or name.startswith(
        ("codesign_model", "libcodesign_model", "codesign_path", "libcodesign_path"))
