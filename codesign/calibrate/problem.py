"""Calibration-problem files: free readings with bounds and priors, and published targets.

Schema (docs/calibration.md). Every error names the file and the dotted key.

    name = "paper_table4"
    arm = "ur5e"                            # packaged name or file (optional)
    catalogue = ["my_actuators.toml"]       # user catalogue files merged over the packaged records
                                            # (optional, relative to this file; as problem.catalogue)
    [readings]                              # fixed readings (not fitted), like [parameters.readings]
    [sample]  n_raw = 4000, seed = 1        # pose sample (det threshold and ranges: the defaults)
    [solver]  multistart = 3, seed = 0, max_iter = 50, tol = 1e-6, fd_step = 1e-2, acceptable_tol = 1e-3
    [calibration.structure_share]           # one free parameter: a numeric reading
    lower = 0.1; upper = 1.0; start = 0.8; prior_mean = 0.7; prior_sd = 0.2   (start, priors optional)
    free = ["structure_share"]              # which declared parameters are fitted (default: all)
    [[targets]]
    quantity = "R_100_HD"                   # R_100_HD (-), M_gm_kg (kg), reflected_mass_kg (kg)
    technology = "gen1"                     # one name or one per joint
    at = "optimal_ratio"                    # or "design" (ratio / ratios / reach_m / wrist_position)
    ratio_bounds = [5, 200]                 # at = "optimal_ratio": bounds of the global ratio (-)
    value = 2.11; sigma = 0.05              # target and its standard uncertainty (unit of the quantity)
"""
from __future__ import annotations

import dataclasses
import hashlib
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from codesign.errors import DataError, InputError
from codesign.infra.files import decode_text, read_input
from codesign.metric.sampling import DEFAULT_N_RAW, DEFAULT_SEED, SampleSpec
from codesign.records.arm import load_arm
from codesign.records.catalogue import Catalogue, listed_catalogue
from codesign.records.readings import CHOICES, DEFAULT_READINGS, Readings
from codesign.records.fields import Fields
from codesign.records.readings_file import base_overrides, check_reading

QUANTITIES = {"R_100_HD": "-", "M_gm_kg": "kg", "reflected_mass_kg": "kg"}
# Paper section 2.7: practical global-ratio bounds of each technology kind.
DEFAULT_RATIO_BOUNDS = {"conventional": (50.0, 160.0), "mr": (5.0, 200.0)}
TOP_LEVEL = ("name", "description", "arm", "catalogue", "preset", "readings_file", "readings", "sample", "solver",
             "calibration", "free", "targets")


@dataclass(frozen=True)
class FreeParameter:
    """One fitted reading: `name` is a numeric Readings field, or structure_share_<link> (1-based)."""
    name: str
    lower: float
    upper: float
    start: float
    prior_mean: float | None = None
    prior_sd: float | None = None


@dataclass(frozen=True)
class Target:
    name: str
    quantity: str                  # key of QUANTITIES
    technologies: tuple            # one per joint
    at: str                        # "design" | "optimal_ratio"
    ratios: tuple | None           # design: one per joint (-)
    ratio_bounds: tuple | None     # optimal_ratio: (lo, hi) (-)
    reach: float | None            # m (None: the arm's own)
    wrist_position: float | None   # None: actuators at their joints
    q: tuple | None                # reflected_mass_kg: pose (rad)
    u: tuple | None                # reflected_mass_kg: direction (None: the maximal reflected mass)
    value: float
    sigma: float


@dataclass(frozen=True)
class SolverSettings:
    multistart: int = 3
    seed: int = 0
    max_iter: int = 50
    tol: float = 1e-6
    fd_step: float = 1e-2          # central-difference step, as a fraction of each parameter's range
    acceptable_tol: float = 1e-3   # IPOPT acceptable tolerance (with a stalled objective)
    smoothing: float = 0.02        # relative band of the smooth median the fit uses (0: exact median)


@dataclass(frozen=True)
class CalibrationProblem:
    path: str
    sha256: str
    name: str
    description: str
    arm: str
    readings: Readings             # the fixed readings; free parameters start from them
    free: tuple                    # FreeParameter
    targets: tuple                 # Target
    sample: SampleSpec
    solver: SolverSettings
    declared: tuple = ()           # every declared FreeParameter (free: those fitted)
    catalogue: Catalogue | None = None   # the records every target model reads (the loader: the packaged
                                         # ones merged with the file's `catalogue`; None: the packaged ones)

    def select(self, names) -> "CalibrationProblem":
        """The same problem fitting only the named declared parameters (others keep the fixed readings)."""
        known = {f.name: f for f in (self.declared or self.free)}
        bad = [n for n in names if n not in known]
        if bad or not names:
            raise InputError(f"--free: expected names among the declared parameters ({', '.join(known)}), got {list(names)}")
        return dataclasses.replace(self, free=tuple(known[n] for n in names))

    def with_readings(self, **kw) -> "CalibrationProblem":
        return dataclasses.replace(self, readings=self.readings.replace(**kw))


