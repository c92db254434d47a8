"""Pareto fronts of a task problem: the objective against one task requirement, point by point.

An epsilon-constraint sweep: the requirement (a `[task]` field: payload_kg,
acceleration_m_s2, speed_m_s or reach_m; or the `[path]` bound max_cycle_time_s) is fixed at each value in turn, which makes it a
constraint of the solve, and the problem is solved for the best objective. The first
point uses the problem's multistart; every later point starts from the previous optimum
(one start, warm along the front), and falls back to the problem's own starts if that
start does not converge. Each point's result goes to OUT/point_KK/ (the solve's
usual files) and the front to OUT/pareto.csv, pareto.json and pareto.png after every
point; a rerun with the same problem, quantity, values and sample reuses the points it
finds (resumable, like sweeps). OUT is checked before any work and may hold only these
files; once a front is complete, point folders of an earlier, longer front are deleted.
"""
from __future__ import annotations

import csv
import dataclasses
import io
import json
import re
import shutil

import numpy as np

from codesign.errors import InputError
from codesign.infra.atomic import atomic_write
from codesign.infra.provenance import code_fingerprint
from codesign.infra.transaction import check_writable
from codesign.metric.evaluator_cache import load_sample
from codesign.problem.task import check_requirement
from codesign.records.quantities import check_values as distinct
from codesign.solve.ipopt import CONVERGED
from codesign.solve.multistart import solve

QUANTITIES = {"payload_kg": "kg", "acceleration_m_s2": "m/s^2", "speed_m_s": "m/s", "reach_m": "m",
              "max_cycle_time_s": "s"}
PATH_QUANTITIES = ("max_cycle_time_s",)          # fields of [path] (codesign.path.spec), the others of [task]


def _with_value(problem, quantity, value, initial=None, multistart=None):
    section = "task_path" if quantity in PATH_QUANTITIES else "task"
    changed = {section: dataclasses.replace(getattr(problem, section), **{quantity: float(value)})}
    variables = problem.variables
    if initial is not None:                       # warm start: the previous optimum, inside the bounds
        pos, out = 0, []
        for v in variables:
            x0 = np.clip(np.asarray(initial[pos:pos + v.size], dtype=float), v.lower, v.upper)
            if quantity == "reach_m" and v.name == "reach":
                x0 = np.maximum(x0, float(value))
            x0.setflags(write=False)
            out.append(dataclasses.replace(v, initial=x0))
            pos += v.size
        variables = tuple(out)
    solver = problem.solver if multistart is None else dataclasses.replace(problem.solver, multistart=multistart)
    return dataclasses.replace(problem, variables=variables, solver=solver, **changed)


def check_values(problem, quantity, values, option="--values") -> list:
    """The front's values as floats, each checked as the problem's own [task] requirement is
    (codesign.problem.task.check_requirement: finite, in range, a reach the design can
    have), none twice; an InputError names `option`."""
    vals = distinct(quantity, values, option)
    return [check_requirement(quantity, v, problem.variables, problem.fixed, problem.arm, option=option)
            for v in vals]


def owned(name: str) -> bool:
    """The names a front folder holds (anything else in --out is refused, not overwritten)."""
    return (name in ("pareto.csv", "pareto.json", "pareto.png", "pareto.tmp.png")
            or re.fullmatch(r"\.?point_\d\d(\..*)?", name) is not None)


