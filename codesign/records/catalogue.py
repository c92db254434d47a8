"""The catalogue: every record the model, the speed limits and the safety law read.

One `Catalogue` holds the actuator technologies (with their size laws), the motors and the
ISO/TS 15066 body regions. It is passed to the model and the metric; nothing downstream
reads the packaged files itself, so a user's own files (`load_catalogue(*paths)`) reach
every computation. Names are matched case-insensitively ("Gen2" is "gen2"); outputs use
the canonical (file) spelling.
"""
from __future__ import annotations

import hashlib
import math
import sys
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from pathlib import Path
from types import MappingProxyType

from ..errors import DataError, InputError
from .fields import Fields, load_toml
from .motors import Motor, load_motors, parse_motor
from .regions import BodyRegion, load_regions, parse_region
from .technologies import Laws, Technology, load_technologies, parse_laws, parse_technology


def _lookup(table, name: str, what: str):
    if not isinstance(name, str):
        raise InputError(f"{what}: expected a name, got {name!r}")
    hit = table.get(name)
    if hit is None:
        low = name.lower()
        hit = next((v for k, v in table.items() if k.lower() == low), None)
    if hit is None:
        raise InputError(f"unknown {what} {name!r}; known: {', '.join(sorted(table))}")
    return hit


@dataclass(frozen=True, eq=False)
class Catalogue:
    laws: Laws
    technologies: MappingProxyType
    motors: MappingProxyType
    regions: MappingProxyType
    sources: tuple = field(default=())      # files read, packaged first

    @cached_property
    def key(self) -> str:
        """Content hash: equal catalogues have equal keys (used for caches and checkpoints);
        computed once (the records are frozen), as caches and dict lookups ask for it often."""
        blob = repr((self.laws, sorted(self.technologies.items()), sorted(self.motors.items()),
                     sorted(self.regions.items())))
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def __eq__(self, other):
        return isinstance(other, Catalogue) and self.key == other.key

    def __hash__(self):
        return hash(self.key)

    def technology(self, name) -> Technology:
        """A technology by name (case-insensitive), or the Technology itself."""
        return name if isinstance(name, Technology) else _lookup(self.technologies, name, "technology")

    get = technology

    def region(self, name) -> BodyRegion:
        return name if isinstance(name, BodyRegion) else _lookup(self.regions, name, "body region")

    def motor(self, name) -> Motor:
        return _lookup(self.motors, name, "motor")

    def motor_of(self, tech) -> Motor:
        tech = self.technology(tech)
        if tech.motor is None:
            raise InputError(f"technology {tech.name!r} names no motor (known motors: {', '.join(sorted(self.motors))})")
        try:
            return self.motor(tech.motor)
        except InputError:
            raise InputError(f"technology {tech.name!r}: motor {tech.motor!r} is not in the motor data "
                             f"(known: {', '.join(sorted(self.motors))})") from None

    @property
    def names(self) -> tuple:
        return tuple(sorted(self.technologies))

    def canonical(self, name: str) -> str:
        return self.technology(name).name


@lru_cache(maxsize=1)
def default_catalogue() -> Catalogue:
    """The packaged records: Tables 1 and 2, the paper's motors, ISO/TS 15066 Annex A."""
    laws, techs = load_technologies()
    return Catalogue(laws, MappingProxyType(techs), MappingProxyType(load_motors()),
                     MappingProxyType(load_regions()), ("packaged",))


USER_TABLES = ("laws", "technologies", "motors", "regions", "source")

# Plausible values (SI) of a real actuator's records: a factor of about 100 around the packaged
# records (Tables 1-2, the paper's motors) on each side. A user value outside is warned about,
# not refused (a new technology may be unusual); inf (an absent stage) is not checked.
# field pattern -> (lowest, highest, unit)
PLAUSIBLE = {
    "mass.tau_": (1.0e-2, 1.0e4, "N m/kg"),          # torque-to-mass of a motor, clutch, gearing, frame
    "mass.T_": (1.0e-3, 1.0e4, "N m"),               # reference torques
    "mass.OL_": (0.1, 10.0, "-"),
    "mass.r_": (0.1, 1.0e4, "-"),
    "mass.N": (1.0, 100.0, "-"),
    "inertia.zeta_ref": (1.0, 1.0e9, "N m/(kg m^2)"),
    "inertia.T_ref": (1.0e-3, 1.0e4, "N m"),
    "inertia.k": (1.0e-10, 1.0e-3, "-"),
    "inertia.tau_g": (1.0e-2, 1.0e4, "N m/kg"),
    "inertia.OL_g": (0.1, 10.0, "-"),
    "inertia.r_r": (0.1, 1.0e4, "-"),
    "inertia.N": (1.0, 100.0, "-"),
    "max_speed": (1.0, 1.0e4, "rad/s"),
    "base_speed": (0.1, 1.0e4, "rad/s"),
    "max_power": (0.1, 1.0e5, "W"),
}


