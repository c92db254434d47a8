"""The design vector: the only code that knows where each design quantity lives in p.

p (SI) = [gear_ratio_1..n (-), torque_1..n (N m), reach_scale (-), wrist_position (-)]

- gear_ratio_j: gearing ratio i of actuator j (clutch, or motor, to output);
- torque_j: the torque joint j's actuator is sized for (T_a,ind follows reading (f));
- reach_scale: factor on every length of the arm; reach (m) = reach_scale x the arm's reach;
- wrist_position: wrist delocalisation, 0 = wrist actuators at the wrist, 1 = at the elbow
  (used only by a model built with a delocalisable wrist).

Works on numbers and on CasADi symbols alike (split, reach_of).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from codesign.errors import InputError
from codesign.records import ranges

# Problem-file variable names -> the block of p they set.
VARIABLE_BLOCKS = {"gear_ratio": "ratios", "gear_ratios": "ratios", "torques": "torques",
                   "reach": "reach", "wrist_position": "wrist_position"}


@dataclass(frozen=True)
class DesignLayout:
    n: int                      # joints
    reach: float                # m, the arm's reach at reach_scale 1
    default_ratio: float        # -, the calibration ratio
    rated_torques: tuple        # N m, the arm's joint torque ratings
    wrist_delocalised: bool = False

    @property
    def size(self) -> int:
        return 2 * self.n + 2

    @property
    def names(self) -> list:
        n = self.n
        return ([f"gear_ratio_{j}" for j in range(1, n + 1)] + [f"torque_{j}" for j in range(1, n + 1)]
                + ["reach_scale", "wrist_position"])

    # ---- indices ------------------------------------------------------------------
    @property
    def ratios(self) -> slice:
        return slice(0, self.n)

    @property
    def torques(self) -> slice:
        return slice(self.n, 2 * self.n)

    @property
    def reach_index(self) -> int:
        return 2 * self.n

    @property
    def wrist_index(self) -> int:
        return 2 * self.n + 1

    def split(self, p):
        """(ratios, torques, reach_scale, wrist_position) of p (numbers or symbols)."""
        n = self.n
        return p[0:n], p[n:2 * n], p[2 * n], p[2 * n + 1]

    def scale_of(self, reach_m: float) -> float:
        """reach_scale (-) of a reach in m."""
        return reach_m / self.reach

    def reach_of(self, p):
        """Reach (m) of design p."""
        return p[self.reach_index] * self.reach

    def entry(self, variable: str, k: int = 0):
        """Where a problem variable's k-th value goes in p and the factor from its SI value:
        p[indices] = factor * value. A global gear_ratio fills every ratio slot."""
        block = VARIABLE_BLOCKS.get(variable)
        if block == "ratios":
            return (list(range(self.n)) if variable == "gear_ratio" else [k]), 1.0
        if block == "torques":
            return [self.n + k], 1.0
        if block == "reach":
            return [self.reach_index], 1.0 / self.reach
        if block == "wrist_position":
            return [self.wrist_index], 1.0
        raise InputError(f"variable: expected one of {', '.join(VARIABLE_BLOCKS)}, got {variable!r}")

    # ---- numeric designs ------------------------------------------------------------
    def pack(self, ratio=None, ratios=None, torques=None, reach_scale=None, reach=None,
             wrist_position=None) -> np.ndarray:
        """Numeric design vector. ratio: one ratio for all joints, or ratios: one per joint (-);
        torques: N m per joint (default: the rated torques); reach (m) or reach_scale (-),
        default the arm's own; wrist_position in [0, 1] (default 1 if delocalised, else 0)."""
        n = self.n
        if reach is not None and reach_scale is not None:
            raise InputError("reach: give reach (m) or reach_scale (-), not both")
        if reach is not None:
            if not _finite_positive(reach):
                raise InputError(f"reach: expected a finite number > 0 (m), got {reach!r}")
            ranges.check("reach", reach)
            reach_scale = self.scale_of(float(reach))
        reach_scale = 1.0 if reach_scale is None else reach_scale
        if ratios is None:
            ratios = [ratio if ratio is not None else self.default_ratio] * n
        torques = list(self.rated_torques) if torques is None else list(torques)
        if wrist_position is None:
            wrist_position = 1.0 if self.wrist_delocalised else 0.0
        for key, v in {"ratios": list(ratios), "torques": torques}.items():
            if len(v) != n:
                raise InputError(f"{key}: expected {n} values, got {len(v)}")
            for x in v:
                if not _finite_positive(x):
                    raise InputError(f"{key}: expected finite numbers > 0, got {x!r}")
                ranges.check(key, x)
        if not _finite_positive(reach_scale):
            raise InputError(f"reach_scale: expected a finite number > 0, got {reach_scale!r}")
        ranges.check("reach_scale", reach_scale)
        if not (isinstance(wrist_position, (int, float, np.floating)) and 0.0 <= wrist_position <= 1.0):
            raise InputError(f"wrist_position: expected a number in [0, 1], got {wrist_position!r}")
        return np.array(list(ratios) + torques + [reach_scale, wrist_position], dtype=float)

    def describe(self, p) -> dict:
        """The JSON 'design' record of a numeric p (units in the key names)."""
        p = np.asarray(p, dtype=float)
        return {"gear_ratios": p[self.ratios].tolist(), "torques_N_m": p[self.torques].tolist(),
                "reach_m": float(self.reach_of(p)), "reach_scale": float(p[self.reach_index]),
                "wrist_at_elbow": bool(self.wrist_delocalised), "wrist_position": float(p[self.wrist_index])}


def _finite_positive(x) -> bool:
    try:
        return not isinstance(x, bool) and math.isfinite(float(x)) and float(x) > 0
    except (TypeError, ValueError):
        return False
