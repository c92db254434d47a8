"""Optima on ratio curves: parabolic refinement of a grid, Brent on the exact median, a rerun memo."""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np

from codesign.infra.atomic import atomic_write


def parabolic_min(r, M):
    """Minimum of M(r) from a sorted grid, without new evaluations: the parabola in log r through
    the grid minimum and its neighbours (the first or last three points when the minimum is at
    an end), its vertex kept inside the cells next to the grid minimum. Returns (r, M, where):
    where is 'interior', or 'lower edge'/'upper edge' when the estimate is the first/last point."""
    r, M = np.asarray(r, float), np.asarray(M, float)
    k, n = int(np.argmin(M)), len(r)
    if n < 3:
        return float(r[k]), float(M[k]), "lower edge" if k == 0 else "upper edge"
    j = min(max(k - 1, 0), n - 3)
    x = np.log(r[j:j + 3])
    a, b, c = np.polyfit(x, M[j:j + 3], 2)
    lo_x, hi_x = np.log(r[max(k - 1, 0)]), np.log(r[min(k + 1, n - 1)])
    xv = float(np.clip(-b / (2 * a), lo_x, hi_x)) if a > 0 else float(np.log(r[k]))
    Mv = a * xv * xv + b * xv + c
    if a <= 0 or Mv >= M[k]:
        xv, Mv = float(np.log(r[k])), float(M[k])
    if np.isclose(xv, np.log(r[0]), rtol=0, atol=1e-12):
        return float(r[0]), float(Mv), "lower edge"
    if np.isclose(xv, np.log(r[-1]), rtol=0, atol=1e-12):
        return float(r[-1]), float(Mv), "upper edge"
    return float(np.exp(xv)), float(Mv), "interior"


def refine_optimum(ev, r, M, wrist=False, xatol=1e-4):
    """Grid minimum of a global-ratio curve refined by bounded Brent on the exact median.

    r, M: the sweep's in-bounds grid (sorted). Brent runs in log r over the two grid cells
    around the grid minimum; the result is the better of Brent's point and the grid point
    (both evaluated with the same program), so it is never worse than any grid value.
    Returns dict(ratio, M_gm_kg, nfev, source)."""
    # lazy: scipy.optimize ~0.5 s
    from scipy.optimize import minimize_scalar
    model = ev.model
    wp = 1.0 if wrist else None

    def f(x):
        return float(np.median(ev.masses(model.design(ratio=float(np.exp(x)), wrist_position=wp))))

    r = np.asarray(r, float)
    k = int(np.argmin(M))
    a, b = np.log(r[max(k - 1, 0)]), np.log(r[min(k + 1, len(r) - 1)])
    res = minimize_scalar(f, bounds=(a, b), method="bounded", options={"xatol": xatol})
    f_grid = f(np.log(r[k]))
    if res.fun < f_grid:
        return {"ratio": float(np.exp(res.x)), "M_gm_kg": float(res.fun), "nfev": int(res.nfev) + 1,
                "source": "Brent"}
    return {"ratio": float(r[k]), "M_gm_kg": f_grid, "nfev": int(res.nfev) + 1, "source": "grid"}


def cached_json(path: Path, key, compute):
    """compute() once per key; the result is kept in a JSON file for reruns."""
    try:
        data = json.loads(path.read_text()) if path.exists() else {}
    except (OSError, UnicodeDecodeError, ValueError) as exc:     # a damaged cache: set aside, recompute
        print(f"codesign: warning: {path} is unreadable ({exc.__class__.__name__}): moved to {path}.corrupt; "
              f"recomputing", file=sys.stderr)
        os.replace(path, path.with_name(path.name + ".corrupt"))
        data = {}
    k = json.dumps(key, sort_keys=True, default=str)
    if k not in data:
        data[k] = compute()
        atomic_write(path, json.dumps(data, indent=1))
    return data[k]


def curve_optimum(ctx, curve, tech, d, wrist=False):
    """Refined optimum of one curve (sorted sweep rows d) and the sweep metrics there, computed
    with this process's evaluator; kept in OUT/sweeps/refinements.json for reruns."""
    key = {"curve": curve, "tech": tech, "sample": ctx.spec.key(), "keys": list(d.key)}

    def compute():
        ev = ctx.evaluator(tech, wrist)
        r = refine_optimum(ev, d.ratio.values, d.M_gm_kg.values, wrist=wrist)
        p = ev.model.design(ratio=r["ratio"], wrist_position=1.0 if wrist else None)
        return {"refine": r, "metrics": ctx.point_metrics(ev, p, float(d.M_gm_reference_kg.iloc[0]))}
    return cached_json(ctx.out / "sweeps" / "refinements.json", key, compute)
