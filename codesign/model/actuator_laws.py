"""Actuator scaling laws: mass (Eq 22-33, Table 1) and output inertia (Eq 34-53, Table 2).

`actuator_mass` and `output_inertia` take the gearing ratio i (between clutch, or motor,
and output, -) and the indicated actuator torque T_a,ind (N m), and use only arithmetic
and `**`, so the same code serves floats, numpy arrays, CasADi symbols and SymPy symbols.
The technology records are in codesign.records.technologies; they and the size laws come from
the caller's catalogue (`Catalogue.technology(name)`, `Catalogue.laws`): nothing here reads the
packaged records.
"""
from __future__ import annotations

import math
from numbers import Real

from ..errors import InputError
from ..records.readings import DEFAULT_READINGS, Readings
from ..records.technologies import Laws, Technology


def _record(tech) -> Technology:
    """The Technology record itself: a name needs a catalogue to mean anything."""
    if not isinstance(tech, Technology):
        raise InputError(f"tech: expected a Technology record (Catalogue.technology(name)), got {tech!r}")
    return tech


def _check_numeric(name, value):
    """Validate plain numbers; symbolic and array inputs pass through untouched."""
    if isinstance(value, bool):
        raise InputError(f"{name}: expected a finite number > 0, got {value!r}")
    if isinstance(value, Real):
        if not math.isfinite(value) or value <= 0:
            raise InputError(f"{name}: expected a finite number > 0, got {value!r}")


def indicated_torque(rated_torque, readings: Readings = DEFAULT_READINGS):
    """T_a,ind (N m) an actuator is sized for, given the joint's rated torque (N m); reading (f)."""
    if readings.torque_basis == "brake":
        return rated_torque / readings.mechanical_efficiency
    return rated_torque


def _overload_gearing(tech: Technology, table: str, readings: Readings):
    src = readings.overload_source
    if src == "per_table":
        src = table
    return tech.mass["OL_g"] if src == "table1" else tech.inertia["OL_g"]


def actuator_mass(tech: Technology, ratio, torque, readings: Readings, laws: Laws):
    """Actuator mass m_a (kg), Eq 29 with the size laws Eq 32 and Eq 33.

    tech: the Technology record; ratio: i, clutch (or motor) to output (-); torque: T_a,ind (N m);
    laws: the size laws' exponents of the same catalogue.
    """
    tech = _record(tech)
    _check_numeric("ratio", ratio)
    _check_numeric("torque", torque)
    p = tech.mass
    OL_g = _overload_gearing(tech, "table1", readings)
    N = p["N"] if tech.is_mr else 1
    r_p = tech.pre_clutch_ratio
    # Torques along the chain: clutch T_c = T/(N i) (Eq 21), motor T_m = T_c/r_p (Eq 18 for
    # conventional, r_p = N = 1), continuous motor torque T_m,c = T_m/OL_m (Eq 15).
    T_c = torque / (N * ratio)
    T_mc = T_c / (r_p * p["OL_m"])
    tau_m = p["tau_m_c_ref"] * (T_mc / p["T_m_c_ref"]) ** laws.motor_torque_density_exponent   # Eq 32
    per_clutch_torque = 1.0 / (r_p * tau_m * p["OL_m"])                     # motor (Eq 23)
    if not math.isinf(p["tau_g_p_c"]):
        per_clutch_torque = per_clutch_torque + 1.0 / (p["tau_g_p_c"] * OL_g)   # Eq 24
    if tech.is_mr:
        tau_c = p["tau_c_ref"] * (T_c / p["T_c_ref"]) ** readings.clutch_mass_exponent   # Eq 33
        per_clutch_torque = per_clutch_torque + 1.0 / tau_c                  # Eq 25
    per_output_torque = 0.0
    if not math.isinf(p["tau_g_m_c"]):
        per_output_torque += 1.0 / (p["r_r"] * p["tau_g_m_c"])               # Eq 26
    if not math.isinf(p["tau_g_r_c"]):
        per_output_torque += 1.0 / p["tau_g_r_c"]                            # Eq 27
    if not math.isinf(p["tau_f_c"]):
        per_output_torque += 1.0 / p["tau_f_c"]                              # Eq 28, OL_f = OL_g
    # Eq 29: T/m_a = i / (per_clutch_torque + per_output_torque * i / OL_g)
    return torque * (per_clutch_torque / ratio + per_output_torque / OL_g)


def zeta_ref(tech: Technology, readings: Readings = DEFAULT_READINGS) -> float:
    """Reference torque-to-inertia (N m/(kg m^2)) of a Technology record after reading (a)."""
    tech = _record(tech)
    z = tech.inertia["zeta_ref"]
    if tech.zeta_thousands_ambiguous and readings.hd_zeta_reading == "thousands":
        z = z * 1000.0
    return z


def output_inertia(tech: Technology, ratio, torque, readings: Readings, laws: Laws):
    """Actuator inertia at the output I_a (kg m^2), Eq 52 (MR) or Eq 53 (conventional).

    tech: the Technology record; ratio: i (-); torque: T_a,ind (N m); laws: the size laws'
    exponents of the same catalogue.
    For MR actuators only the clutch output and the gearing count (the clutch decouples
    the motor); for conventional ones the motor rotor is reflected through i^2.
    """
    tech = _record(tech)
    _check_numeric("ratio", ratio)
    _check_numeric("torque", torque)
    p = tech.inertia
    gamma = -laws.torque_to_inertia_exponent           # 0.806
    delta = laws.gearing_diameter_exponent             # 0.7
    N = p["N"] if tech.is_mr else 1
    r_r = p["r_r"] if tech.is_mr else 1.0
    OL_g = _overload_gearing(tech, "table2", readings)
    clutch = ratio ** (1.0 - gamma) / zeta_ref(tech, readings) * (torque / (p["T_ref"] * N)) ** gamma
    gearing = p["k"] * torque ** delta * ratio ** 2 / (p["tau_g"] * OL_g * N ** delta * r_r ** (1.0 + delta))
    return torque * (clutch + gearing)
