"""Reading TOML data files with field-level validation.

`Fields` wraps one table of a file and hands out typed values; every failure raises
DataError naming the file and the dotted path of the field.
"""
from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path

from codesign.errors import DataError


def package_data_path(*parts: str) -> Path:
    """Path of a file shipped in codesign/data."""
    return Path(str(resources.files("codesign").joinpath("data", *parts)))


def load_toml(path, what: str = "TOML file") -> dict:
    """The TOML document of a file, read with a size limit (codesign.infra.files; a UTF-8 BOM
    is accepted); DataError naming the file otherwise."""
    # lazy: not loaded by --help (+2 modules)
    from codesign.infra.files import read_input_text
    path = Path(path)
    text = read_input_text(path, what)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise DataError(path, "<file>", "valid TOML", str(exc)) from None


class Fields:
    """Typed access to one table of a TOML document."""

    def __init__(self, table, source, prefix=""):
        if not isinstance(table, dict):
            raise DataError(source, prefix or "<root>", "a table", table)
        self.table, self.source, self.prefix = table, source, prefix
        self.used: set[str] = set()

    def _path(self, key):
        return f"{self.prefix}.{key}" if self.prefix else key

    def has(self, key):
        return key in self.table

    def raw(self, key, default=...):
        self.used.add(key)
        if key not in self.table:
            if default is ...:
                raise DataError(self.source, self._path(key), "a value (missing)")
            return default
        return self.table[key]

    def number(self, key, default=..., *, positive=False, nonnegative=False, allow_inf=False, integer=False):
        val = self.raw(key, default)
        if key not in self.table and default is not ...:
            return default
        what = "an integer" if integer else "a number"
        if isinstance(val, bool) or not isinstance(val, (int, float)):
            raise DataError(self.source, self._path(key), what, val)
        if integer and not isinstance(val, int):
            raise DataError(self.source, self._path(key), what, val)
        if math.isnan(val) or (math.isinf(val) and not allow_inf):
            raise DataError(self.source, self._path(key), f"{what} that is finite", val)
        if positive and not val > 0:
            raise DataError(self.source, self._path(key), f"{what} > 0", val)
        if nonnegative and not val >= 0:
            raise DataError(self.source, self._path(key), f"{what} >= 0", val)
        return float(val) if not integer else int(val)

    def string(self, key, default=..., choices=None):
        val = self.raw(key, default)
        if not isinstance(val, str):
            raise DataError(self.source, self._path(key), "a string", val)
        if choices is not None and val not in choices:
            raise DataError(self.source, self._path(key), f"one of {sorted(choices)}", val)
        return val

    def boolean(self, key, default=...):
        val = self.raw(key, default)
        if not isinstance(val, bool):
            raise DataError(self.source, self._path(key), "true or false", val)
        return val

    def vector(self, key, n=3, default=...):
        val = self.raw(key, default)
        if key not in self.table and default is not ...:
            return default
        ok = isinstance(val, list) and len(val) == n and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in val)
        if not ok:
            raise DataError(self.source, self._path(key), f"a list of {n} finite numbers", val)
        return tuple(float(v) for v in val)

    def sub(self, key, default=...):
        val = self.raw(key, default)
        return Fields(val, self.source, self._path(key))

    def table_list(self, key, n=None):
        val = self.raw(key)
        if not isinstance(val, list) or not all(isinstance(v, dict) for v in val):
            raise DataError(self.source, self._path(key), "an array of tables", val)
        if n is not None and len(val) != n:
            raise DataError(self.source, self._path(key), f"{n} entries", f"{len(val)} entries")
        return [Fields(v, self.source, f"{self._path(key)}[{i}]") for i, v in enumerate(val)]

    def reject_unknown(self, allowed=None):
        """Raise on keys that were never read (or are not in `allowed`)."""
        allowed = set(allowed) if allowed is not None else self.used
        for key in self.table:
            if key not in allowed:
                raise DataError(self.source, self._path(key), f"a known key ({', '.join(sorted(allowed))})",
                                "unknown key")
