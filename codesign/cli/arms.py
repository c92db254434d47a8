"""`codesign arms`: list the packaged arms."""
from __future__ import annotations

from pathlib import Path

from codesign.cli.options import _strict_json
from codesign.records.fields import package_data_path


def add_parser(sub):
    p = sub.add_parser("arms", help="list the packaged arms: reach, degrees of freedom, source")
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.set_defaults(func=run)


def run(args):
    # lazy: numpy, not for --help
    from codesign.records.arm import load_arm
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
    return Path(path).stem
