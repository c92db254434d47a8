"""`codesign urdf-placement`: print a placement-file skeleton for a URDF arm."""
from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("urdf-placement", help="print a placement-file skeleton for a URDF arm (docs/data-files.md)")
    p.add_argument("urdf", help="the URDF file")
    p.add_argument("--base-link", required=True, help="URDF link of the fixed base")
    p.add_argument("--tool-link", required=True, help="URDF link of the tool point (the flange)")
    p.set_defaults(func=run)


def run(args):
    from codesign.records.urdf import placement_skeleton
    print(placement_skeleton(args.urdf, args.base_link, args.tool_link), end="")
    return 0
