"""Design-problem files: a TOML declaration of one co-design problem, validated on load.

`load_problem(path)` reads and checks a problem file (schema: docs/problems.md) and returns
a frozen `Problem`. Every malformed value raises codesign.errors.DataError naming the file
and the dotted key ("variables.gear_ratio.lower"). Loading writes nothing.

All values are SI: gearing ratios (-), torques (N m), reach (m), wrist position (-, 0 =
actuators at the wrist, 1 = at the elbow), masses (kg). The only non-SI input is
[sample] joint_ranges_deg, whose key says the unit; it is converted to rad.
"""
from __future__ import annotations

import hashlib
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codesign.records.catalogue import Catalogue, default_catalogue, listed_catalogue
from codesign.records.arm import load_arm
from codesign.records.fields import Fields, package_data_path
from codesign.errors import DataError, InputError
from codesign.infra.files import decode_text, read_input
from codesign.records.readings import DEFAULT_READINGS, Readings
from codesign.metric.registry import OBJECTIVE_KINDS
from codesign.metric.sampling import DEFAULT_N_RAW, DEFAULT_SEED, SampleSpec
from codesign.path.spec import check_problem_path, parse_path
from codesign.records.regions import DEFAULT_REGION
from codesign.records import ranges
from codesign.records.readings_file import check_reading, load_readings_file, preset_path
from codesign.records.urdf import arm_id

VARIABLE_UNITS = {"gear_ratio": "-", "gear_ratios": "-", "reach": "m", "wrist_position": "-", "torques": "N m"}

DEFAULT_ARM = "ur5e"
DEFAULT_TECHNOLOGY = "hd"
DEFAULT_SMOOTHING = 0.02
DEFAULT_MULTISTART = 4
DEFAULT_PRESOLVE_POSES = 4000   # staged solve (codesign.solve.staged); used when the sample has >= 4x as many

TOP_LEVEL = ("problem", "variables", "parameters", "objective", "constraints", "sample", "solver", "task", "path")
PARAMETER_KEYS = ("gear_ratio", "gear_ratios", "torques", "reach", "wrist_position", "readings", "preset",
                  "readings_file")
# design quantity (key of Problem.fixed) addressed by each variable / parameter name
QUANTITY = {"gear_ratio": "gear_ratios", "gear_ratios": "gear_ratios", "torques": "torques",
            "reach": "reach", "wrist_position": "wrist_position"}
PER_JOINT = ("gear_ratios", "torques")
SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


@dataclass(frozen=True)
class Variable:
    name: str               # one of VARIABLE_UNITS
    size: int               # 1 for gear_ratio, reach, wrist_position; n joints for gear_ratios, torques
    lower: np.ndarray       # SI, shape (size,)
    upper: np.ndarray
    initial: np.ndarray
    unit: str
    lower_reason: str = ""  # why an optimum on the lower bound is physical (problem file); "" if not given
    upper_reason: str = ""  # ... on the upper bound

    def bound_reason(self, side: str) -> str:
        """The problem file's reason why an optimum on bound `side` ("lower"/"upper") is physical, or ""."""
        return self.lower_reason if side == "lower" else self.upper_reason

    # arrays compare element-wise: equality and hashing by value
    def __eq__(self, other):
        if not isinstance(other, Variable):
            return NotImplemented
        return (self.name, self.size, self.unit, self.lower_reason, self.upper_reason) == (
            other.name, other.size, other.unit, other.lower_reason, other.upper_reason) and all(
            np.array_equal(getattr(self, k), getattr(other, k)) for k in ("lower", "upper", "initial"))

    def __hash__(self):
        return hash((self.name, self.size, self.unit, tuple(self.lower), tuple(self.upper), tuple(self.initial)))


@dataclass(frozen=True)
class Objective:
    kind: str          # one of OBJECTIVE_KINDS
    region: str        # ISO/TS 15066 body region
    smoothing: float   # relative bandwidth of the smooth median / min, > 0


@dataclass(frozen=True)
class Constraints:
    motor_speed_limits: bool
    min_reachable_fraction: float | None
    payload_kg: float | None
    torque_safety_factor: float
    max_M_gm_kg: float | None
    max_total_mass_kg: float | None = None   # structure + every actuator (incl. those on the base), kg