def _numeric_readings():
    return [f.name for f in dataclasses.fields(Readings)
            if f.name not in CHOICES and isinstance(getattr(DEFAULT_READINGS, f.name), (int, float))]


def _number(f: Fields, key, default=...):
    return f.number(key, default)


def _free(cf: Fields, path, n) -> tuple:
    names = _numeric_readings()
    per_link = [f"structure_share_{l}" for l in range(1, n + 1)]
    out = []
    for key in cf.table:
        pf = cf.sub(key)
        dotted = f"calibration.{key}"
        if key not in names and key not in per_link:
            raise DataError(path, dotted, f"a numeric reading ({', '.join(names)}) or structure_share_1..{n}",
                            "unknown parameter")
        lo, hi = pf.number("lower"), pf.number("upper")
        if not lo < hi:
            raise DataError(path, f"{dotted}.upper", f"a number > lower ({lo})", hi)
        start = pf.number("start", (lo + hi) / 2)
        if not lo <= start <= hi:
            raise DataError(path, f"{dotted}.start", f"a number in [{lo}, {hi}]", start)
        pm = pf.number("prior_mean", None)
        ps = pf.number("prior_sd", None, positive=True)
        if (pm is None) != (ps is None):
            raise DataError(path, f"{dotted}.prior_sd", "both prior_mean and prior_sd, or neither")
        reading = "structure_share" if key in per_link else key
        for v, what in ((lo, "lower"), (hi, "upper")):
            try:
                DEFAULT_READINGS.replace(**{reading: v})
            except InputError as exc:
                raise DataError(path, f"{dotted}.{what}", f"a value the reading accepts ({exc})", v) from None
        pf.reject_unknown()
        out.append(FreeParameter(key, lo, hi, start, pm, ps))
    if not out:
        raise DataError(path, "calibration", "at least one free parameter table, e.g. [calibration.structure_share]")
    if "structure_share" in cf.table and any(k in cf.table for k in per_link):
        raise DataError(path, "calibration.structure_share", "either structure_share or structure_share_<link>, not both")
    return tuple(out)


def _techs(tf: Fields, n, path, dotted, catalogue):
    known = catalogue.names
    tech = tf.raw("technology")
    techs = [tech] * n if isinstance(tech, str) else tech
    if not isinstance(techs, list) or len(techs) != n or not all(isinstance(t, str) and t in known for t in techs):
        raise DataError(path, f"{dotted}.technology", f"a known technology ({', '.join(known)}) or a list of {n}", tech)
    return tuple(techs)


def _catalogue(root: Fields, path: Path, extra=()) -> Catalogue:
    """The packaged records merged with the `catalogue` files (relative to the calibration file), then `extra`."""
    return listed_catalogue(root, "catalogue", path, "catalogue", extra)


def _target(tf: Fields, i, n, path, catalogue) -> Target:
    dotted = f"targets[{i}]"
    quantity = tf.string("quantity", choices=set(QUANTITIES))
    techs = _techs(tf, n, path, dotted, catalogue)
    at = tf.string("at", "design", choices={"design", "optimal_ratio"})
    ratios = bounds = q = u = None
    if at == "optimal_ratio":
        if quantity == "reflected_mass_kg":
            raise DataError(path, f"{dotted}.at", "'design' for a measured reflected mass", at)
        kinds = {catalogue.get(t).kind for t in techs}
        b = tf.raw("ratio_bounds", None)
        if b is None:
            if len(kinds) != 1:
                raise DataError(path, f"{dotted}.ratio_bounds", "explicit bounds for mixed technology kinds")
            b = DEFAULT_RATIO_BOUNDS[kinds.pop()]
        if not (isinstance(b, (list, tuple)) and len(b) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                                      for x in b) and 0 < b[0] < b[1]):
            raise DataError(path, f"{dotted}.ratio_bounds", "[lower, upper] with 0 < lower < upper", b)
        bounds = (float(b[0]), float(b[1]))
        for k in ("ratio", "ratios"):
            if tf.has(k):
                raise DataError(path, f"{dotted}.{k}", "no fixed ratio with at = 'optimal_ratio'", tf.raw(k))
    else:
        if tf.has("ratio") and tf.has("ratios"):
            raise DataError(path, f"{dotted}.ratios", "ratio or ratios, not both")
        if tf.has("ratios"):
            ratios = tf.vector("ratios", n)
        else:
            ratios = (tf.number("ratio", positive=True),) * n
        if any(r <= 0 for r in ratios):
            raise DataError(path, f"{dotted}.ratios", "ratios > 0", ratios)
    reach = tf.number("reach_m", None, positive=True)
    wrist = tf.number("wrist_position", None)
    if wrist is not None and not 0 <= wrist <= 1:
        raise DataError(path, f"{dotted}.wrist_position", "a number in [0, 1]", wrist)
    if quantity == "reflected_mass_kg":
        q = tf.vector("q", n)
        u = tf.vector("u", 3, None)
        if u is not None and math.hypot(*u) == 0:
            raise DataError(path, f"{dotted}.u", "a non-zero direction", u)
    value = tf.number("value", positive=True)
    sigma = tf.number("sigma", positive=True)
    name = tf.string("name", f"{quantity} {','.join(dict.fromkeys(techs))} {at}")
    tf.reject_unknown()
    return Target(name, quantity, techs, at, ratios, bounds, reach, wrist, q, u, value, sigma)


