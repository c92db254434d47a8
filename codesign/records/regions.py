"""ISO/TS 15066 Annex A body-region records (codesign/data/iso_ts_15066.toml).

k in N/m, m_H in kg, forces in N.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .fields import Fields, load_toml, package_data_path

# The region the paper's results use (its test bench: a 0.6 kg mass on a 75 N/mm spring).
DEFAULT_REGION = "hands_and_fingers"


@dataclass(frozen=True)
class BodyRegion:
    name: str
    k: float                  # N/m
    m_H: float                # kg
    F_quasi_static: float     # N
    F_transient: float | None # N (None: the standard permits no transient contact)

    def force_limit(self, contact: str) -> float:
        """Permissible force (N). Transient contact where none is given falls back to quasi-static."""
        if contact == "transient" and self.F_transient is not None:
            return self.F_transient
        return self.F_quasi_static


def parse_region(name: str, f: Fields) -> BodyRegion:
    """One [regions.NAME] table (schema: docs/data-files.md)."""
    reg = BodyRegion(name, f.number("k", positive=True), f.number("m_H", positive=True),
                     f.number("F_quasi_static", positive=True), f.number("F_transient", None, positive=True))
    f.reject_unknown()
    return reg


def load_regions(path: str | Path | None = None) -> dict:
    path = Path(path) if path is not None else package_data_path("iso_ts_15066.toml")
    root = Fields(load_toml(path), path)
    root.string("source", "")
    rf = root.sub("regions")
    regs = {name: parse_region(name, rf.sub(name)) for name in rf.table}
    root.reject_unknown()
    return regs