@dataclass(frozen=True)
class SolverSettings:
    multistart: int
    seed: int
    ipopt: dict
    print_level: int
    presolve_poses: int = 0     # staged solve: starts on this many poses, refined on all (0: off)


@dataclass(frozen=True)
class Problem:
    path: str
    sha256: str
    name: str
    description: str
    arm: str
    technologies: tuple
    wrist_delocalised: bool
    variables: tuple
    fixed: dict
    readings: Readings
    objective: Objective
    constraints: Constraints
    sample: SampleSpec
    solver: SolverSettings
    catalogue: Catalogue = None      # packaged records merged with problem.catalogue files (None: packaged)
    task: object = None        # codesign.problem.task.Task, or None without a [task] section
    task_path: object = None   # codesign.path.spec.PathSpec, or None without a [path] section

    def variable(self, name) -> Variable | None:
        for v in self.variables:
            if v.name == name:
                return v
        return None


# ---- helpers ------------------------------------------------------------------------

def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _domain(name):
    """(check, text) of the admissible values of a design quantity."""
    if name == "wrist_position":
        return (lambda x: 0.0 <= x <= 1.0), "in [0, 1]"
    if ranges.range_of(name) is not None:        # where the model is finite (codesign.records.ranges)
        lo, hi, unit = ranges.range_of(name)
        return (lambda x: lo <= x <= hi), f"in [{lo:g}, {hi:g}]"
    return (lambda x: x > 0), "> 0"


def _values(f: Fields, key: str, n: int, per_joint: bool, name: str, default=...):
    """A scalar, or (per-joint quantities) a scalar or a list of n numbers; finite and in the
    domain of `name`. Returns a float array of shape (n if per_joint else 1,)."""
    val = f.raw(key, default)
    if key not in f.table and default is not ...:
        return default
    path = f._path(key)
    size = n if per_joint else 1
    ok, dom = _domain(name)
    if per_joint and isinstance(val, list):
        if len(val) != n:
            raise DataError(f.source, path, f"a number or a list of {n} numbers (one per joint)",
                            f"a list of {len(val)}")
        items = val
    elif _is_number(val):
        items = [val] * size
    else:
        what = f"a number or a list of {n} numbers" if per_joint else "a number"
        raise DataError(f.source, path, what, val)
    for i, x in enumerate(items):
        what = f"a number (joint {i + 1})" if per_joint and isinstance(val, list) else "a number"
        if not _is_number(x):
            raise DataError(f.source, path, what, x)
        if not math.isfinite(x):
            raise DataError(f.source, path, f"{what} that is finite", x)
        if not ok(x):
            raise DataError(f.source, path, f"{what} {dom}", x)
    return np.array([float(x) for x in items])


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _int(f: Fields, key: str, default, lo=None, hi=None):
    v = f.number(key, default, integer=True)
    rng = (f"an integer >= {lo}" if hi is None else f"an integer in [{lo}, {hi}]") if lo is not None else None
    if lo is not None and (v < lo or (hi is not None and v > hi)):
        raise DataError(f.source, f._path(key), rng, v)
    return v


def _optional_string(f: Fields, key: str, default):
    if not f.has(key):
        f.used.add(key)
        return default
    return f.string(key)


def _packaged_arms():
    return sorted(p.stem for p in package_data_path("arms").glob("*.toml"))


# ---- sections -----------------------------------------------------------------------

def _catalogue_files(pf: Fields, path: Path, extra=()):
    """problem.catalogue: a list of user catalogue files (relative to the problem file), then `extra`."""
    return listed_catalogue(pf, "catalogue", path, "problem.catalogue", extra)


