"""Shared pieces of the `codesign` commands: argparse types, option groups, reading and catalogue
parsing, strict JSON output."""
from __future__ import annotations

import argparse
import math
import sys

from codesign.errors import CodesignError, InputError
from codesign.metric.sampling import DEFAULT_N_RAW, DEFAULT_SEED, MAX_N_RAW
from codesign.records.readings import Readings


def _ranged(name):
    """argparse type: a number in the range where the model is finite (codesign.records.ranges,
    checked by codesign.records.quantities as everywhere else)."""
    return _quantity(name)


def _float_in(lo, hi, expected, name="number"):
    """argparse type: a finite number in [lo, hi]; `expected` says what, in the error."""
    def parse(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
        if not (math.isfinite(v) and lo <= v <= hi):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return v
    parse.__name__ = name
    return parse


def _quantity(name):
    """argparse type: a value of the quantity `name`, checked by codesign.records.quantities (the
    code that checks the same quantity in a problem file's [task] and in `pareto --values`)."""
    def parse(text):
        # lazy: not loaded by --help (+2 modules)
        from codesign.records import quantities
        try:
            return quantities.check(name, text)
        except InputError:
            raise argparse.ArgumentTypeError(f"expected {quantities.describe(name)}, got {text!r}") from None
    parse.__name__ = name
    return parse


_payload_kg = _quantity("payload_kg")


def _vector3(text):
    """argparse type: three finite numbers, comma-separated (a position in m)."""
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected three comma-separated numbers (m), got {text!r}") from None
    if len(v) != 3 or not all(math.isfinite(x) and abs(x) <= 10 for x in v):
        raise argparse.ArgumentTypeError(f"expected three finite numbers with |x| <= 10 (m), got {text!r}")
    return v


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


_unit_interval = _float_in(0.0, 1.0, "a number in [0, 1]")


def _ratios(text):
    parts = text.split(",")
    return [_ranged("ratio")(x) for x in parts]


def _floats(text, option):
    try:
        return [float(x) for x in text.split(",")]
    except ValueError:
        raise CodesignError(f"{option}: expected comma-separated numbers, got {text!r}") from None


def _strict_json(obj) -> str:
    """Strict JSON text: a non-finite value is written null, and named on stderr."""
    # lazy: numpy, not for --help
    from codesign.infra.jsonio import dumps
    nulled = []
    text = dumps(obj, nulled, indent=2)
    if nulled:
        print(f"codesign: warning: not finite, written as null: {', '.join(nulled)}", file=sys.stderr)
    return text


def _catalogue(args):
    """The packaged catalogue with the --catalogue files merged over it (in order)."""
    # lazy: not loaded by --help (+35 modules)
    from codesign.records.catalogue import load_catalogue
    return load_catalogue(*(getattr(args, "catalogue", None) or ()))


def add_catalogue_option(p):
    p.add_argument("--catalogue", action="append", metavar="FILE",
                   help="a TOML file of technologies/motors/regions merged over the packaged ones "
                        "(repeatable; later files win; see docs/data-files.md)")


def _reading_pairs(items):
    """--set NAME=VALUE pairs as Readings (the defaults with those replaced)."""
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
    # lazy: not loaded by --help (+32 modules)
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
        # lazy: numpy, not for --help
        from codesign.records.urdf import arm_id
        if not args.arm:
            raise CodesignError("--placement: give the URDF with --arm robot.urdf")
        args.arm = arm_id(args.arm, args.placement)
    return args


def add_sample_options(p):
    p.add_argument("--samples", type=_int_in(1, MAX_N_RAW), default=DEFAULT_N_RAW,
                   help=f"Latin-hypercube size before the |det J| filter (default {DEFAULT_N_RAW})")
    p.add_argument("--seed", type=_int_in(0, 2**32 - 1), default=DEFAULT_SEED, help="sampling seed")


def _techs(text, catalogue=None):
    """--tech names in their canonical spelling (HD -> hd), checked against `catalogue` (the packaged
    one merged with --catalogue files; the packaged one alone when None)."""
    # lazy: not loaded by --help (+35 modules)
    from codesign.records.catalogue import default_catalogue
    cat = catalogue if catalogue is not None else default_catalogue()
    parts = [cat.technology(t.strip()).name for t in text.split(",")]     # canonical spelling (HD -> hd)
    return parts[0] if len(parts) == 1 else tuple(parts)
