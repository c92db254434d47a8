"""Constants of the report, its design grids and the sweep points they expand to."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from codesign.metric.workspace import DEFAULT_REGION
from codesign.study.sweep import SweepPoint

TECHS = ("hd", "gen1", "gen2", "gen3")
LABEL = {"hd": "HD", "gen1": "Gen1", "gen2": "Gen2", "gen3": "Gen3"}
# Bounds of the paper, section 2.7: [5, 200] for MR actuators, [50, 160] for HD.
BOUNDS = {"hd": (50.0, 160.0), "gen1": (5.0, 200.0), "gen2": (5.0, 200.0), "gen3": (5.0, 200.0)}
REGION = DEFAULT_REGION            # every sweep point and evaluator of the report
ARM = "ur5e"
REFERENCE_RATIO = 100.0            # the UR5e's own HD ratio, the reference of R_100:1,HD
GRIDS = "grids"                    # one sweep folder for every grid, so coinciding points are shared

FIGURES = ("fig8_global_ratio", "fig9_R_global_ratio", "fig10_reach_map", "fig11_wrist_at_elbow",
           "safe_speed_regions", "reachable_fraction", "distribution_histogram", "distribution_map",
           "sensitivity", "pareto_payload_gen2", "cycle_speed_profile", "cycle_pareto_gen2")
TABLES = ("global_ratio_sweep", "global_ratio_optima", "wrist_sweep", "wrist_optima", "reach_map",
          "reach_optima", "table3_per_joint_ratios", "table4_R_one_vs_six", "safe_speed_regions",
          "reachable_fraction", "distribution_summary", "sensitivity", "sensitivity_summary",
          "paper_comparison", "task_designs", "task_constraints", "pareto_payload", "cycle_designs",
          "cycle_profiles", "cycle_pareto", "timing")
# what section 10 (the task problems and their payload front) writes
TASK_FIGURES = ("pareto_payload_gen2",)
TASK_TABLES = ("task_designs", "task_constraints", "pareto_payload")
# what section 11 (the safe cycle time; ReportGrid.cycle_section) writes
CYCLE_FIGURES = ("cycle_speed_profile", "cycle_pareto_gen2")
CYCLE_TABLES = ("cycle_designs", "cycle_profiles", "cycle_pareto")


@dataclass(frozen=True)
class ReportGrid:
    """Sizes of the design grids (chosen for the time budget; see docs/results.md)."""
    n_global: int = 20                 # global ratio, log-spaced over each technology's bounds
    beyond_factors: tuple = (0.8, 1.25)   # extra points beyond the bounds (x lower, x upper)
    n_wrist: int = 10
    reaches: tuple = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3)   # m
    n_reach_ratios: int = 6            # per technology (HD also gets 100:1, the UR design)
    window_points: int = 3             # sensitivity: points around the default optimum
    window_factor: float = 1.35        # ... from r/f to r*f (clipped to the bounds)
    max_extensions: int = 4
    multistart: int = 2                # per-joint solves (Table 3)
    sensitivity_reach: float = 0.6     # m, reach of the structure-mass-exponent rows
    cycle_grid_points: int | None = None   # cycle section: intervals per path segment (None: each problem's own: 50, the front's 20)
    cycle_codesign: bool = True        # cycle section: also solve the cycle co-design (ReportGrid.multistart starts)
    # cycle section: the bounds of the cycle-time Pareto front, as fractions of HD 100:1's cycle time
    # on the same path and grid, tightest first (the first point gets ReportGrid.multistart starts,
    # each later one a warm start); (): no front
    cycle_front: tuple = (0.88, 0.92, 0.96, 1.0)
    # sections 10 and 11 (the task problems with their payload front, the safe cycle time): the
    # analyses beyond the paper's. Off for --fidelity's preset run, whose comparison page reads the
    # paper's analyses only (`codesign report --out DIR --preset paper` gives the whole report under the preset)
    beyond_paper: bool = True
    # section 11 (the safe cycle time: the cycle co-design, its front and the fixed designs' profiles,
    # most of the report's IPOPT work); off: sections 1 to 10 (`codesign report --no-cycle`). Read
    # only with beyond_paper on
    cycle_section: bool = True

    @property
    def cycle(self) -> bool:
        """True if section 11 runs (beyond_paper and cycle_section)."""
        return self.beyond_paper and self.cycle_section


def ratio_grid(tech, n):
    lo, hi = BOUNDS[tech]
    return np.geomspace(lo, hi, n)


def point(tech, ratio, spec, reach=None, wrist_position=None, readings=(), metrics="all"):
    """One sweep point of the report (its arm and region); metrics: SweepPoint's metric set ("mass"
    for a grid that reads only M_gm)."""
    return SweepPoint(tech, float(ratio), None, None if reach is None else float(reach),
                      None if wrist_position is None else float(wrist_position), REGION, tuple(readings), ARM, spec,
                      metrics=metrics)


def at_bound(tech, ratio, rel=5e-3):
    """'lower'/'upper' when ratio is within rel of that bound of tech, else ''."""
    lo, hi = BOUNDS[tech]
    if ratio <= lo * (1 + rel):
        return "lower"
    if ratio >= hi * (1 - rel):
        return "upper"
    return ""
