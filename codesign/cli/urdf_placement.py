"""`codesign urdf-placement`: print (or write) a placement-file skeleton for a URDF arm."""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from codesign.errors import CodesignError
from codesign.records.readings import Readings


def add_parser(sub):
    p = sub.add_parser("urdf-placement", help="print a placement-file skeleton for a URDF arm (docs/data-files.md)")
    p.add_argument("urdf", help="the URDF file")
    p.add_argument("--base-link", required=True, help="URDF link of the fixed base")
    p.add_argument("--tool-link", required=True, help="URDF link of the tool point (the flange)")
    p.add_argument("--out", help="write the skeleton to this file (atomically) instead of printing it")
    p.set_defaults(func=run)


def run(args):
    # lazy: numpy, not for --help
    from codesign.records.urdf import placement_skeleton
    if args.out:
        # lazy: not loaded by --help (+1 module)
        from codesign.infra.transaction import check_writable_file
        check_writable_file(args.out)       # before any work
    text = choose_structure(placement_skeleton(args.urdf, args.base_link, args.tool_link))
    if not args.out:
        print(text, end="")
        return 0
    # lazy: not loaded by --help (+1 module)
    from codesign.infra.atomic import atomic_write
    atomic_write(args.out, text)
    print(f"wrote {args.out} (edit it, then --arm {args.urdf} --placement {args.out})")
    return 0


def choose_structure(text: str) -> str:
    """The skeleton with `structure = "add_actuators"` when subtracting the calibration actuators would
    leave a link without positive mass (light URDF inertials, e.g. the Panda's), said on stderr and in
    the file; checked with the model's own calibration of the skeleton as written."""
    # lazy: numpy/casadi and modules --help does not load
    from codesign.model.calibration import calibrate
    from codesign.records.arm import load_arm
    from codesign.records.catalogue import default_catalogue
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "skeleton.placement.toml"
        path.write_text(text)
        try:
            calibrate(load_arm(str(path)), Readings(), default_catalogue())
            return text
        except CodesignError as exc:
            why = str(exc).replace(str(path) + ": ", "")
    print(f"codesign: note: structure = \"add_actuators\" chosen: subtracting the calibration actuators would "
          f"leave no positive link mass ({why})", file=sys.stderr)
    return text.replace('structure = "subtract_actuators"',
                        f'structure = "add_actuators"           # chosen: subtract_actuators leaves {why}')
