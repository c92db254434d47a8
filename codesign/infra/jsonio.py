"""Strict JSON: never NaN or Infinity in a file or on stdout (they are not JSON).

A non-finite number (a metric undefined at a design, e.g. a median over no reachable pose)
is written as null; `dumps` reports which keys it nulled so callers can say so."""
from __future__ import annotations

import json
import math

import numpy as np


def finite(obj, path="", nulled=None):
    """A copy of obj with every non-finite float replaced by None; paths appended to nulled."""
    if isinstance(obj, dict):
        return {k: finite(v, f"{path}.{k}" if path else str(k), nulled) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v, f"{path}[{i}]", nulled) for i, v in enumerate(obj)]
    if isinstance(obj, np.ndarray):
        return finite(obj.tolist(), path, nulled)
    if isinstance(obj, (float, np.floating)):
        if not math.isfinite(float(obj)):
            if nulled is not None:
                nulled.append(path)
            return None
        return float(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def dumps(obj, nulled=None, **kw) -> str:
    """json.dumps with allow_nan=False after `finite` (nulled: list that receives the paths)."""
    return json.dumps(finite(obj, nulled=nulled), allow_nan=False, **kw)
