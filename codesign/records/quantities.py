"""One validation path for the physical quantities a user states, whichever way they arrive.

A `[task]` requirement in a problem file, a value of `codesign pareto --values` and a command
line option such as `--payload-kg` are the same quantity and are checked by the same code:
`check(name, value, ...)` refuses a value that is not a finite number inside the quantity's
range, and says where it came from: the option (`option="--values"`, an InputError) or the
file and the field (`source=path, field="task.payload_kg"`, a DataError). `check_values`
does the same for a list and refuses duplicates (a front does not solve a point twice).

The ranges are those where the model is finite and meaningful; the design quantities
(ratio, torque, reach) come from codesign.records.ranges, the task quantities are here.
Adopt it for a new quantity by adding a row to LIMITS.
"""
from __future__ import annotations

import math

from codesign.errors import DataError, InputError
from codesign.records.ranges import range_of

# name -> (lowest, highest, unit, lowest allowed?) in SI units; the others are codesign.records.ranges'
LIMITS = {
    "acceleration_m_s2": (0.0, 1.0e3, "m/s^2", True),    # 100 g: far beyond any collaborative arm
    "speed_m_s": (0.0, 1.0e2, "m/s", False),
    "max_cycle_time_s": (0.0, 1.0e5, "s", False),       # a bound on a [path] cycle: positive, under a day
}
ALIASES = {"reach_m": "reach"}                            # task field -> design quantity of records.ranges


def limits(name):
    """(lowest, highest, unit, lowest allowed?) of a quantity (TypeError if it has none)."""
    if name in LIMITS:
        return LIMITS[name]
    lo, hi, unit = range_of(ALIASES.get(name, name))
    return lo, hi, unit, True


def describe(name) -> str:
    """The expected value in words, e.g. 'a number in [0, 10000] (kg)'."""
    lo, hi, unit, closed = limits(name)
    return f"a number in {'[' if closed else '('}{lo:g}, {hi:g}]" + ("" if unit == "-" else f" ({unit})")


def fail(expected, got, option=None, source=None, field=None):
    """Raise the error of a refused value: DataError(source, field) for a file, else an
    InputError naming the option."""
    if source is not None:
        raise DataError(source, field, expected, got)
    raise InputError(f"{option}: expected {expected}, got {got!r}")


def check(name, value, option=None, source=None, field=None) -> float:
    """value as a float if it is a finite number in the range of quantity `name`, else the
    error of `fail` (naming option, or source and field)."""
    lo, hi, _, closed = limits(name)
    try:
        x = float(value) if not isinstance(value, bool) else math.nan
    except (TypeError, ValueError):
        x = math.nan
    if not (math.isfinite(x) and (lo <= x if closed else lo < x) and x <= hi):
        fail(describe(name), value, option, source, field)
    return x


def check_values(name, values, option=None, source=None, field=None) -> list:
    """Every value checked by `check`, none twice; the floats in order."""
    out = [check(name, v, option, source, field) for v in values]
    if not out:
        fail(f"at least one value, {describe(name)}", values, option, source, field)
    seen = set()
    for x in out:
        if x in seen:
            fail("distinct values (each is solved once)", f"{x:g} twice", option, source, field)
        seen.add(x)
    return out

