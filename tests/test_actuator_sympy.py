"""The packaged closed forms against the paper's component equations, derived in SymPy.

Mass: Eq 21-28 summed as Eq 22, with the size laws Eq 32 and Eq 33 (exponent: the
reading Readings.clutch_mass_exponent), T_m = T_c / r_p and T_m,c = T_m / OL_m (Eq 15).
Inertia: Eq 34 with Eq 37 per chain, the ratio Eq 42, the diameter law Eq 46 and the
clutch (or motor) size law Eq 51, grouping the constants as k = 0.5 k' c.
Conventional actuators (Eq 48/53): the motor replaces the clutch, N = r_r = r_p = 1, no
clutch, pre-clutch or main-gearing mass, gearing density tau_g,r,c.

The package functions are called with SymPy symbols for the ratio i and torque T, and
(where the package does not branch on a value) for the technology parameters as well.
"""
from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import pytest
import sympy as sp

from codesign.model import actuator_laws as act
from codesign.records import technologies as tech_records
from codesign.records.catalogue import default_catalogue
from codesign.records.readings import DEFAULT_READINGS, Readings

TECHS = ("hd", "gen1", "gen2", "gen3")
R = sp.Rational

# exponents as printed in the paper
E_MOTOR = R(13, 100)          # Eq 30/32
E_INERTIA = R(806, 1000)      # Eq 50/51: zeta ~ T^-0.806
E_DIAM = R(7, 10)             # Eq 45/46
EXACT_LAWS = tech_records.Laws(motor_torque_density_exponent=E_MOTOR,
                      torque_to_inertia_exponent=-E_INERTIA, gearing_diameter_exponent=E_DIAM)

i, T = sp.symbols("i T", positive=True)


def rat(x):
    """Exact rational of a float read from the data file (sympy.oo for inf)."""
    return sp.oo if math.isinf(x) else sp.Rational(repr(float(x)))


def hp(x):
    """The decimal value written in the data file as a 50-digit SymPy Float (oo for inf)."""
    return sp.oo if math.isinf(x) else sp.Float(repr(float(x)), 50)


def exact_readings(clutch_exp=R(34, 100), overload_source="per_table", hd_zeta_reading="thousands"):
    """Duck-typed readings carrying an exact exponent (Readings itself only takes floats)."""
    return SimpleNamespace(clutch_mass_exponent=clutch_exp, overload_source=overload_source,
                           hd_zeta_reading=hd_zeta_reading, torque_basis="indicated")


# ---- the paper's component equations -------------------------------------------------

def mass_components(kind, P, T, i, e_clutch, e_motor=E_MOTOR):
    """Eq 22 as a sum of Eq 23-28. P: dict of Table 1 parameters (sympy values, oo allowed)."""
    OL_g = P["OL_g"]
    if kind == "conventional":
        N, r_p = 1, 1
    else:
        N, r_p = P["N"], P["r_p"]
    T_c = T / (N * i)                                   # Eq 21 (Eq 18 for conventional)
    T_m = T_c / r_p                                     # pre-clutch gearing
    T_mc = T_m / P["OL_m"]                              # Eq 15
    tau_m = P["tau_m_c_ref"] * (T_mc / P["T_m_c_ref"]) ** e_motor      # Eq 32
    m_m = T_m / (tau_m * P["OL_m"])                     # Eq 23
    m_gr = T / (P["tau_g_r_c"] * OL_g)                  # Eq 27
    m_f = T / (P["tau_f_c"] * OL_g)                     # Eq 28, OL_f = OL_g
    if kind == "conventional":
        return m_m + m_gr + m_f                         # no clutch / pre-clutch / main gearing
    tau_c = P["tau_c_ref"] * (T_c / P["T_c_ref"]) ** e_clutch          # Eq 33
    m_gp = T_c / (P["tau_g_p_c"] * OL_g)                # Eq 24 (0 when tau = oo)
    m_c = T_c / tau_c                                   # Eq 25
    m_gm = T / (P["r_r"] * P["tau_g_m_c"] * OL_g * N)   # Eq 26
    return N * (m_m + m_gp + m_c + m_gm) + m_gr + m_f   # Eq 22


