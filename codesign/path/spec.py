"""The `[path]` section of a problem file: a task path, its segments, regions and payload.

Schema (docs/path.md). Joint angles are in `path.unit` ("deg" or "rad", required) and are
converted to rad; every other value is SI. A path is a start pose and a list of segments; each
segment ends at rest at its `to` waypoint, optionally passing through `via` waypoints without
stopping, or moving the tool point on a straight line (`straight = true`, solved by IK). The
arm dwells `dwell_s` seconds at rest at the end of a segment. Each segment names the
ISO/TS 15066 body region that may be hit along it.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from codesign.errors import DataError
from codesign.records.fields import Fields, load_toml

DEFAULT_GRID_POINTS = 100           # grid intervals per segment
DEFAULT_CONVERGENCE_TOLERANCE = 0.01  # relative: cycle time at N and 2N intervals agree to 1 %
UNITS = {"deg": math.pi / 180.0, "rad": 1.0}


@dataclass(frozen=True)
class Segment:
    to: tuple               # rad, the waypoint where the segment ends at rest
    via: tuple              # rad, waypoints passed through without stopping (tuple of tuples)
    straight: bool          # the tool point moves on a straight line between the segment's end poses
    region: str             # ISO/TS 15066 body region (canonical catalogue name)
    dwell_s: float          # s at rest at `to`


@dataclass(frozen=True)
class PathSpec:
    start: tuple                    # rad
    segments: tuple                 # Segment
    grid_points: int                # grid intervals per segment
    payload_kg: float
    payload_inertia_kg_m2: tuple    # principal moments about the payload centre, flange axes
    payload_com_m: tuple            # payload centre from the tool point, flange axes
    max_cycle_time_s: float | None  # the reverse problem's bound on the cycle time (s)
    convergence_tolerance: float    # relative agreement of the time at N and 2N intervals
    source: str = ""                # the file it came from (for messages)

    @property
    def payload(self):
        """(m kg, I 3 x 3 kg m^2, c m) as codesign.model.dynamics takes it."""
        # lazy: numpy ~0.15 s
        import numpy as np
        return self.payload_kg, np.diag(self.payload_inertia_kg_m2), self.payload_com_m

    def with_grid(self, grid_points: int) -> "PathSpec":
        return dataclasses.replace(self, grid_points=int(grid_points))


def _number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _pose(f, key, val, n, factor):
    if not (isinstance(val, list) and len(val) == n and all(_number(x) for x in val)):
        raise DataError(f.source, f._path(key), f"{n} finite joint angles (path.unit)", val)
    return tuple(float(x) * factor for x in val)


def _triple(f, key, default, check, what):
    val = f.raw(key, default)
    if not (isinstance(val, list) and len(val) == 3 and all(_number(x) and check(x) for x in val)):
        raise DataError(f.source, f._path(key), what, val)
    return tuple(float(x) for x in val)


def parse_path(root, path, n: int, catalogue) -> PathSpec | None:
    """The validated [path] table of a problem file (root: its Fields), or None if absent;
    catalogue: the records whose body regions the segments name (the problem's)."""
    if not root.has("path"):
        root.used.add("path")
        return None
    cat = catalogue
    pf = root.sub("path")
    unit = pf.raw("unit", None)
    if unit not in UNITS:
        raise DataError(path, "path.unit", 'the unit of the joint angles: "deg" or "rad"', unit)
    factor = UNITS[unit]
    start = _pose(pf, "start", pf.raw("start"), n, factor)
    grid = pf.number("grid_points", DEFAULT_GRID_POINTS, integer=True)
    if not 4 <= grid <= 5000:
        raise DataError(path, "path.grid_points", "an integer in [4, 5000] (grid intervals per segment)", grid)
    payload = pf.number("payload_kg", 0.0, nonnegative=True)
    inertia = _triple(pf, "payload_inertia_kg_m2", [0.0, 0.0, 0.0], lambda x: x >= 0,
                      "3 principal moments >= 0 (kg m^2, flange axes)")
    com = _triple(pf, "payload_com_m", [0.0, 0.0, 0.0], lambda x: abs(x) <= 10,
                  "3 finite numbers (m, flange axes, |x| <= 10): the payload centre's offset from the tool point")
    bound = pf.number("max_cycle_time_s", None, positive=True)
    tol = pf.number("convergence_tolerance", DEFAULT_CONVERGENCE_TOLERANCE, positive=True)
    if tol >= 1:
        raise DataError(path, "path.convergence_tolerance", "a relative tolerance in (0, 1)", tol)
    segments, prev = [], start
    regions = list(cat.regions)
    for sf in pf.table_list("segments"):
        to = _pose(sf, "to", sf.raw("to"), n, factor)
        via_raw = sf.raw("via", [])
        if not isinstance(via_raw, list):
            raise DataError(path, sf._path("via"), f"a list of waypoints, each {n} joint angles (path.unit)", via_raw)
        via = tuple(_pose(sf, f"via[{i}]", v, n, factor) for i, v in enumerate(via_raw))
        straight = sf.boolean("straight", False)
        if straight and via:
            raise DataError(path, sf._path("via"), "no via waypoints on a straight segment (the tool point's line "
                            "is set by the segment's end poses)", via_raw)
        if straight and n != 6:
            raise DataError(path, sf._path("straight"), "false: straight segments need a 6-joint arm (square IK)",
                            straight)
        region = sf.raw("region", None)
        if not isinstance(region, str) or region.lower() not in {r.lower() for r in regions}:
            raise DataError(path, sf._path("region"), f"an ISO/TS 15066 body region ({', '.join(regions)})", region)
        dwell = sf.number("dwell_s", 0.0, nonnegative=True)
        if max(abs(a - b) for a, b in zip(prev, to)) < 1e-9 and not via:
            raise DataError(path, sf._path("to"), "a waypoint different from the segment's start", sf.raw("to"))
        sf.reject_unknown()
        segments.append(Segment(to, via, straight, cat.region(region).name, float(dwell)))
        prev = to
    if not segments:
        raise DataError(path, "path.segments", "at least one [[path.segments]] table", "none")
    pf.reject_unknown()
    return PathSpec(start, tuple(segments), int(grid), float(payload), inertia, com, bound, float(tol), str(path))


def load_path_file(file, n: int, catalogue) -> PathSpec:
    """The [path] table of a TOML file (a problem file or a file holding only [path]); the
    file's other tables are not read here. catalogue: the records of the segments' regions."""
    file = Path(file)
    root = Fields(load_toml(file), file)
    if not root.has("path"):
        raise DataError(file, "path", "a [path] table (docs/path.md)", "none")
    return parse_path(root, file, n, catalogue)


def check_problem_path(spec, objective, path):
    """A problem's objective and its [path] agree: cycle_time needs a path."""
    if objective.kind == "cycle_time" and spec is None:
        raise DataError(path, "objective.kind", "a [path] section for objective.kind = 'cycle_time' (docs/path.md)",
                        objective.kind)
