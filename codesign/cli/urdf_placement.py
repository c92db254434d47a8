"""`codesign urdf-placement`: print (or write) a placement-file skeleton for a URDF arm."""
from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("urdf-placement", help="print a placement-file skeleton for a URDF arm (docs/data-files.md)")
    p.add_argument("urdf", help="the URDF file")
    p.add_argument("--base-link", required=True, help="URDF link of the fixed base")
    p.add_argument("--tool-link", required=True, help="URDF link of the tool point (the flange)")
    p.add_argument("--out", help="write the skeleton to this file (atomically) instead of printing it")
    p.set_defaults(func=run)


def run(args):
    from codesign.records.urdf import placement_skeleton
    if args.out:
        from codesign.infra.transaction import check_writable_file
        check_writable_file(args.out)       # before any work
    text = placement_skeleton(args.urdf, args.base_link, args.tool_link)
    if not args.out:
        print(text, end="")
        return 0
    from codesign.infra.atomic import atomic_write
    atomic_write(args.out, text)
    print(f"wrote {args.out} (edit it, then --arm {args.urdf} --placement {args.out})")
    return 0