def mass_eq29(kind, P, T, i, e_clutch, e_motor=E_MOTOR):
    """Eq 29 as printed: T/m_a = i / (...), with tau = oo where the component is absent."""
    OL_g = P["OL_g"]
    if kind == "conventional":
        N, r_p, tau_c, tau_gp, tau_gm, r_r = 1, 1, sp.oo, sp.oo, sp.oo, 1
    else:
        N, r_p, tau_gp, tau_gm, r_r = P["N"], P["r_p"], P["tau_g_p_c"], P["tau_g_m_c"], P["r_r"]
        tau_c = P["tau_c_ref"] * (T / (N * i) / P["T_c_ref"]) ** e_clutch
    tau_m = P["tau_m_c_ref"] * (T / (N * i * r_p * P["OL_m"]) / P["T_m_c_ref"]) ** e_motor
    denom = (1 / (r_p * tau_m * P["OL_m"]) + 1 / (tau_gp * OL_g) + 1 / tau_c
             + (1 / (r_r * tau_gm) + 1 / P["tau_g_r_c"] + 1 / P["tau_f_c"]) * i / OL_g)
    return T / (i / denom)


def inertia_components(kind, P, T, i, zeta_ref):
    """Eq 34 as the sum of N clutch (Eq 37 per chain) and N gearing (Eq 42) inertias.
    P: Table 2 parameters; zeta_ref: the reference torque-to-inertia after reading (a)."""
    if kind == "conventional":
        N, r_r = 1, 1                                   # Eq 48
    else:
        N, r_r = P["N"], P["r_r"]
    c = sp.Symbol("c", positive=True)                   # Eq 46 proportionality constant
    kp = 2 * P["k"] / c                                 # k = 0.5 k' c
    T_c = T / (N * i)
    alpha_c = zeta_ref * (T_c / P["T_ref"]) ** (-E_INERTIA)            # Eq 51
    I_c = T_c * i ** 2 / alpha_c                        # Eq 37, one chain
    d2 = c * (T / (N * r_r)) ** E_DIAM                  # Eq 46
    I_g = I_c * R(1, 2) * kp * alpha_c * i * d2 / (P["tau_g"] * P["OL_g"] * r_r)   # Eq 42
    return N * I_c + N * I_g                            # Eq 34


def inertia_eq52(kind, P, T, i, zeta_ref):
    """Eq 52 (MR) / Eq 53 (conventional) as printed, T_a,ind / I_a = 1/(...)."""
    if kind == "conventional":
        N, r_r = 1, 1
    else:
        N, r_r = P["N"], P["r_r"]
    e = E_INERTIA
    denom = (i ** (1 - e) / zeta_ref * (T / (P["T_ref"] * N)) ** e
             + P["k"] * T ** E_DIAM * i ** 2 / (P["tau_g"] * P["OL_g"] * N ** E_DIAM * r_r ** (1 + E_DIAM)))
    return T * denom


def is_zero(expr):
    expr = sp.powsimp(sp.expand_power_base(sp.expand(expr), force=False))
    return sp.simplify(expr) == 0


class FiniteSymbol(sp.Symbol):
    """A positive symbol that reports itself finite to math.isinf (the package branches on
    inf to drop absent components; every symbol here stands for a finite density)."""

    def __float__(self):
        return 1.0


def symbolic_technology(name):
    """Catalogue entry with a symbol for every finite parameter; absent components (inf in
    the data file) stay sympy.oo."""
    tech = default_catalogue().get(name)
    mass = {k: sp.oo if math.isinf(v) else FiniteSymbol(f"m_{k}", positive=True) for k, v in tech.mass.items()}
    inertia = {k: FiniteSymbol(f"I_{k}", positive=True) for k in tech.inertia}
    return dataclasses.replace(tech, mass=mass, inertia=inertia)


