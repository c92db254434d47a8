"""Admissible ranges of the design quantities: where the model is finite and meaningful.

Beyond these the closed forms (powers of the ratio and the torque, lengths scaled by the
reach) overflow or underflow in double precision, or leave every actuator of the paper's
catalogue far outside its data: a gear ratio of 1e308 gives infinite inertia, a reach of
1e-300 m a zero Jacobian. One table, used by the CLI, the problem files and DesignLayout.
"""
from __future__ import annotations

import math

from codesign.errors import InputError

# name -> (lowest, highest, unit)
RANGES = {
    "ratio": (0.1, 1.0e4, "-"),            # gearing ratio i
    "torque": (1.0e-2, 1.0e5, "N m"),      # indicated actuator torque T_a,ind
    "reach": (1.0e-2, 1.0e2, "m"),         # arm reach
    "reach_scale": (1.0e-4, 1.0e4, "-"),
    "payload_kg": (0.0, 1.0e4, "kg"),          # payload of a torque requirement
    "torque_safety_factor": (1.0e-3, 1.0e3, "-"),
    "max_M_gm_kg": (1.0e-6, 1.0e6, "kg"),   # reach / the arm's own reach (arms of 1 cm to 100 m reach)
}
ALIASES = {"ratios": "ratio", "gear_ratio": "ratio", "gear_ratios": "ratio", "torques": "torque"}


def range_of(name):
    """(lowest, highest, unit) of a design quantity, or None if unbounded here."""
    return RANGES.get(ALIASES.get(name, name))


def describe(name) -> str:
    lo, hi, unit = range_of(name)
    return f"a number in [{lo:g}, {hi:g}]" + ("" if unit == "-" else f" ({unit})")


def in_range(name, x) -> bool:
    r = range_of(name)
    try:
        x = float(x)
    except (TypeError, ValueError):
        return False
    return math.isfinite(x) and (r is None or r[0] <= x <= r[1])


def check(name, x, label=None):
    """x as a float, or InputError naming `label` (default name) and the range."""
    if not in_range(name, x):
        raise InputError(f"{label or name}: expected {describe(name)}, got {x!r}")
    return float(x)
