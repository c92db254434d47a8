"""Provenance: the versions and the code fingerprint recorded in every result and checkpoint."""
from __future__ import annotations

import hashlib
import os
import platform
import re
import sys
from functools import lru_cache
from pathlib import Path

from codesign import __version__

PACKAGE_ROOT = Path(__file__).resolve().parent.parent

# Packages whose versions change numbers or files; read from the installed distributions, so
# nothing heavy is imported just to record a version.
_DISTRIBUTIONS = ("casadi", "numpy", "scipy", "pandas", "matplotlib")


def versions() -> dict:
    """Versions of codesign, Python and the numerical packages (those installed)."""
    out = {"codesign": __version__, "python": platform.python_version()}
    found = _folder_versions(_DISTRIBUTIONS)
    for d in _DISTRIBUTIONS:
        if d not in found:
            # lazy: importlib.metadata imports the email parser (~15 ms), rarely needed
            from importlib import metadata
            try:
                found[d] = metadata.version(d)
            except metadata.PackageNotFoundError:
                continue
        out[d] = found[d]
    return out


def _normal(name: str) -> str:
    return re.sub(r"[-_.]+", "_", name).lower()


def _folder_versions(names) -> dict:
    """{name: version} of the distributions whose `NAME-VERSION.dist-info` folder (the installed
    wheel layout, whose name states the version) is on sys.path, the first on the path winning
    as in importlib.metadata's search; a distribution not found so is left out."""
    want, found = {_normal(n): n for n in names}, {}
    for entry in sys.path:
        try:
            children = os.listdir(entry or ".")
        except OSError:                   # a zip file or a missing folder on the path
            continue
        for child in children:
            if child.endswith(".dist-info"):
                name, dash, version = child[:-len(".dist-info")].partition("-")
                n = want.get(_normal(name))
                if dash and version and n is not None and n not in found:
                    found[n] = version
        if len(found) == len(want):
            break
    return found


def _package_files(parts):
    """Python sources, C sources and data files of the given subpackages (all: None)."""
    roots = [PACKAGE_ROOT] if parts is None else [PACKAGE_ROOT / p for p in parts]
    files = set()
    for root in roots:
        if root.is_file():
            files.add(root)
            continue
        for pattern in ("**/*.py", "**/*.c", "**/*.toml"):
            files.update(root.glob(pattern))
    # data/problems is the repository's problems/ folder (a symlink in a checkout, copies in
    # a wheel): problem files decide no model number, so they never enter a fingerprint.
    skip = PACKAGE_ROOT / "data" / "problems"
    return sorted(f for f in files if "__pycache__" not in f.parts and not f.is_relative_to(skip))


@lru_cache(maxsize=16)
def code_fingerprint(parts: tuple | None = ("records", "model", "metric", "data"), extra: tuple = ()) -> str:
    """SHA-256 over the package's own files under `parts` (subpackages or files, relative to
    the package), plus `extra` files (e.g. a user's arm file). Computed from the tree, so a
    new module is covered without anyone listing it. The cache's own module is always included:
    its entry format is part of every key (an entry of an older format is then another key,
    not a damaged entry to warn about)."""
    h = hashlib.sha256()
    files = _package_files(parts)
    files += [f for f in _package_files(("infra/cache.py",)) if f not in files]
    for f in files + [Path(e) for e in extra]:
        rel = f.relative_to(PACKAGE_ROOT).as_posix() if f.is_relative_to(PACKAGE_ROOT) else f.name
        h.update(rel.encode())
        h.update(f.read_bytes())
    return h.hexdigest()