def exact(expr):
    """The package writes some constants as float literals (1.0, 1.0 - gamma): make them exact."""
    return sp.nsimplify(expr, rational=True)


def effective_zeta(tech, hd_zeta_reading):
    z = tech.inertia["zeta_ref"]
    if tech.zeta_thousands_ambiguous and hd_zeta_reading == "thousands":
        return 1000 * z                                 # reading (a): 28.977 -> 28,977
    return z


# ---- symbolic identities -------------------------------------------------------------

@pytest.mark.parametrize("clutch_exp", [R(34, 100), R(54, 100)])
@pytest.mark.parametrize("name", TECHS)
def test_mass_closed_form_equals_component_sum(name, clutch_exp):
    tech = symbolic_technology(name)
    rd = exact_readings(clutch_exp)
    package = exact(act.actuator_mass(tech, i, T, rd, EXACT_LAWS))
    components = mass_components(tech.kind, tech.mass, T, i, clutch_exp)
    assert components.free_symbols >= {i, T}
    assert is_zero(package - components)
    assert is_zero(mass_eq29(tech.kind, tech.mass, T, i, clutch_exp) - components)


@pytest.mark.parametrize("hd_zeta_reading", ["thousands", "as_printed"])
@pytest.mark.parametrize("name", TECHS)
def test_inertia_closed_form_equals_component_sum(name, hd_zeta_reading):
    tech = symbolic_technology(name)
    rd = exact_readings(hd_zeta_reading=hd_zeta_reading)
    zeta = effective_zeta(tech, hd_zeta_reading)
    package = exact(act.output_inertia(tech, i, T, rd, EXACT_LAWS))
    components = inertia_components(tech.kind, tech.inertia, T, i, zeta)
    assert sp.Symbol("c", positive=True) not in sp.simplify(components).free_symbols  # k absorbs c
    assert is_zero(package - components)
    assert is_zero(inertia_eq52(tech.kind, tech.inertia, T, i, zeta) - components)


def test_component_sum_detects_a_wrong_closed_form():
    """The comparison is not vacuous: a 0.54 exponent or a dropped frame term is caught."""
    tech = symbolic_technology("gen2")
    good = mass_components("mr", tech.mass, T, i, R(34, 100))
    wrong_exp = exact(act.actuator_mass(tech, i, T, exact_readings(R(54, 100)), EXACT_LAWS))
    assert not is_zero(wrong_exp - good)
    no_frame = good - T / (tech.mass["tau_f_c"] * tech.mass["OL_g"])
    assert not is_zero(exact(act.actuator_mass(tech, i, T, exact_readings(), EXACT_LAWS)) - no_frame)


# ---- the real call path: packaged data, float exponents, Readings objects ----------------

@pytest.mark.parametrize("readings", [DEFAULT_READINGS, Readings(clutch_mass_exponent=0.54),
                                      Readings(overload_source="table1"),
                                      Readings(overload_source="table2", hd_zeta_reading="as_printed")],
                         ids=["default", "clutch054", "table1", "table2_asprinted"])
