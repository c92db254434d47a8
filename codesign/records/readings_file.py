"""Readings files and presets: a `[readings]` table of `Readings` overrides in its own TOML file.

A readings file is what `codesign calibrate` writes (the fitted values) and what
`evaluate`, `solve` and `sweep` accept (`--readings-file FILE`, `--preset NAME`, or
`readings_file = ...` / `preset = ...` under `[parameters]` of a problem file). A preset is
a readings file shipped in `codesign/data/presets/` (`paper.toml`: the calibrated setting
that reproduces the paper's published results, docs/calibration.md).

    [readings]
    structure_share = 0.6          # any field of codesign.records.readings.Readings
    reflected_mass = "orientation_held"
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

from codesign.errors import DataError, InputError
from codesign.records.fields import Fields, load_toml, package_data_path
from codesign.records.readings import DEFAULT_READINGS, ReadingError, Readings, coerce


def presets() -> list:
    """Names of the packaged presets."""
    d = package_data_path("presets")
    return sorted(p.stem for p in d.glob("*.toml")) if d.is_dir() else []


def preset_path(name: str) -> Path:
    p = package_data_path("presets", f"{name}.toml")
    if not p.is_file():
        raise InputError(f"unknown preset {name!r}: expected one of {', '.join(presets()) or '(none)'}")
    return p


def check_reading(key, val, path, dotted):
    """The value of one reading, checked by its rule (codesign.records.readings.coerce), or a
    DataError naming path and key. Used by readings files, presets and problem files'
    [parameters.readings] alike."""
    fields = [f.name for f in dataclasses.fields(Readings)]
    if key not in fields:
        raise DataError(path, dotted, f"a known reading ({', '.join(fields)})", "unknown key")
    try:
        return coerce(key, val)
    except ReadingError as exc:
        raise DataError(path, dotted, exc.expected, val) from None


def load_readings_file(path) -> dict:
    """The overrides (name -> value) of a readings file, validated."""
    path = Path(path)
    root = Fields(load_toml(path), path)
    rf = root.sub("readings")
    out = {key: check_reading(key, val, path, f"readings.{key}") for key, val in rf.table.items()}
    root.reject_unknown({"readings", "source"})
    return out


def base_overrides(preset: str | None = None, readings_file=None) -> dict:
    """Overrides from a preset and/or a readings file (the file's values win)."""
    out = {}
    if preset is not None:
        out.update(load_readings_file(preset_path(preset)))
    if readings_file is not None:
        out.update(load_readings_file(readings_file))
    return out


def resolve(preset=None, readings_file=None, overrides: dict | None = None) -> Readings:
    """Readings: defaults, then the preset, then the readings file, then explicit overrides."""
    return DEFAULT_READINGS.replace(**{**base_overrides(preset, readings_file), **(overrides or {})})


def toml_value(v) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return repr(float(v))


def readings_toml(values: dict, comment: str = "") -> str:
    """Text of a readings file holding `values` (name -> value)."""
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    return head + "[readings]\n" + "".join(f"{k} = {toml_value(v)}\n" for k, v in values.items())