def implausible(what: str, name: str, entry) -> list:
    """Phrases naming each value of a technology or motor record far outside PLAUSIBLE, with the range."""
    if what == "technologies":
        values = {f"{tab}.{k}": v for tab in ("mass", "inertia") for k, v in getattr(entry, tab).items()}
    elif what == "motors":
        values = {k: getattr(entry, k) for k in ("max_speed", "base_speed", "max_power")}
    else:
        return []
    out = []
    for key, v in values.items():
        rng = next((r for pat, r in PLAUSIBLE.items() if key == pat or (pat.endswith("_") and key.startswith(pat))),
                   None)
        if rng is None or not isinstance(v, (int, float)) or math.isinf(v):
            continue
        lo, hi, unit = rng
        if not lo <= v <= hi:
            u = "" if unit == "-" else f" {unit}"
            out.append(f"{what}.{name}.{key} = {v:g}{u} is far outside the range of real actuators "
                       f"({lo:g} to {hi:g}{u}); check the value and its unit")
    return out


def _merge(table: dict, name: str, entry, path, what: str, replaced: list):
    """Put `entry` under `name`, removing any entry of the same name case-insensitively."""
    low = name.lower()
    for old in [k for k in table if k.lower() == low]:
        replaced.append((what, old))
        del table[old]
    table[name] = entry


def load_catalogue(*paths, base: Catalogue | None = None, notes=None) -> Catalogue:
    """The packaged catalogue (or `base`) with the user's files merged over it, in order.

    A user file may hold any of [laws], [technologies.NAME], [motors.NAME], [regions.NAME]
    (and a `source` string), with the schemas of the packaged files (docs/data-files.md).
    Clash rule: an entry replaces the entry of the same name (case-insensitive) whole, a
    later file wins over an earlier one; [laws] keys given replace those keys only. Each
    replacement of an existing entry is reported through `notes` (default: a line on
    stderr). The result's `sources` lists "packaged" and then the files. Every technology's
    motor must be in the merged motors.
    """
    base = base or default_catalogue()
    if not paths:
        return base
    if notes is None:
        def notes(msg):
            print(f"codesign: note: {msg}", file=sys.stderr)
    laws = base.laws
    techs, motors, regions = dict(base.technologies), dict(base.motors), dict(base.regions)
    owner = {}                                  # (table, name) -> file that defined it last
    sources = list(base.sources)
    for raw in paths:
        path = Path(raw)
        root = Fields(load_toml(path), path)
        if not any(root.has(k) for k in USER_TABLES[:4]):
            raise DataError(path, "<root>", f"at least one of the tables {', '.join(USER_TABLES[:4])}", "none")
        if root.has("laws"):
            laws = parse_laws(root.sub("laws"), partial=True, base=laws)
        for what, table, parse in (("technologies", techs, lambda n, f: parse_technology(n, f, path)),
                                   ("motors", motors, lambda n, f: parse_motor(n, f, path)),
                                   ("regions", regions, parse_region)):
            if not root.has(what):
                continue
            tf = root.sub(what)
            for name in tf.table:
                replaced = []
                entry = parse(name, tf.sub(name))
                for msg in implausible(what, name, entry):     # a warning, not an error
                    print(f"codesign: warning: {path}: {msg}", file=sys.stderr)
                _merge(table, name, entry, path, what, replaced)
                for _, old in replaced:
                    prev = owner.get((what, old.lower()), "the packaged catalogue")
                    notes(f"{path}: {what}.{name} replaces {what}.{old} of {prev}")
                owner[(what, name.lower())] = str(path)
        root.string("source", "")
        root.reject_unknown(USER_TABLES)
        sources.append(str(path))
    low_motors = {k.lower() for k in motors}
    for name, t in techs.items():
        if t.motor is not None and t.motor.lower() not in low_motors:
            where = owner.get(("technologies", name.lower()), "the packaged catalogue")
            raise DataError(where, f"technologies.{name}.motor",
                            f"a motor of the merged catalogue ({', '.join(sorted(motors))})", t.motor)
    return Catalogue(laws, MappingProxyType(techs), MappingProxyType(motors), MappingProxyType(regions),
                     tuple(sources))


def listed_catalogue(fields: Fields, key: str, path, dotted: str, extra=()) -> Catalogue:
    """The packaged records merged with the catalogue files that a data file lists under `key`
    of `fields` (a list of paths, relative to the file), then the files `extra`; a DataError
    names the file and `dotted` (the key as the user reads it, e.g. "problem.catalogue")."""
    path = Path(path)
    val = fields.raw(key, [])
    if not (isinstance(val, list) and all(isinstance(v, str) and v for v in val)):
        raise DataError(path, dotted, "a list of catalogue file paths (strings)", val)
    files = [str(p if p.is_absolute() else path.parent / p) for p in map(Path, val)]
    try:
        return load_catalogue(*files, *extra)
    except (InputError, DataError) as exc:
        raise DataError(path, dotted, f"catalogue files that load [{exc}]", val) from None
