"""Pareto fronts of a task problem: the objective against one task requirement, point by point.

An epsilon-constraint sweep: the requirement (a `[task]` field: payload_kg,
acceleration_m_s2, speed_m_s or reach_m; or the `[path]` bound max_cycle_time_s) is fixed at each value in turn, which makes it a
constraint of the solve, and the problem is solved for the best objective. The first
point uses the problem's multistart; every later point starts from the previous optimum
(one start, warm along the front), and falls back to the problem's own starts if that
start does not converge. A caller that has already solved the problem at one of the values
(the report: the task problem at its own payload) passes it as the anchor: that point is
taken as solved and the front runs outward from it, warm in both directions. Each point's result goes to OUT/point_KK/ (the solve's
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
from codesign.infra import jsonio
from codesign.infra.atomic import atomic_write
from codesign.infra.provenance import code_fingerprint
from codesign.infra.transaction import check_writable, output_transaction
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


def trace(problem, quantity, values, out_dir, progress=print, figures=True, anchor=None) -> list:
    """Solve `problem` at each value of the task requirement `quantity`; returns the front's rows.
    values: checked by check_values; out_dir: checked writable (and free of foreign files) first;
    figures: the front's pareto.png and each point's distribution.png (False: neither, and an
    earlier run's pareto.png is removed; the report draws its own).
    anchor: (value, result) of a point the caller has already solved (`result`: the result.json
    record of `problem` itself at that value of `quantity`, e.g. with more starts than a front
    point gets): if it converged and value is one of `values`, it is that point's result, and the
    front runs outward from it (the values after it, each warm from the one before; then those
    before it, each warm from the one after), so no point needs the problem's cold starts;
    (value, result, warm_state): with that solve's SolveResult.warm_state() (a solve in this
    process), the anchor's two neighbours start from its primal-dual point too, as every later point
    does from its neighbour's."""
    if quantity not in QUANTITIES:
        raise InputError(f"--quantity: expected one of {', '.join(QUANTITIES)}, got {quantity!r}")
    section = "[path]" if quantity in PATH_QUANTITIES else "[task]"
    if (problem.task_path if quantity in PATH_QUANTITIES else problem.task) is None:
        raise InputError(f"{problem.path}: pareto of {quantity} needs a {section} section (the swept requirement "
                         f"lives there)")
    values = check_values(problem, quantity, values)
    a = _anchor_index(problem, quantity, values, anchor)
    if anchor is not None and a is None:
        progress(f"{quantity} = {float(anchor[0]):g}: the given solve is not used (status "
                 f"{anchor[1].get('status')!r}, or not a value of the front); every point is solved")
    out = check_writable(out_dir, owned=owned)           # before any work (nothing sampled or solved)
    out.mkdir(parents=True, exist_ok=True)
    sample = load_sample(problem.arm, problem.sample)     # sampling.draw's poses, kept in the cache
    code_path = ("path",) if problem.task_path is not None else ()     # the profile's code is in the solve too
    base_key = {"problem_sha256": problem.sha256, "quantity": quantity, "sample": problem.sample.key(),
                "readings": problem.readings.as_dict(), "multistart": problem.solver.multistart,
                "code": code_fingerprint(("records", "model", "metric", "data", "solve", "problem") + code_path)}
    if problem.task_path is not None:          # a caller may change the file's grid (the report does)
        base_key["path_grid_points"] = problem.task_path.grid_points
    if a is not None:
        base_key["anchor"] = {"value": float(values[a]), "objective": float(anchor[1]["objective"])}
    # the chains of warm starts: from the first value on, or outward from the anchor
    chains = [list(range(len(values)))] if a is None else [list(range(a + 1, len(values))), list(range(a - 1, -1, -1))]
    run = _Front(problem, quantity, out, sample, base_key, progress, figures)
    rows = {}
    if a is not None:
        rows[a] = run.anchored(a, values[a], anchor[1])
        _write(out, quantity, _done(rows, quantity), problem, figures)
    for chain in chains:
        # each point warm from the one before: its design, and IPOPT's primal-dual point where that
        # point was solved in this run (SolveResult.warm_state: a few iterations, not tens)
        x_prev = None if a is None else _design_vector(anchor[1])
        warm = anchor[2] if a is not None and len(anchor) > 2 else None
        for k in chain:
            row, state = run.point(k, values[k], x_prev, warm)
            if row["status"] == CONVERGED:
                x_prev, warm = _design_vector(row), state
            rows[k] = row
            _write(out, quantity, _done(rows, quantity), problem, figures)
    _remove_stale_points(out, len(rows))
    return _done(rows, quantity)


