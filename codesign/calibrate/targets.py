"""The model's value of each calibration target for one set of readings.

M_gm and R_100_HD (Eq 54) use the compiled workspace evaluator on the problem's pose
sample, with the exact median or (`smoothing` > 0, what the fit uses) the smooth median of
codesign.metric.smoothing: the exact median is piecewise smooth in the readings (poses swap
places), which would leave kinks in the least-squares objective; a target "at the optimal ratio" is an inner, bounded 1-D minimisation of M_gm over
the global gearing ratio (a log-spaced grid, then Brent's method in log ratio around the
grid minimum); a measured reflected mass is the direct symbolic model at one pose. Every model
reads the problem's catalogue (CalibrationProblem.catalogue: the packaged records merged with the
file's `catalogue` files).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize_scalar

from codesign.metric.evaluator import WorkspaceEvaluator
from codesign.metric.smoothing import smooth_median
from codesign.metric.evaluator_cache import load_sample
from codesign.model.arm_model import ArmModel
from codesign.records.arm import load_arm
from codesign.records.readings import Readings

GRID_POINTS = 9            # coarse log-spaced grid of the inner minimisation
XATOL = 1e-3               # Brent tolerance in log(ratio): M_gm is flat at its minimum


class TargetModel:
    """Evaluates every target of a problem for given readings (evaluators cached per readings)."""

    def __init__(self, problem, smoothing: float = 0.0):
        self.problem = problem
        self.smoothing = smoothing          # relative band of the smooth median; 0: exact median
        self.arm = load_arm(problem.arm)
        self.catalogue = problem.catalogue
        self.sample = load_sample(self.arm, problem.sample)
        self._evs = {}
        self._readings = None
        self.n_evaluations = 0

    def evaluator(self, readings: Readings, techs: tuple, wrist: bool) -> WorkspaceEvaluator:
        if readings != self._readings:
            self._evs, self._readings = {}, readings      # a new parameter set: new models
        key = (techs, wrist)
        if key not in self._evs:
            model = ArmModel(self.arm, techs, readings, wrist, catalogue=self.catalogue)
            self._evs[key] = WorkspaceEvaluator(model, self.sample)
        return self._evs[key]

    def median(self, x):
        return float(smooth_median(x, self.smoothing)[0]) if self.smoothing > 0 else float(np.median(x))

    def reference(self, readings):
        ev = self.evaluator(readings, (self.arm.calibration_technology,) * self.arm.n, False)
        return self.median(ev.masses(ev.model.design()))

    def optimum(self, readings, target):
        """(ratio, M_gm kg) minimising M_gm over the global ratio within the target's bounds."""
        wrist = target.wrist_position is not None
        ev = self.evaluator(readings, target.technologies, wrist)
        lay = ev.model.layout

        def M(x):
            p = lay.pack(ratio=math.exp(x), reach=target.reach, wrist_position=target.wrist_position)
            return self.median(ev.masses(p))

        lo, hi = (math.log(b) for b in target.ratio_bounds)
        xs = np.linspace(lo, hi, GRID_POINTS)
        ys = [M(x) for x in xs]
        k = int(np.argmin(ys))
        a, b = xs[max(k - 1, 0)], xs[min(k + 1, GRID_POINTS - 1)]
        r = minimize_scalar(M, bounds=(a, b), method="bounded", options={"xatol": XATOL})
        x, y = (r.x, float(r.fun)) if r.fun <= ys[k] else (xs[k], ys[k])
        return math.exp(x), y

    def values(self, readings: Readings) -> list:
        """Per target: (model value in the target's unit, detail dict)."""
        self.n_evaluations += 1
        out = []
        M_ref = None
        for t in self.problem.targets:
            if t.quantity == "reflected_mass_kg":
                m = ArmModel(self.arm, t.technologies, readings, t.wrist_position is not None,
                             catalogue=self.catalogue)
                p = m.layout.pack(ratios=t.ratios, reach=t.reach, wrist_position=t.wrist_position)
                v = float(m.f_m_max(t.q, p)) if t.u is None else float(m.f_m_dir(t.q, p, t.u))
                out.append((v, {}))
                continue
            if t.at == "optimal_ratio":
                ratio, M = self.optimum(readings, t)
                detail = {"ratio_opt": ratio, "M_gm_kg": M}
            else:
                ev = self.evaluator(readings, t.technologies, t.wrist_position is not None)
                p = ev.model.layout.pack(ratios=t.ratios, reach=t.reach, wrist_position=t.wrist_position)
                M = self.median(ev.masses(p))
                detail = {"M_gm_kg": M}
            if t.quantity == "M_gm_kg":
                out.append((M, detail))
            else:
                M_ref = self.reference(readings) if M_ref is None else M_ref
                detail["M_gm_reference_kg"] = M_ref
                out.append((M_ref / M, detail))        # Eq 54
        return out