def _problem_section(root: Fields, path: Path, extra_catalogues=()):
    pf = root.sub("problem")
    name = pf.string("name")
    if not name.strip():
        raise DataError(path, "problem.name", "a non-empty string", name)
    if not SAFE_NAME.fullmatch(name):
        # the name is the default output folder results/<name>: never a path
        raise DataError(path, "problem.name", "a name of letters, digits, '_', '-' and '.' (1 to 64 characters, "
                        "starting with a letter or digit; it names the folder results/<name>)", name)
    description = _optional_string(pf, "description", "")
    arm_given = _optional_string(pf, "arm", DEFAULT_ARM)
    arm = arm_given
    if not Path(arm_given).is_absolute():
        candidate = path.parent / arm_given
        if candidate.is_file():
            arm = str(candidate)
    placement = _optional_string(pf, "placement", None)      # a URDF arm's placement file (records.urdf)
    if placement is not None:
        pl = Path(placement) if Path(placement).is_absolute() else path.parent / placement
        arm = arm_id(arm, pl)
    try:
        arm_data = load_arm(arm)
    except (InputError, DataError) as exc:
        raise DataError(path, "problem.arm", f"a packaged arm name ({', '.join(_packaged_arms())}) or a valid arm "
                        f"file (relative paths resolve against the problem file's directory) [{exc}]",
                        arm_given) from None
    n = arm_data.n
    catalogue = _catalogue_files(pf, path, extra_catalogues)
    known = catalogue.names
    tech = pf.raw("technology", DEFAULT_TECHNOLOGY)
    if isinstance(tech, str):
        techs = [tech] * n
    elif isinstance(tech, list):
        if len(tech) != n:
            raise DataError(path, "problem.technology", f"one name or a list of {n} names (one per joint)",
                            f"a list of {len(tech)}")
        techs = tech
    else:
        raise DataError(path, "problem.technology", f"a technology name or a list of {n} names", tech)
    for t in techs:
        if not isinstance(t, str) or (t.lower() not in {k.lower() for k in known}):
            raise DataError(path, "problem.technology", f"a known technology ({', '.join(known)})", t)
    techs = [catalogue.technology(t).name for t in techs]     # canonical spelling (Gen2 -> gen2)
    wrist = pf.boolean("wrist_delocalised", False)
    if wrist and arm_data.wrist is None:
        raise DataError(path, "problem.wrist_delocalised",
                        f"false: arm {arm_data.name} ({arm_data.path}) has no [wrist] table", wrist)
    pf.reject_unknown()
    return name, description, arm, tuple(techs), wrist, n, catalogue


def _variables_section(root: Fields, path: Path, n: int, wrist: bool):
    vf = root.sub("variables")
    known = ", ".join(VARIABLE_UNITS)
    if not vf.table:
        raise DataError(path, "variables", f"at least one variable table ([variables.NAME], NAME one of {known})",
                        "none")
    out = []
    for name in vf.table:
        if name not in VARIABLE_UNITS:
            raise DataError(path, f"variables.{name}", f"a known variable ({known})", "unknown variable")
        f = vf.sub(name)
        key = f"variables.{name}"
        per_joint = name in PER_JOINT
        unit = f.raw("unit", None)
        expected_unit = VARIABLE_UNITS[name]
        if unit is None:
            raise DataError(path, f"{key}.unit", f"unit = \"{expected_unit}\" (missing)")
        if unit != expected_unit:
            what = "dimensionless" if expected_unit == "-" else f"in {expected_unit}, SI; no unit conversion"
            raise DataError(path, f"{key}.unit", f"\"{expected_unit}\" ({name} is {what})", unit)
        if name == "wrist_position" and not wrist:
            raise DataError(path, key, "problem.wrist_delocalised = true for a wrist_position variable",
                            "wrist_delocalised = false")
        lower = _values(f, "lower", n, per_joint, name)
        upper = _values(f, "upper", n, per_joint, name)
        bad = np.nonzero(lower > upper)[0]
        if bad.size:
            j = int(bad[0])
            where = f" (joint {j + 1})" if per_joint else ""
            raise DataError(path, f"{key}.lower", f"lower <= upper{where}, upper = {upper[j]:g}", float(lower[j]))
        if f.has("initial"):
            initial = _values(f, "initial", n, per_joint, name)
        elif name in ("reach", "wrist_position"):
            initial = (lower + upper) / 2
        else:
            initial = np.sqrt(lower * upper)
        bad = np.nonzero((initial < lower) | (initial > upper))[0]
        if bad.size:
            j = int(bad[0])
            where = f" (joint {j + 1})" if per_joint else ""
            raise DataError(path, f"{key}.initial", f"a value in [lower, upper] = [{lower[j]:g}, {upper[j]:g}]{where}",
                            float(initial[j]))
        reasons = [_optional_string(f, f"{side}_reason", "") for side in ("lower", "upper")]
        f.reject_unknown(f.used | {"initial"})     # initial is known even where it was not given
        out.append(Variable(name, n if per_joint else 1, _frozen(lower), _frozen(upper), _frozen(initial), unit,
                            *reasons))
    names = [v.name for v in out]
    if "gear_ratio" in names and "gear_ratios" in names:
        raise DataError(path, "variables.gear_ratios", "either variables.gear_ratio (one ratio for all joints) or "
                        "variables.gear_ratios (one per joint), not both", "both given")
    return tuple(out)