def _anchor_index(problem, quantity, values, anchor) -> int | None:
    """The index in values of a usable anchor (trace), or None: none given, not converged, or at
    no value of the front; an anchor of another problem is refused."""
    if anchor is None:
        return None
    value, res = anchor[0], anchor[1]
    if not isinstance(res, dict) or res.get("problem") != problem.name:
        raise InputError(f"pareto anchor: expected a result of problem {problem.name!r}, got "
                         f"{res.get('problem') if isinstance(res, dict) else type(res).__name__!r}")
    prov = res.get("provenance") or {}
    own = {"sample_n_raw": problem.sample.n_raw, "seed": problem.sample.seed,
           "readings": json.loads(json.dumps(problem.readings.as_dict(), default=float))}
    got = {k: json.loads(json.dumps(prov.get(k), default=float)) for k in own}
    if got != own:
        bad = ", ".join(k for k in own if got[k] != own[k])
        raise InputError(f"pareto anchor: the result of {problem.name!r} was solved with another {bad} than the front's")
    hits = [k for k, v in enumerate(values) if v == float(value)]
    return hits[0] if hits and res.get("status") == CONVERGED else None


def _design_vector(res) -> np.ndarray:
    """The variables' values of a converged result (or front row), in the problem's order: a warm start."""
    return np.concatenate([np.atleast_1d(np.asarray(v, dtype=float)) for v in res["design"].values()])


def _done(rows: dict, quantity) -> list:
    """The rows solved so far, in the values' order, with their marginal prices."""
    out = [rows[k] for k in sorted(rows)]
    _marginal_prices(out, quantity)
    return out


def _row(quantity, value, res) -> dict:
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
    return row


@dataclasses.dataclass(frozen=True)
class _Front:
    """What every point of one trace shares: the problem, the swept quantity, the folder, the sample,
    the points' common key, and where progress and figures go."""
    problem: object
    quantity: str
    out: object
    sample: object
    key: dict
    progress: object
    figures: bool

    def anchored(self, k, value, res) -> dict:
        """The anchor's row; its record kept in point_KK/ as a point's (result.json, pareto_key.json)."""
        self.progress(f"{self.quantity} = {value:g}: the given solve (objective {res['objective']:.6g})")
        key = {**self.key, "value": float(value), "warm": False, "anchored": True}
        with output_transaction(self.out / f"point_{k:02d}") as stage:   # whole: no file of an earlier point beside it
            atomic_write(stage / "result.json", jsonio.dumps(res, indent=2, default=float))   # as a solve writes it
            atomic_write(stage / "pareto_key.json", json.dumps(key))
        return _row(self.quantity, value, res)

    def point(self, k, value, x_prev, warm=None) -> tuple[dict, dict | None]:
        """(row, warm state) of point k of the front (warm from x_prev, with warm the primal-dual point
        of the solve it came from if known, or the problem's own starts): reused from point_KK/ if an
        earlier run left it with the same key (problem, requirement, sample, readings, code, start),
        then without a warm state (a record on disk keeps no multipliers)."""
        problem, quantity, progress = self.problem, self.quantity, self.progress
        pdir = self.out / f"point_{k:02d}"
        key = {**self.key, "value": float(value), "warm": x_prev is not None}
        prob = _with_value(problem, quantity, value, x_prev, None if x_prev is None else 1)
        res, state = None, None
        if (pdir / "pareto_key.json").exists() and (pdir / "result.json").exists():
            try:
                if json.loads((pdir / "pareto_key.json").read_text()) == key:
                    res = json.loads((pdir / "result.json").read_text())
                    progress(f"{quantity} = {value:g}: reused {pdir}/result.json")
            except json.JSONDecodeError:
                res = None
        if res is None:
            progress(f"{quantity} = {value:g} {QUANTITIES[quantity]}")
            solved = solve(prob, pdir, progress=progress, sample=self.sample, figure=self.figures,
                           warm=None if x_prev is None else warm)
            if x_prev is not None and solved.status != CONVERGED:
                # a warm start can stall where the active set changes: the problem's own starts instead
                progress(f"{quantity} = {value:g}: the warm start ended {solved.status}; "
                         f"{problem.solver.multistart} cold starts")
                solved = solve(_with_value(problem, quantity, value), pdir, progress=progress, sample=self.sample,
                               figure=self.figures)
            res, state = solved.as_dict(), solved.warm_state()
            atomic_write(pdir / "pareto_key.json", json.dumps(key))
        return _row(quantity, value, res), state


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
