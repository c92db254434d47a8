"""Numbers and poses as a designer reads them on the console: meaningful digits, degrees, no numpy reprs.

Files keep full precision (JSON floats, CSV repr of Python floats); only what is printed is rounded.
"""
from __future__ import annotations

import math

import numpy as np


def fmt(x, digits: int = 4) -> str:
    """`x` to `digits` significant digits, without trailing noise (0.6000000004 -> '0.6');
    integers stay integers; None and non-finite values say so."""
    if x is None:
        return "n/a"
    if isinstance(x, (bool, np.bool_)):
        return str(bool(x))
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    if not math.isfinite(x):
        return str(x)
    return format(x, f".{digits}g")


def fmt_list(values, digits: int = 4, sep: str = ", ") -> str:
    """A sequence of numbers, each through fmt."""
    return sep.join(fmt(v, digits) for v in values)


def degrees(q, digits: int = 1) -> str:
    """Joint angles given in rad, printed in degrees: '[0.0, -90.0, 45.0] deg'."""
    return "[" + ", ".join(f"{math.degrees(float(a)):.{digits}f}" for a in np.ravel(q)) + "] deg"


def duration(seconds: float) -> str:
    """Seconds as '42 s', '3 min 05 s' or '1 h 02 min'."""
    s = max(0.0, float(seconds))
    if s < 60:
        return f"{s:.0f} s"
    if s < 3600:
        return f"{int(s // 60)} min {int(s % 60):02d} s"
    return f"{int(s // 3600)} h {int(s % 3600 // 60):02d} min"
