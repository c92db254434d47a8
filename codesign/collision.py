"""ISO/TS 15066 collision force and safe speed (section 2.1, Eq 1; ISO/TS 15066 Annex A).

Works on floats, numpy arrays and CasADi symbols. Units: m_R, m_H in kg, k in N/m,
speeds in m/s, forces in N.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from .datafiles import Fields, load_toml, package_data_path
from .errors import InputError
from .readings import DEFAULT_READINGS, Readings


@dataclass(frozen=True)
class BodyRegion:
    name: str
    k: float                  # N/m
    m_H: float                # kg
    F_quasi_static: float     # N
    F_transient: float | None # N (None: the standard permits no transient contact)

    def force_limit(self, contact: str) -> float:
        """Permissible force (N). Transient contact where none is given falls back to quasi-static."""
        if contact == "transient" and self.F_transient is not None:
            return self.F_transient
        return self.F_quasi_static


def load_regions(path: str | Path | None = None) -> dict:
    path = Path(path) if path is not None else package_data_path("iso_ts_15066.toml")
    root = Fields(load_toml(path), path)
    root.string("source", "")
    regs = {}
    rf = root.sub("regions")
    for name in rf.table:
        f = rf.sub(name)
        regs[name] = BodyRegion(name, f.number("k", positive=True), f.number("m_H", positive=True),
                                f.number("F_quasi_static", positive=True),
                                f.number("F_transient", None, positive=True))
        f.reject_unknown()
    root.reject_unknown()
    return regs


@lru_cache(maxsize=1)
def default_regions() -> dict:
    return load_regions()


def region(name: str) -> BodyRegion:
    regs = default_regions()
    if name not in regs:
        raise InputError(f"unknown body region {name!r}; known regions: {', '.join(regs)}")
    return regs[name]


def effective_mass(m_R, m_H, readings: Readings = DEFAULT_READINGS):
    """Mass (kg) whose kinetic energy loads the body's spring: the ISO/TS 15066 reduced mass
    m_R m_H/(m_R + m_H), or the paper's Eq 1 term m_R^2/(m_R + m_H)."""
    if readings.collision_model == "paper_eq1":
        return m_R * m_R / (m_R + m_H)
    return m_R * m_H / (m_R + m_H)


def collision_force(m_R, speed, reg: BodyRegion, readings: Readings = DEFAULT_READINGS):
    """Peak force (N) of a collision at relative speed `speed` (m/s): F = v sqrt(k m_eff)."""
    return speed * (reg.k * effective_mass(m_R, reg.m_H, readings)) ** 0.5


def safe_speed(m_R, reg: BodyRegion, readings: Readings = DEFAULT_READINGS):
    """Largest relative speed (m/s) whose collision force stays within the region's limit."""
    return reg.force_limit(readings.contact) / (reg.k * effective_mass(m_R, reg.m_H, readings)) ** 0.5
