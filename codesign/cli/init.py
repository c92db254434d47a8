"""`codesign init`: write a commented design-problem template for a chosen arm, technology and objective.

The template is built from the arm's and technology's own data (rated torques, number of joints, the
paper's ratio bounds for the technology's kind), loaded with the same loader as `codesign solve`
before it is written (a template that would not load is never written), and written atomically.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

from codesign.cli.options import _catalogue, add_catalogue_option
from codesign.errors import CodesignError
from codesign.metric.sampling import DEFAULT_N_RAW
from codesign.metric.workspace import DEFAULT_REGION

# Gearing-ratio bounds of the paper (section 2.7): [5, 200] for MR actuators; the harmonic drive's
# catalogue range for conventional ones (the shipped HD problems use [50, 160]).
RATIO_BOUNDS = {"mr": (5.0, 200.0, 50.0), "conventional": (50.0, 160.0, 100.0)}
TEMPLATE_OBJECTIVES = ("achievable_safe_speed", "safe_speed", "M_gm_smooth", "MRM")


def add_parser(sub):
    p = sub.add_parser("init", help="write a commented problem template for an arm, technology and objective")
    p.add_argument("out", help="problem file to write, e.g. problems/my_study.toml (refused if it exists)")
    p.add_argument("--arm", default="ur5e", help="packaged arm name (codesign arms), arm file or URDF placement "
                                                  "file (default ur5e)")
    p.add_argument("--tech", default="gen2", help="technology of every joint (default gen2)")
    p.add_argument("--objective", default="achievable_safe_speed", choices=TEMPLATE_OBJECTIVES,
                   help="objective kind (default achievable_safe_speed; docs/problems.md)")
    p.add_argument("--region", default=DEFAULT_REGION, help=f"ISO/TS 15066 body region (default {DEFAULT_REGION})")
    p.add_argument("--name", help="problem name (default: the file's stem)")
    p.add_argument("--force", action="store_true", help="replace an existing file")
    add_catalogue_option(p)
    p.set_defaults(func=run)


def template(arm, arm_ref, tech, *, name, objective, region, catalogue_files=(), path="PROBLEM.toml") -> str:
    """The text of a problem file (TOML with comments) for `arm` (an ArmData record, named `arm_ref` in the
    file: a packaged name or an absolute path), `tech` (a Technology), the objective kind and region."""
    lo, hi, x0 = RATIO_BOUNDS.get(tech.kind, RATIO_BOUNDS["mr"])
    rated = [float(t) for t in arm.rated_torques]
    n = arm.n
    speed = objective in ("achievable_safe_speed",)
    cat = "".join(f'catalogue = [{", ".join(repr(str(c)) for c in catalogue_files)}]\n' if catalogue_files else "")
    return f'''# Design problem written by `codesign init` (schema: docs/problems.md). Edit, then run
#   codesign solve {path}
# SI units everywhere: ratios -, torques N m, reach m, masses kg, speeds m/s.

[problem]
name = "{name}"
description = "{tech.name} actuators on {arm.name}: one global gearing ratio and the {n} actuator torques, {objective} ({region})."
arm = "{arm_ref}"
technology = "{tech.name}"          # one name for every joint, or a list of {n} names
{cat}
# One gearing ratio for all joints (use [variables.gear_ratios] for one per joint).
# Bounds: the paper's [5, 200] for MR actuators, [50, 160] for conventional (harmonic drive) ones.
[variables.gear_ratio]
lower = {lo:.1f}
upper = {hi:.1f}
initial = {x0:.1f}
unit = "-"

# The torque each joint must deliver (its rating, which sizes the actuator). Without a [task] the lower
# bound sizes the actuators: the solve warns about torques on it. Initial: the arm's rated torques.
[variables.torques]
lower = 2.0
upper = [{", ".join(format(2 * t, ".1f") for t in rated)}]       # twice the arm's rated torques
initial = [{", ".join(format(t, ".1f") for t in rated)}]
unit = "N m"

[objective]
kind = "{objective}"   # achievable_safe_speed | safe_speed (maximised, m/s) | M_gm_smooth | MRM (minimised, kg)
region = "{region}"     # ISO/TS 15066 Annex A body region (codesign/data/iso_ts_15066.toml)
smoothing = 0.02

[constraints]
motor_speed_limits = {"true" if speed else "false"}   # the motors' joint speed limits in the speed metrics

[parameters.readings]
speed_envelope = "pose_torque"     # each pose's joint speed limits at the torque share holding the arm and payload
# payload_in_effective_mass = true  # ISO/TS 15066 Annex A Eq A.4: the payload in the safe speed's effective mass

# What the arm must do (docs/problems.md, [task]): it sizes the torques.
[task]
share = 0.85                       # each requirement holds at >= 85 % of the task poses
payload_kg = 5.0                   # kg, at the tool point (payload_com_m moves it): set your task's
acceleration_m_s2 = 4.0            # m/s^2 in every direction
speed_m_s = 1.0                    # m/s in every direction

[sample]
n_raw = {DEFAULT_N_RAW}                     # Latin-hypercube size before the |det J| filter (default)
seed = 0

[solver]
multistart = 3
seed = 0
print_level = 0
'''


def run(args):
    # lazy: numpy and modules --help does not load
    from codesign.infra.atomic import atomic_write
    from codesign.problem.loader import load_problem
    from codesign.records.arm import load_arm
    out = Path(args.out)
    if out.exists() and not args.force:
        raise CodesignError(f"{out}: exists (give --force to replace it)")
    if out.suffix != ".toml":
        raise CodesignError(f"{out}: expected a .toml file name")
    cat = _catalogue(args)
    tech = cat.technology(args.tech)
    cat.region(args.region)                      # a known region, before any work
    arm = load_arm(args.arm)
    files = [str(Path(c).resolve()) for c in args.catalogue or ()]
    arm_ref = str(Path(args.arm).resolve()) if Path(args.arm).is_file() else args.arm
    text = template(arm, arm_ref, tech, name=args.name or out.stem, objective=args.objective,
                    region=cat.region(args.region).name, catalogue_files=files, path=out)
    # check that it loads as `codesign solve` loads it, beside its destination (relative paths resolve there)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".toml", dir=out.parent, prefix=".init-")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        load_problem(tmp)
    finally:
        Path(tmp).unlink(missing_ok=True)
    atomic_write(out, text)
    print(f"wrote {out} ({arm.name}, {tech.name}, {args.objective}, {args.region}); solve it with: "
          f"codesign solve {out}")
    return 0
