"""Where codesign keeps compiled artefacts and reusable data ($CODESIGN_CACHE), and a small
keyed store for arrays and numbers that are costly to recompute (pose samples, reference
metrics). Entries are written atomically; an unreadable entry is recomputed, never trusted."""
from __future__ import annotations

import hashlib
import json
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


def _warn(path, exc):
    print(f"codesign: warning: cache entry {path} is unreadable ({type(exc).__name__}); recomputing",
          file=sys.stderr)


def cached_arrays(kind: str, key: str, compute) -> dict:
    """compute() -> dict of numpy arrays, stored as KIND/KEY.npz and reused while the key holds."""
    d = _store(kind)
    path = None if d is None else d / f"{key}.npz"
    if path is not None and path.exists():
        try:
            with np.load(path, allow_pickle=False) as z:
                return {k: z[k] for k in z.files}
        except Exception as exc:          # noqa: BLE001 (any damage means: recompute)
            _warn(path, exc)
    arrays = compute()
    if path is not None:
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.npz")
        try:
            np.savez(tmp, **arrays)
            os.replace(tmp, path)
        except OSError:
            tmp.unlink(missing_ok=True)  # full or read-only disk: the result is still good
    return arrays


def cached_value(kind: str, key: str, compute) -> float:
    """compute() -> float, stored as KIND/KEY.json."""
    d = _store(kind)
    path = None if d is None else d / f"{key}.json"
    if path is not None and path.exists():
        try:
            return float(json.loads(path.read_text())["value"])
        except Exception as exc:          # noqa: BLE001
            _warn(path, exc)
    value = float(compute())
    if path is not None:
        from codesign.infra.atomic import atomic_write
        try:
            atomic_write(path, json.dumps({"value": value}))
        except OSError:
            pass
    return value