def _readings(pf: Fields, path: Path) -> Readings:
    if not pf.has("readings"):
        pf.used.add("readings")
        return DEFAULT_READINGS
    rf = pf.sub("readings")
    values = {key: check_reading(key, val, path, f"parameters.readings.{key}") for key, val in rf.table.items()}
    try:
        return DEFAULT_READINGS.replace(**values)
    except InputError as exc:
        raise DataError(path, "parameters.readings", f"a consistent set of readings ({exc})") from None


def _preset_readings(pf: Fields, path: Path, readings: Readings) -> Readings:
    """parameters.preset / parameters.readings_file (a packaged preset, a readings file; docs/calibration.md)
    under the explicit [parameters.readings] values."""
    base = {}
    if pf.has("preset"):
        name = pf.string("preset")
        try:
            base.update(load_readings_file(preset_path(name)))
        except InputError as exc:
            raise DataError(path, "parameters.preset", "a packaged preset", f"{name} ({exc})") from None
    if pf.has("readings_file"):
        f = Path(pf.string("readings_file"))
        f = f if f.is_absolute() else path.parent / f
        if not f.is_file():
            raise DataError(path, "parameters.readings_file", "an existing readings file (relative paths resolve "
                            "against the problem file's directory)", str(f))
        base.update(load_readings_file(f))
    if not base:
        return readings
    explicit = {k: getattr(readings, k) for k in (pf.table.get("readings") or {})}
    try:
        return DEFAULT_READINGS.replace(**{**base, **explicit})
    except InputError as exc:
        raise DataError(path, "parameters.readings", f"a consistent set of readings ({exc})") from None


def _parameters_section(root: Fields, path: Path, n: int, wrist: bool, variables):
    pf = root.sub("parameters", {})
    fixed = {}
    if pf.has("gear_ratio") and pf.has("gear_ratios"):
        raise DataError(path, "parameters.gear_ratios", "either parameters.gear_ratio or parameters.gear_ratios, "
                        "not both", "both given")
    var_names = {QUANTITY[v.name]: v.name for v in variables}
    for key in ("gear_ratio", "gear_ratios", "torques", "reach", "wrist_position"):
        if not pf.has(key):
            continue
        q = QUANTITY[key]
        if q in var_names:
            raise DataError(path, f"parameters.{key}", f"a design quantity that is not also a variable "
                            f"(variables.{var_names[q]} is given)", "both a variable and a fixed parameter")
        if key == "wrist_position" and not wrist:
            raise DataError(path, "parameters.wrist_position",
                            "problem.wrist_delocalised = true for a fixed wrist_position", "wrist_delocalised = false")
        if key == "gear_ratio":
            fixed["gear_ratios"] = (float(_values(pf, key, n, False, key)[0]),) * n
        elif key in PER_JOINT:
            fixed[key] = tuple(float(x) for x in _values(pf, key, n, True, key))
        else:
            fixed[key] = float(_values(pf, key, n, False, key)[0])
    readings = _readings(pf, path)
    readings = _preset_readings(pf, path, readings)
    pf.reject_unknown(PARAMETER_KEYS)
    return fixed, readings


