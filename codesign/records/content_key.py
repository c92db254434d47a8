"""Content keys of records: the exact, hashable form of a value and the key of an arm record.

In records (below every stage that keys a cache by an arm: the pose samples, the evaluators'
libraries, the [task] rows', the path's per-point functions). Imports nothing heavy at module
level: `codesign --help` builds its parser without numpy (tests/test_cli_imports.py).
"""
from __future__ import annotations

import dataclasses
from pathlib import Path


def _canonical(x):
    """A value's exact, hashable form: dataclasses by field, floats by their hex, arrays by their bytes."""
    # lazy: numpy ~0.15 s, not for --help
    import numpy as np
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return (type(x).__name__,) + tuple((f.name, _canonical(getattr(x, f.name))) for f in dataclasses.fields(x))
    if isinstance(x, (tuple, list)):
        return tuple(_canonical(v) for v in x)
    if isinstance(x, np.ndarray):
        return ("ndarray", x.dtype.str, x.shape, x.tobytes().hex())
    if isinstance(x, (float, np.floating)):
        return float(x).hex()
    return repr(x)


def arm_key(arm) -> str:
    """Content key of an arm record (ArmData): every field of the record (an arm changed in memory,
    e.g. dataclasses.replace of a link's mass, is another arm, although it was read from the same
    file), its files and the package's code fingerprint; what keys its sample and its evaluators."""
    # lazy: numpy and modules --help does not load
    from codesign.infra.cache import digest
    from codesign.infra.provenance import code_fingerprint
    files = arm.files or (arm.path,)
    return digest(repr(_canonical(arm)), *(Path(f).read_bytes() if Path(f).is_file() else str(f) for f in files),
                  code_fingerprint())