def trace(problem, quantity, values, out_dir, progress=print, figures=True) -> list:
    """Solve `problem` at each value of the task requirement `quantity`; returns the front's rows.
    values: checked by check_values; out_dir: checked writable (and free of foreign files) first;
    figures: the front's pareto.png and each point's distribution.png (False: neither, and an
    earlier run's pareto.png is removed; the report draws its own)."""
    if quantity not in QUANTITIES:
        raise InputError(f"--quantity: expected one of {', '.join(QUANTITIES)}, got {quantity!r}")
    section = "[path]" if quantity in PATH_QUANTITIES else "[task]"
    if (problem.task_path if quantity in PATH_QUANTITIES else problem.task) is None:
        raise InputError(f"{problem.path}: pareto of {quantity} needs a {section} section (the swept requirement "
                         f"lives there)")
    values = check_values(problem, quantity, values)
    out = check_writable(out_dir, owned=owned)           # before any work (nothing sampled or solved)
    out.mkdir(parents=True, exist_ok=True)
    sample = load_sample(problem.arm, problem.sample)     # sampling.draw's poses, kept in the cache
    rows, x_prev = [], None
    code_path = ("path",) if problem.task_path is not None else ()     # the profile's code is in the solve too
    for k, value in enumerate(values):
        prob = _with_value(problem, quantity, value, x_prev, None if x_prev is None else 1)
        pdir = out / f"point_{k:02d}"
        # a point is reused only for the same problem, requirement, sample, readings and code
        key = {"problem_sha256": problem.sha256, "quantity": quantity, "value": float(value),
               "sample": problem.sample.key(), "warm": x_prev is not None,
               "readings": problem.readings.as_dict(),
               "code": code_fingerprint(("records", "model", "metric", "data", "solve", "problem") + code_path)}
        if problem.task_path is not None:          # a caller may change the file's grid (the report does)
            key["path_grid_points"] = problem.task_path.grid_points
        res = None
        if (pdir / "pareto_key.json").exists() and (pdir / "result.json").exists():
            try:
                if json.loads((pdir / "pareto_key.json").read_text()) == key:
                    res = json.loads((pdir / "result.json").read_text())
                    progress(f"{quantity} = {value:g}: reused {pdir}/result.json")
            except json.JSONDecodeError:
                res = None
        if res is None:
            progress(f"{quantity} = {value:g} {QUANTITIES[quantity]}")
            res = solve(prob, pdir, progress=progress, sample=sample, figure=figures).as_dict()
            if x_prev is not None and res["status"] != CONVERGED:
                # a warm start can stall where the active set changes: the problem's own starts instead
                progress(f"{quantity} = {value:g}: the warm start ended {res['status']}; "
                         f"{problem.solver.multistart} cold starts")
                res = solve(_with_value(problem, quantity, value), pdir, progress=progress, sample=sample,
                            figure=figures).as_dict()
            atomic_write(pdir / "pareto_key.json", json.dumps(key))
        row = {quantity: float(value), "status": res["status"], "objective": res["objective"],
               "objective_kind": res["objective_kind"], "objective_unit": res["objective_unit"]}
        if res["status"] == CONVERGED:
            m, e = res["metrics"], res.get("explanation") or {}
            row.update({"M_gm_kg": m["M_gm_kg"], "safe_speed_m_s": m.get("safe_speed_m_s"),
                        "reachable_fraction": m.get("reachable_fraction"),
                        "median_achievable_safe_speed_m_s": m.get("median_achievable_safe_speed_m_s"),
                        "total_arm_mass_kg": e.get("total_arm_mass_kg"),
                        "actuator_mass_kg": e.get("actuator_mass_kg"), "cycle_time_s": m.get("cycle_time_s"),
                        "design": res["design"]})
            x_prev = np.concatenate([np.atleast_1d(np.asarray(v, dtype=float)) for v in res["design"].values()])
        rows.append(row)
        _marginal_prices(rows, quantity)
        _write(out, quantity, rows, problem, figures)
    _remove_stale_points(out, len(rows))
    return rows


def _remove_stale_points(out, n: int):
    """Delete point_KK/ folders of an earlier, longer front in `out` (K >= n), once the new front
    is complete: pareto.csv/json then describe every point folder beside them."""
    for d in out.iterdir():
        m = re.fullmatch(r"point_(\d\d)", d.name)
        if m and int(m.group(1)) >= n and d.is_dir():
            shutil.rmtree(d)