def _objective_section(root: Fields, path: Path, catalogue=None):
    of = root.sub("objective")
    if not of.has("kind"):
        raise DataError(path, "objective.kind", f"one of {', '.join(OBJECTIVE_KINDS)} (missing)")
    kind = of.raw("kind")
    if not isinstance(kind, str) or kind not in OBJECTIVE_KINDS:
        raise DataError(path, "objective.kind", f"one of {', '.join(OBJECTIVE_KINDS)}", kind)
    regs = list((catalogue or default_catalogue()).regions)
    region = of.raw("region", DEFAULT_REGION)
    if not isinstance(region, str) or region.lower() not in {r.lower() for r in regs}:
        raise DataError(path, "objective.region", f"an ISO/TS 15066 body region ({', '.join(regs)})", region)
    region = (catalogue or default_catalogue()).region(region).name                    # canonical spelling
    smoothing = of.number("smoothing", DEFAULT_SMOOTHING, positive=True)
    of.reject_unknown()
    return Objective(kind, region, float(smoothing))


def _constraints_section(root: Fields, path: Path, objective: Objective):
    cf = root.sub("constraints", {})
    speed = cf.boolean("motor_speed_limits", True)
    frac = cf.number("min_reachable_fraction", None)
    if frac is not None and not 0 < frac <= 1:
        raise DataError(path, "constraints.min_reachable_fraction", "a number in (0, 1]", frac)
    payload = cf.number("payload_kg", None, nonnegative=True)
    factor = cf.number("torque_safety_factor", 1.0, positive=True)
    max_mgm = cf.number("max_M_gm_kg", None, positive=True)
    for key, v in (("payload_kg", payload), ("torque_safety_factor", factor), ("max_M_gm_kg", max_mgm)):
        if v is not None and not ranges.in_range(key, v):      # where the model stays finite
            raise DataError(path, f"constraints.{key}", ranges.describe(key), v)
    max_total = cf.number("max_total_mass_kg", None, positive=True)
    cf.reject_unknown()
    if not speed:
        if objective.kind == "achievable_safe_speed":
            raise DataError(path, "constraints.motor_speed_limits", "true when objective.kind is "
                            "'achievable_safe_speed' (the reachable speed comes from the motor speed limits)", speed)
        if frac is not None:
            raise DataError(path, "constraints.min_reachable_fraction", "no reachable-fraction constraint when "
                            "constraints.motor_speed_limits = false (the reachable speed comes from the motor "
                            "speed limits)", frac)
    return Constraints(speed, frac, payload, float(factor), max_mgm, max_total)


def _sample_section(root: Fields, path: Path) -> SampleSpec:
    sf = root.sub("sample", {})
    n_raw = _int(sf, "n_raw", DEFAULT_N_RAW, lo=1)
    seed = _int(sf, "seed", DEFAULT_SEED, lo=0)
    det = sf.number("det_threshold", SampleSpec.det_threshold, nonnegative=True)
    kw = {"n_raw": n_raw, "seed": seed, "det_threshold": float(det)}
    if sf.has("joint_ranges_deg"):
        val = sf.raw("joint_ranges_deg")
        key = "sample.joint_ranges_deg"
        if not isinstance(val, list) or len(val) != 4:
            raise DataError(path, key, "a list of 4 [lower, upper] pairs (deg) for joints 2..5", val)
        ranges = []
        for j, pair in enumerate(val):
            k = f"{key}[{j}]"
            if not (isinstance(pair, list) and len(pair) == 2 and all(_is_number(x) and math.isfinite(x)
                                                                       for x in pair)):
                raise DataError(path, k, f"[lower, upper] in deg for joint {j + 2}: two finite numbers", pair)
            lo, hi = float(pair[0]), float(pair[1])
            if not lo < hi:
                raise DataError(path, k, f"lower < upper (deg) for joint {j + 2}", pair)
            if hi - lo > 360.0:
                raise DataError(path, k, f"a span of at most 360 deg for joint {j + 2}", pair)
            ranges.append((math.radians(lo), math.radians(hi)))
        kw["ranges"] = tuple(ranges)
    sf.reject_unknown()
    try:
        return SampleSpec(**kw)
    except InputError as exc:
        raise DataError(path, "sample", f"a valid pose sample ({exc})") from None


