"""Actuator technology records: Tables 1 and 2 of the paper as frozen data (no CasADi).

A technology is one column of Table 1 (torque-to-mass data, Eq 22-33) and Table 2
(torque-to-inertia data, Eq 34-53); the laws that use them are in codesign.model.actuator_laws.
Torque densities in N m/kg, torques in N m, torque-to-inertia in N m/(kg m^2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..errors import DataError
from .fields import Fields, load_toml, package_data_path

MASS_KEYS = ("tau_m_c_ref", "T_m_c_ref", "tau_c_ref", "T_c_ref", "tau_g_p_c", "tau_g_m_c",
             "tau_g_r_c", "tau_f_c", "OL_m", "OL_g", "r_p", "r_r", "N")
INERTIA_KEYS = ("zeta_ref", "T_ref", "k", "tau_g", "OL_g", "r_r", "N")
INFINITE_ALLOWED = {"tau_c_ref", "tau_g_p_c", "tau_g_m_c", "tau_g_r_c", "tau_f_c"}


@dataclass(frozen=True)
class Laws:
    motor_torque_density_exponent: float
    torque_to_inertia_exponent: float
    gearing_diameter_exponent: float


@dataclass(frozen=True)
class Technology:
    name: str
    kind: str                  # "mr" or "conventional"
    description: str
    motor: str | None
    mass: dict                 # Table 1 column
    inertia: dict              # Table 2 column
    zeta_thousands_ambiguous: bool = False

    @property
    def is_mr(self) -> bool:
        return self.kind == "mr"

    @property
    def pre_clutch_ratio(self) -> float:
        """r_p (-): the motor-to-clutch reduction of an MR actuator; 1 for a conventional one
        (no clutch: the motor drives the gearing)."""
        return self.mass["r_p"] if self.is_mr else 1.0


def parse_laws(lf: Fields, partial: bool = False, base: Laws | None = None) -> Laws:
    """The [laws] table; with `partial`, keys not given keep their value in `base`."""
    vals = {k: (lf.number(k) if not partial or lf.has(k) else getattr(base, k)) for k in Laws.__dataclass_fields__}
    lf.reject_unknown()
    return Laws(**vals)


def parse_technology(name: str, t: Fields, path) -> Technology:
    """One [technologies.NAME] table (schema: docs/data-files.md)."""
    kind = t.string("kind", choices={"mr", "conventional"})
    desc = t.string("description", "")
    motor = t.string("motor") if t.has("motor") else None
    mf = t.sub("mass")
    mass = {k: mf.number(k, positive=True, allow_inf=k in INFINITE_ALLOWED, integer=(k == "N"))
            for k in MASS_KEYS}
    mf.reject_unknown()
    inf_ = t.sub("inertia")
    inertia = {k: inf_.number(k, positive=True, integer=(k == "N")) for k in INERTIA_KEYS}
    amb = inf_.boolean("zeta_ref_thousands_ambiguous", False)
    inf_.reject_unknown()
    t.reject_unknown()
    if kind == "mr" and math.isinf(mass["tau_c_ref"]):
        raise DataError(path, f"technologies.{name}.mass.tau_c_ref", "a finite clutch torque density for kind 'mr'")
    if kind == "conventional":
        for k in ("tau_c_ref", "tau_g_p_c", "tau_g_m_c"):
            if not math.isinf(mass[k]):
                raise DataError(path, f"technologies.{name}.mass.{k}",
                                "inf for kind 'conventional' (Eq 29 with no clutch)", mass[k])
    return Technology(name, kind, desc, motor, mass, inertia, amb)


def load_technologies(path: str | Path | None = None) -> tuple[Laws, dict]:
    """Read and validate an actuator data file (default: the packaged Tables 1 and 2):
    the size laws and the technologies by name."""
    path = Path(path) if path is not None else package_data_path("actuators.toml")
    root = Fields(load_toml(path), path)
    laws = parse_laws(root.sub("laws"))
    tf = root.sub("technologies")
    techs = {name: parse_technology(name, tf.sub(name), path) for name in tf.table}
    root.reject_unknown()
    if not techs:
        raise DataError(path, "technologies", "at least one technology")
    return laws, techs
