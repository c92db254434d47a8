"""Where codesign keeps compiled artefacts and reusable data ($CODESIGN_CACHE), and a small
keyed store for arrays and numbers that are costly to recompute (pose samples, reference
metrics).

Entries are written atomically and carry their key and a SHA-256 of their content. On read an
entry is used only if it is whole: strict JSON (numbers) or a loadable .npz (arrays), the
same key, a matching hash, and the caller's `valid` check (a physical range, e.g. a mass > 0;
numbers must at least be finite). Anything else (damage, a hand edit, an entry of an older
codesign without a hash) is moved to KIND/corrupt/ with one warning naming it, and the value
is recomputed and stored again."""
from __future__ import annotations

import hashlib
import json
import math
import os
import sys
from pathlib import Path

import numpy as np


def cache_root() -> Path:
    """The cache folder: $CODESIGN_CACHE, else ~/.cache/codesign."""
    return Path(os.environ.get("CODESIGN_CACHE", Path.home() / ".cache" / "codesign"))


def digest(*parts) -> str:
    """A short stable key of some reprs."""
    return hashlib.sha256(repr(parts).encode()).hexdigest()[:24]


def _store(kind: str) -> Path | None:
    d = cache_root() / kind
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None                      # unusable cache: compute without storing
    return d


def _quarantine(path: Path, why: str):
    """Move a bad entry to KIND/corrupt/ (deleted if it cannot be moved) and say so once."""
    aside = path.parent / "corrupt" / path.name
    try:
        aside.parent.mkdir(exist_ok=True)
        os.replace(path, aside)
        where = f"moved to {aside}"
    except OSError:
        path.unlink(missing_ok=True)
        where = "deleted"
    print(f"codesign: warning: cache entry {path} is {why}: {where}; recomputing", file=sys.stderr)


def _arrays_sha256(key: str, arrays: dict) -> str:
    h = hashlib.sha256(key.encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"\0{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _value_sha256(key: str, value: float) -> str:
    return hashlib.sha256(f"{key}\0{value!r}".encode()).hexdigest()


def _holds(valid, x) -> bool:
    try:
        return bool(valid(x))
    except (KeyError, IndexError, ValueError, TypeError, AttributeError):   # a missing array, a wrong shape:
        return False                      # not valid (a NameError in the check is a bug, and raises)


def _reject_constant(name):
    raise ValueError(f"{name} is not JSON")


def _read_arrays(path: Path, key: str, valid):
    """The arrays of an entry, or the phrase saying why they cannot be used."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:              # noqa: BLE001 (any damage means: recompute)
        return None, f"unreadable ({type(exc).__name__})"
    stored = arrays.pop("__sha256__", None)
    if stored is None or str(stored) != _arrays_sha256(key, arrays):
        return None, "without a matching content hash"
    if valid is not None and not _holds(valid, arrays):
        return None, "outside the physical range of its values"
    return arrays, None


def cached_arrays(kind: str, key: str, compute, valid=None) -> dict:
    """compute() -> dict of numpy arrays, stored as KIND/KEY.npz with a content hash and reused
    while the key holds and the hash matches; valid(arrays) -> bool: an extra check on read."""
    d = _store(kind)
    path = None if d is None else d / f"{key}.npz"
    if path is not None and path.exists():
        arrays, why = _read_arrays(path, key, valid)
        if arrays is not None:
            return arrays
        _quarantine(path, why)
    arrays = compute()
    if path is not None:
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.npz")
        try:
            np.savez(tmp, **arrays, __sha256__=np.array(_arrays_sha256(key, arrays)))
            os.replace(tmp, path)
        except OSError:
            tmp.unlink(missing_ok=True)  # full or read-only disk: the result is still good
    return arrays


def _read_value(path: Path, key: str, valid):
    """The value of an entry, or the phrase saying why it cannot be used."""
    try:
        data = json.loads(path.read_text(), parse_constant=_reject_constant)
        value = data["value"]
    except Exception as exc:              # noqa: BLE001
        return None, f"unreadable ({type(exc).__name__})"
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        return None, f"not a finite number ({value!r})"
    if data.get("key") != key or data.get("sha256") != _value_sha256(key, float(value)):
        return None, "without a matching content hash"
    if valid is not None and not _holds(valid, float(value)):
        return None, f"outside the physical range ({value!r})"
    return float(value), None


def cached_value(kind: str, key: str, compute, valid=None) -> float:
    """compute() -> float, stored as KIND/KEY.json with its key and a content hash; valid(value)
    -> bool: the physical range checked on read (values must be finite in any case)."""
    d = _store(kind)
    path = None if d is None else d / f"{key}.json"
    if path is not None and path.exists():
        value, why = _read_value(path, key, valid)
        if value is not None:
            return value
        _quarantine(path, why)
    value = float(compute())
    if path is not None and math.isfinite(value):
        from codesign.infra.atomic import atomic_write
        try:
            atomic_write(path, json.dumps({"key": key, "value": value, "sha256": _value_sha256(key, value)}))
        except OSError:
            pass
    return value
