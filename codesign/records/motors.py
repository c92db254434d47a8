"""Motor records (codesign/data/motors.toml): speeds in rad/s, power in W."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import DataError
from .fields import Fields, load_toml, package_data_path


@dataclass(frozen=True)
class Motor:
    name: str
    description: str
    max_speed: float      # rad/s
    base_speed: float     # rad/s
    max_power: float      # W
    source: str
    assumption: bool
    note: str


def parse_motor(name: str, f: Fields, path) -> Motor:
    """One [motors.NAME] table (schema: docs/data-files.md)."""
    m = Motor(name, f.string("description", ""), f.number("max_speed", positive=True),
              f.number("base_speed", positive=True), f.number("max_power", positive=True),
              f.string("source"), f.boolean("assumption", False), f.string("note", ""))
    if m.base_speed > m.max_speed:
        raise DataError(path, f"motors.{name}.base_speed", f"<= max_speed ({m.max_speed})", m.base_speed)
    f.reject_unknown()
    return m


def load_motors(path: str | Path | None = None) -> dict:
    path = Path(path) if path is not None else package_data_path("motors.toml")
    root = Fields(load_toml(path), path)
    mf = root.sub("motors")
    out = {name: parse_motor(name, mf.sub(name), path) for name in mf.table}
    root.reject_unknown()
    return out