def _solver_section(root: Fields, path: Path) -> SolverSettings:
    sf = root.sub("solver", {})
    multistart = _int(sf, "multistart", DEFAULT_MULTISTART, lo=1)
    seed = _int(sf, "seed", 0, lo=0)
    print_level = _int(sf, "print_level", 0, lo=0, hi=12)
    presolve = _int(sf, "presolve_poses", DEFAULT_PRESOLVE_POSES, lo=0)
    ipopt = {}
    if sf.has("ipopt"):
        inf_ = sf.sub("ipopt")
        for key, val in inf_.table.items():
            dotted = f"solver.ipopt.{key}"
            if key == "print_level":
                raise DataError(path, dotted, "solver.print_level instead (one place for the IPOPT print level)", val)
            if isinstance(val, bool) or not isinstance(val, (int, float, str)):
                raise DataError(path, dotted, "an IPOPT option value: an integer, a number or a string", val)
            if isinstance(val, float) and math.isnan(val):
                raise DataError(path, dotted, "a number that is not NaN", val)
            ipopt[key] = val
    else:
        sf.used.add("ipopt")
    sf.reject_unknown()
    # here: problem.ipopt_options imports problem.loader (a cycle)
    from codesign.problem.ipopt_options import validate
    ipopt = validate(ipopt, path)        # against IPOPT itself, before any work
    return SolverSettings(multistart, seed, ipopt, print_level, presolve)


# ---- entry point ----------------------------------------------------------------------

# Command-line options that may replace a problem file's field (codesign solve --arm / --tech).
OVERRIDABLE = {"arm": ("problem", "arm"), "technology": ("problem", "technology")}


def load_problem(path, extra_catalogues=(), overrides=None) -> Problem:
    """Read and validate a design-problem TOML file (schema: docs/problems.md).

    extra_catalogues: catalogue files merged after the problem's own problem.catalogue
    (the command line's --catalogue); overrides: {"arm": name or file, "technology": name or
    list} replacing [problem] arm / technology before validation (a bad value is reported under
    the option's name, --arm / --tech)."""
    p = Path(path)
    data = read_input(p, "problem file")          # size-limited, named errors
    sha = hashlib.sha256(data).hexdigest()
    try:
        doc = tomllib.loads(decode_text(data, p, "problem file"))
    except tomllib.TOMLDecodeError as exc:
        raise DataError(p, "<file>", "valid TOML", str(exc)) from None
    for key, value in (overrides or {}).items():
        section, field = OVERRIDABLE[key]
        doc.setdefault(section, {})[field] = value
        if key == "arm":
            doc[section].pop("placement", None)        # the file's placement belongs to the file's arm
    root = Fields(doc, p)
    root.reject_unknown(TOP_LEVEL)
    try:
        name, description, arm, techs, wrist, n, catalogue = _problem_section(root, p, extra_catalogues)
    except DataError as exc:
        option = {"problem.arm": "arm", "problem.technology": "technology"}.get(exc.field)
        if option in (overrides or {}):
            flag = "--arm" if option == "arm" else "--tech"
            raise InputError(f"{flag}: expected {exc.expected}, got {exc.got!r}") from None
        raise
    variables = _variables_section(root, p, n, wrist)
    fixed, readings = _parameters_section(root, p, n, wrist, variables)
    objective = _objective_section(root, p, catalogue)
    constraints = _constraints_section(root, p, objective)
    sample = _sample_section(root, p)
    solver = _solver_section(root, p)
    # here: problem.task imports problem.loader (a cycle)
    from codesign.problem.task import parse_task
    task = parse_task(root, p, n)
    if task is not None and n < 6:
        raise DataError(p, "task", "an arm of at least 6 joints (the tool translates without rotating in every "
                        "direction)", f"{n} joints")
    if task is not None and task.reach_m is not None:
        # here: problem.task imports problem.loader (a cycle)
        from codesign.problem.task import check_requirement      # the check `pareto --values` uses too
        check_requirement("reach_m", task.reach_m, variables, fixed, arm, source=p)
    task_path = parse_path(root, p, n, catalogue)
    check_problem_path(task_path, objective, p)
    return Problem(str(p), sha, name, description, arm, techs, wrist, variables, fixed, readings,
                   objective, constraints, sample, solver, catalogue, task, task_path)
