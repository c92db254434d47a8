"""The catalogue: every record the model, the speed limits and the safety law read.

One `Catalogue` holds the actuator technologies (with their size laws), the motors and the
ISO/TS 15066 body regions. It is passed to the model and the metric; nothing downstream
reads the packaged files itself, so a user's own files (`load_catalogue(*paths)`) reach
every computation. Names are matched case-insensitively ("Gen2" is "gen2"); outputs use
the canonical (file) spelling.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType

from ..errors import InputError
from .motors import Motor, load_motors
from .regions import BodyRegion, load_regions
from .technologies import Laws, Technology, load_technologies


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

    @property
    def key(self) -> str:
        """Content hash: equal catalogues have equal keys (used for caches and checkpoints)."""
        import hashlib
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


def catalogue_from(technologies=None, motors=None, regions=None) -> Catalogue:
    """A catalogue from explicit files (None: the packaged one for that part)."""
    laws, techs = load_technologies(technologies)
    return Catalogue(laws, MappingProxyType(techs), MappingProxyType(load_motors(motors)),
                     MappingProxyType(load_regions(regions)),
                     tuple(str(p) if p is not None else "packaged" for p in (technologies, motors, regions)))