def _marginal_prices(rows, quantity):
    """The objective's change per unit of the requirement along the front (its unit per the
    requirement's): central differences between converged neighbours, one-sided at the ends.
    A designer's "1 kg more payload costs ..."; None where a neighbour did not converge."""
    for k, r in enumerate(rows):
        r["objective_per_unit"] = None
        if r["status"] != CONVERGED:
            continue
        nb = [i for i in (k - 1, k + 1) if 0 <= i < len(rows) and rows[i]["status"] == CONVERGED]
        if not nb:
            continue
        a, b = min(nb + [k]), max(nb + [k])
        dx = rows[b][quantity] - rows[a][quantity]
        if dx != 0:
            r["objective_per_unit"] = (rows[b]["objective"] - rows[a]["objective"]) / dx


def _write(out, quantity, rows, problem, figure=True):
    """pareto.csv, pareto.json and (figure) pareto.png of the front so far; without the figure an
    earlier run's is removed, so the folder never mixes two runs."""
    cols = [quantity, "status", "objective", "objective_unit", "objective_per_unit", "M_gm_kg", "safe_speed_m_s",
            "reachable_fraction",
            "median_achievable_safe_speed_m_s", "total_arm_mass_kg", "actuator_mass_kg", "cycle_time_s"]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(cols)
    for r in rows:
        w.writerow([r.get(c, "") for c in cols])
    atomic_write(out / "pareto.csv", buf.getvalue())
    atomic_write(out / "pareto.json", json.dumps({"problem": problem.name, "problem_file": str(problem.path),
                                                  "problem_sha256": problem.sha256, "quantity": quantity,
                                                  "unit": QUANTITIES[quantity], "points": rows},
                                                 indent=2, default=float))
    ok = [r for r in rows if r["status"] == CONVERGED]
    if not figure:
        (out / "pareto.png").unlink(missing_ok=True)
    elif ok:
        # lazy: matplotlib ~0.2 s, only for figures
        import matplotlib
        matplotlib.use("Agg")
        # lazy: matplotlib.pyplot ~0.5 s, only for figures
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(5.5, 3.8))
        y = [r["objective"] for r in ok]
        ax.plot([r[quantity] for r in ok], y, "o-")
        ax.set_xlabel(f"{quantity} ({QUANTITIES[quantity]})")
        ax.set_ylabel(f"{ok[0]['objective_kind']} ({ok[0]['objective_unit']})")
        relative_axis(ax, y, y[0], f"change from {quantity} = {ok[0][quantity]:g} (%)")
        ax.set_title(problem.name)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        tmp = out / "pareto.tmp.png"
        fig.savefig(tmp, dpi=120)
        plt.close(fig)
        tmp.replace(out / "pareto.png")


MIN_RELATIVE_SPAN = 0.10     # a front's value axis spans at least 10 % of its values' magnitude


def context_limits(values, min_span=MIN_RELATIVE_SPAN) -> tuple:
    """(low, high) of a value axis that holds `values` and spans at least `min_span` of their
    magnitude, centred on them: a 0.8 % change then looks like 0.8 %, not like a cliff."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    lo, hi = float(v.min()), float(v.max())
    span = max(hi - lo, min_span * float(np.abs(v).max()))
    pad = (span - (hi - lo)) / 2 + 0.05 * span
    return lo - pad, hi + pad


def relative_axis(ax, values, reference, label, extra=()):
    """Context limits on ax's value axis (holding `values` and `extra`, e.g. a baseline), and a
    right-hand axis of the change relative to `reference` (%)."""
    ax.set_ylim(*context_limits(list(values) + list(extra)))
    if reference:
        sec = ax.secondary_yaxis("right", functions=(lambda y: 100 * (y / reference - 1),
                                                      lambda r: reference * (1 + r / 100)))
        sec.set_ylabel(label)