def load_calibration_problem(path, extra_catalogues=()) -> CalibrationProblem:
    """Read and validate a calibration-problem TOML file (schema: docs/calibration.md);
    extra_catalogues: catalogue files merged over the file's own (`codesign calibrate --catalogue`)."""
    p = Path(path)
    data = read_input(p, "calibration-problem file")      # size-limited, named errors
    try:
        doc = tomllib.loads(decode_text(data, p, "calibration-problem file"))
    except tomllib.TOMLDecodeError as exc:
        raise DataError(p, "<file>", "valid UTF-8 TOML", str(exc)) from None
    root = Fields(doc, p)
    root.reject_unknown(TOP_LEVEL)
    name = root.string("name")
    description = root.string("description", "")
    arm = root.string("arm", "ur5e")
    if not Path(arm).is_absolute() and (p.parent / arm).is_file():
        arm = str(p.parent / arm)
    try:
        n = load_arm(arm).n
    except (InputError, DataError) as exc:
        raise DataError(p, "arm", f"a packaged arm name or an arm file [{exc}]", arm) from None
    catalogue = _catalogue(root, p, extra_catalogues)
    preset = root.string("preset", None) if root.has("preset") else None
    rfile = root.string("readings_file", None) if root.has("readings_file") else None
    if rfile is not None and not Path(rfile).is_absolute():
        rfile = str(p.parent / rfile)
    try:
        values = base_overrides(preset, rfile)
    except InputError as exc:
        raise DataError(p, "preset", "a packaged preset", f"{preset} ({exc})") from None
    for key, val in root.sub("readings", {}).table.items():
        values[key] = check_reading(key, val, p, f"readings.{key}")
    readings = DEFAULT_READINGS.replace(**values)
    sf = root.sub("sample", {})
    sample = SampleSpec(n_raw=sf.number("n_raw", DEFAULT_N_RAW, integer=True, positive=True),
                        seed=sf.number("seed", DEFAULT_SEED, integer=True))
    sf.reject_unknown()
    vf = root.sub("solver", {})
    solver = SolverSettings(vf.number("multistart", 3, integer=True, positive=True),
                            vf.number("seed", 0, integer=True),
                            vf.number("max_iter", 50, integer=True, positive=True),
                            vf.number("tol", 1e-6, positive=True),
                            vf.number("fd_step", 1e-2, positive=True),
                            vf.number("acceptable_tol", 1e-3, positive=True),
                            vf.number("smoothing", 0.02, nonnegative=True))
    vf.reject_unknown()
    free = declared = _free(root.sub("calibration"), p, n)
    if root.has("free"):                      # the declared parameters fitted by default
        names = root.raw("free")
        known = [f.name for f in free]
        if not (isinstance(names, list) and names and all(x in known for x in names)):
            raise DataError(p, "free", f"a non-empty list of declared parameters ({', '.join(known)})", names)
        free = tuple(f for f in free if f.name in names)
    targets = tuple(_target(tf, i, n, p, catalogue) for i, tf in enumerate(root.table_list("targets")))
    if not targets:
        raise DataError(p, "targets", "at least one [[targets]] table")
    return CalibrationProblem(str(p), hashlib.sha256(data).hexdigest(), name, description, arm, readings, free,
                              targets, sample, solver, declared, catalogue)