@pytest.mark.parametrize("name", TECHS)
def test_packaged_data_at_random_rationals(name, readings):
    """Catalogue values (as 50-digit decimals) in the component sums, evaluated to 40 digits,
    against the package's float evaluation at random rational (i, T)."""
    import numpy as np
    tech = default_catalogue().get(name)
    rng = np.random.default_rng(7 + TECHS.index(name))
    src = {"table1": "table1", "table2": "table2"}.get(readings.overload_source)
    Pm = {k: hp(v) for k, v in tech.mass.items()}
    Pi = {k: hp(v) for k, v in tech.inertia.items()}
    if src is not None:                                 # reading (c): which table's OL_g
        og = tech.mass["OL_g"] if src == "table1" else tech.inertia["OL_g"]
        Pm["OL_g"] = Pi["OL_g"] = hp(og)
    zeta = effective_zeta(SimpleNamespace(inertia=Pi, zeta_thousands_ambiguous=tech.zeta_thousands_ambiguous),
                          readings.hd_zeta_reading)
    e_c = rat(readings.clutch_mass_exponent)
    for _ in range(25):
        iv = R(int(rng.integers(5_000, 200_000)), 1000)      # ratio in [5, 200]
        tv = R(int(rng.integers(5_000, 300_000)), 1000)      # torque in [5, 300] N m
        m_ref = sp.N(mass_components(tech.kind, Pm, tv, iv, e_c), 40)
        I_ref = sp.N(inertia_components(tech.kind, Pi, tv, iv, zeta).subs(sp.Symbol("c", positive=True), 1), 40)
        laws = default_catalogue().laws
        m_pkg = act.actuator_mass(tech, float(iv), float(tv), readings, laws)
        I_pkg = act.output_inertia(tech, float(iv), float(tv), readings, laws)
        assert abs(sp.Float(m_pkg, 40) - m_ref) <= R(1, 10 ** 14) * m_ref
        assert abs(sp.Float(I_pkg, 40) - I_ref) <= R(1, 10 ** 14) * I_ref
        # SymPy rationals go through the same code unchanged
        m_sym = act.actuator_mass(tech, iv, tv, readings, laws)
        assert abs(sp.N(m_sym, 30) - m_ref) <= R(1, 10 ** 14) * m_ref


# ---- the data file against Tables 1 and 2 as printed ---------------------------------------

INF = math.inf
TABLE1 = {  # tau_m_c_ref, T_m_c_ref, tau_c_ref, T_c_ref, tau_g_p_c, tau_g_m_c, tau_g_r_c, tau_f_c, OL_m, OL_g, r_p, r_r, N
    "gen1": (1.14, 0.17, 5.92, 0.80, 46.00, 56.70, 138.30, 128.00, 1.00, 1.00, 4.80, 4.80, 2),
    "gen2": (1.14, 0.17, 6.47, 1.20, 46.00, 68.20, 414.50, 365.00, 1.81, 1.00, 3.96, 7.18, 2),
    "gen3": (4.00, 0.54, 10.00, 1.20, INF, 68.20, 414.50, 365.00, 2.60, 2.00, 1.00, 7.18, 2),
    "hd": (0.91, 2.70, INF, None, INF, INF, 83.70, 365.00, 0.93, 2.35, 1.00, 100.00, 1),
}
TABLE2 = {  # zeta_ref (alpha_ref), T_ref, k, tau_g (tau_g,m,c or tau_g,r,c), OL_g, r_r, N
    "gen1": (1.5e6, 0.8, 4.6e-6, 56.7, 1.0, 4.80, 2),
    "gen2": (1.7e6, 1.2, 2.5e-7, 68.2, 1.0, 7.18, 2),
    "gen3": (5.3e6, 1.2, 6.3e-8, 68.2, 2.3, 7.18, 2),
    "hd": (28.977, 2.70, 1.7e-6, 83.7, 2.3, None, None),   # r_r, N: Eq 48 sets 1 (Table 2 prints 100, '_')
}


@pytest.mark.parametrize("name", TECHS)
def test_catalogue_matches_printed_tables(name):
    tech = default_catalogue().get(name)
    for key, printed in zip(tech_records.MASS_KEYS, TABLE1[name]):
        if printed is not None:
            assert tech.mass[key] == printed, key
    for key, printed in zip(tech_records.INERTIA_KEYS, TABLE2[name]):
        if printed is not None:
            assert tech.inertia[key] == printed, key
    assert tech.kind == ("conventional" if name == "hd" else "mr")


def test_laws_and_default_exponent_are_the_papers():
    laws = default_catalogue().laws
    assert laws.motor_torque_density_exponent == 0.13
    assert laws.torque_to_inertia_exponent == -0.806
    assert laws.gearing_diameter_exponent == 0.7
    # reading (b): Eq 31's fitted 0.34, not Eq 33's printed 0.54 (docs/model.md)
    assert DEFAULT_READINGS.clutch_mass_exponent == 0.34
