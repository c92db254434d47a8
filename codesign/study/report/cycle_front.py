"""The cycle-time Pareto front of the cycle section (issue 16): the lowest M_gm (hands) of
ur5e_cycle_pareto_gen2.toml under a bound on the safe cycle time of its [path], at a few bounds set
as fractions of HD 100:1's cycle time on the same path and grid (ReportGrid.cycle_front), traced by
codesign.study.pareto (the first point with ReportGrid.multistart starts, each later one warm from
the previous optimum) on the report's sample and readings. HD 100:1 stands beside it as the
yardstick: its cycle time on the same path and grid, its M_gm on the same sample (section 1).

Units: s (cycle times), kg (M_gm, masses), N m (torques); ratios and fractions dimensionless.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pandas as pd

from codesign.model.arm_model import ArmModel
from codesign.path.cycle import NotConverged, PathCycle
from codesign.problem.loader import load_problem
from codesign.records.fields import package_data_path
from codesign.solve.explain import mass_expressions
from codesign.solve.staged import presolve_band
from codesign.study.pareto import relative_axis
from codesign.study.report.task import trace_front
from codesign.study.report.grids import LABEL
from codesign.study.report.style import COLOR, plt, styled

FRONT_PROBLEM = "ur5e_cycle_pareto_gen2"
QUANTITY = "max_cycle_time_s"
STAGED_POSES = 2000               # sub-sample of a staged solve on a sample larger than the file's
TABLE_COLUMNS = ["bound_fraction_of_hd_100", "max_cycle_time_s", "status", "M_gm_kg", "M_gm_smooth_kg",
                 "cycle_time_s", "total_arm_mass_kg", "actuator_mass_kg", "R_100_HD", "shorter_cycle_than_hd_100",
                 "hd_100_cycle_time_s", "hd_100_M_gm_kg", "hd_100_total_arm_mass_kg", "hd_100_actuator_mass_kg",
                 "objective_per_unit", "grid_points"]


@dataclass(frozen=True, eq=False)
class CycleFront:
    """The front as solved (solve_cycle_front), before the section's table is made of it."""
    rows: list                     # codesign.study.pareto.trace's rows (with each optimum's `design`)
    problem: object                # the front's problem (codesign.problem.loader.Problem; the file's own bound)
    hd_100: dict                   # HD 100:1 on the same path and grid: cycle_time_s (s), masses (kg)


def problem_path():
    """The packaged reverse cycle problem the front traces."""
    return package_data_path("problems", f"{FRONT_PROBLEM}.toml")


def file_grid_points(prob) -> int:
    """Intervals per segment of the [path] in prob's own file (the report may solve on another grid)."""
    return load_problem(prob.path).task_path.grid_points


def front_problem(ctx):
    """The front's problem on the report's sample, readings (the run's over the problem's), starts
    (ReportGrid.multistart) and grid (ReportGrid.cycle_grid_points, else the file's own); staged
    (STAGED_POSES) on a sample larger than the file's."""
    prob = load_problem(problem_path())
    g = ctx.grid
    path = prob.task_path if g.cycle_grid_points is None else \
        dataclasses.replace(prob.task_path, grid_points=int(g.cycle_grid_points))
    # on a smaller sample than the file's, the smooth median's band widens as a staged solve's
    # sub-sample does (as for the task problems of section 10)
    eps = prob.objective.smoothing
    if ctx.spec.n_raw < prob.sample.n_raw:
        eps = presolve_band(eps, prob.sample.n_raw, ctx.spec.n_raw)
    # on a larger sample, staged: an iteration's work is then the poses' more than the profile's
    # (the default 164,000 raw poses, grid 20: the front 243 s staged against 545 s whole, the same
    # optima; docs/path.md)
    staged = STAGED_POSES if ctx.spec.n_raw > prob.sample.n_raw else prob.solver.presolve_poses
    solver = dataclasses.replace(prob.solver, multistart=g.multistart, presolve_poses=staged)
    return dataclasses.replace(prob, sample=ctx.spec, readings=prob.readings.replace(**dict(ctx.readings)),
                               solver=solver, task_path=path, objective=dataclasses.replace(prob.objective, smoothing=eps))


def hd_100_on_path(prob) -> dict:
    """HD 100:1 (the arm's rated torques and reach) on prob's arm, readings, catalogue, path and
    grid: its fixed-design time-optimal cycle time (s, as `codesign evaluate --path`), its arm and
    actuator masses (kg). Raises NotConverged if the profile does not converge."""
    hd = ArmModel(prob.arm, "hd", prob.readings, catalogue=prob.catalogue)
    p = hd.design(ratio=100.0)
    sol = PathCycle(hd, prob.task_path, p, prob.task_path.grid_points).solve(p, warm=False)[0]
    if not sol.converged:
        raise NotConverged(f"{prob.path}: the HD 100:1 profile on the front's path did not converge ({sol.status})")
    structure, act = mass_expressions(hd)
    structure, act = ca.Function("masses", [hd.p], [structure, ca.vertcat(*act)])(p)
    act = float(np.sum(np.array(act)))
    return {"cycle_time_s": float(sol.time_s), "actuator_mass_kg": act, "total_arm_mass_kg": float(structure) + act}


def solve_cycle_front(ctx) -> CycleFront | None:
    """Trace the front at ReportGrid.cycle_front x HD 100:1's cycle time (tightest first); the points
    are kept in OUT/solves/pareto_cycle_time_N<grid>/ and reused on a rerun with the same problem,
    bounds, sample, readings and code (codesign.study.pareto). None if ReportGrid.cycle_front is ()."""
    fractions = tuple(float(f) for f in ctx.grid.cycle_front)
    if not fractions:
        return None
    prob = front_problem(ctx)
    hd = hd_100_on_path(prob)
    bounds = [f * hd["cycle_time_s"] for f in fractions]
    out = ctx.out / "solves" / f"pareto_cycle_time_N{prob.task_path.grid_points}"
    rows = trace_front(ctx, prob, QUANTITY, bounds, out)
    for f, r in zip(fractions, rows):
        r["bound_fraction_of_hd_100"] = f
    return CycleFront(rows, prob, hd)


def front_record(ctx) -> dict | None:
    """solve_cycle_front as a picklable record (its rows and HD 100:1's yardstick; None: no front),
    for a report lane; as_front makes the CycleFront of it again."""
    front = solve_cycle_front(ctx)
    return None if front is None else {"rows": front.rows, "hd_100": front.hd_100}


def as_front(ctx, record: dict | None) -> CycleFront | None:
    """The CycleFront of front_record's record (its problem set up again: a Problem does not pickle)."""
    return None if record is None else CycleFront(record["rows"], front_problem(ctx), record["hd_100"])


def front_table(front: CycleFront, M_gm_hd_100: float) -> pd.DataFrame:
    """Table cycle_pareto: one row per bound, in the order solved; a point that did not converge
    keeps its status and no numbers. M_gm_hd_100: HD 100:1's M_gm (kg) on the report's sample."""
    hd = front.hd_100
    rows = []
    for r in front.rows:
        row = {k: v for k, v in r.items() if k not in ("design", "objective")}
        row["M_gm_smooth_kg"] = r["objective"] if r["status"] == "converged" else np.nan
        if r["status"] == "converged":
            row["R_100_HD"] = M_gm_hd_100 / r["M_gm_kg"]
            row["shorter_cycle_than_hd_100"] = 1.0 - r["cycle_time_s"] / hd["cycle_time_s"]
            d = r["design"]
            row.update({f"ratio_j{j + 1}": float(x) for j, x in enumerate(d["gear_ratios"])})
            row.update({f"torque_j{j + 1}_N_m": float(x) for j, x in enumerate(d["torques"])})
        rows.append(row)
    df = pd.DataFrame(rows)
    df["hd_100_cycle_time_s"] = hd["cycle_time_s"]
    df["hd_100_M_gm_kg"] = M_gm_hd_100
    df["hd_100_total_arm_mass_kg"] = hd["total_arm_mass_kg"]
    df["hd_100_actuator_mass_kg"] = hd["actuator_mass_kg"]
    df["grid_points"] = front.problem.task_path.grid_points
    design_cols = [c for c in df.columns if c.startswith(("ratio_j", "torque_j"))]
    for c in TABLE_COLUMNS:                              # present even if no point converged
        if c not in df:
            df[c] = np.nan
    return df[TABLE_COLUMNS + design_cols]


@styled
def fig_front(ctx, table, problem):
    """M_gm (left) and the arm's and actuators' masses (right) against the cycle time each optimum
    reaches, converged points only; HD 100:1 on the same path, grid and sample as the yardstick."""
    ok = table[table.status == "converged"].sort_values("cycle_time_s")
    hd = table.iloc[0]
    fig, (a0, a1) = plt().subplots(1, 2, figsize=(9, 3.6))
    c = COLOR["gen2"]
    a0.plot(ok.cycle_time_s, ok.M_gm_kg, "o-", color=c, label=f"{LABEL['gen2']}: lowest $M_{{gm}}$ under the bound")
    # HD 100:1's M_gm is about three times the front's: a line at its cycle time, its M_gm in the label,
    # so that the front's few per cent stay visible (an axis spanning >= 10 %, as the payload front's)
    a0.axvline(hd.hd_100_cycle_time_s, color=COLOR["hd"], ls="--", lw=1,
               label=f"HD 100:1: cycle {hd.hd_100_cycle_time_s:.3f} s, $M_{{gm}}$ {hd.hd_100_M_gm_kg:.2f} kg")
    if len(ok):
        loose = ok.iloc[-1]
        relative_axis(a0, list(ok.M_gm_kg), float(loose.M_gm_kg), f"change from {loose.cycle_time_s:.3g} s (%)")
    a0.set_ylabel("$M_{gm}$ (kg), hands and fingers")
    a1.plot(ok.cycle_time_s, ok.total_arm_mass_kg, "o-", color=c, label=f"{LABEL['gen2']}: arm mass")
    a1.plot(ok.cycle_time_s, ok.actuator_mass_kg, "s--", color=c, ms=4, label=f"{LABEL['gen2']}: actuator mass")
    a1.plot([hd.hd_100_cycle_time_s], [hd.hd_100_total_arm_mass_kg], "*", ms=10, color=COLOR["hd"],
            label="HD 100:1: arm mass")
    a1.plot([hd.hd_100_cycle_time_s], [hd.hd_100_actuator_mass_kg], "X", ms=7, color=COLOR["hd"],
            label="HD 100:1: actuator mass")
    a1.set_ylim(bottom=0)
    a1.set_ylabel("mass (kg)")
    for ax in (a0, a1):
        ax.set_xlabel("safe cycle time reached (s)")
        ax.legend(fontsize=7)
    n_bad = int((table.status != "converged").sum())
    fig.suptitle(f"{problem.name}: the lowest M_gm against the cycle-time bound "
                 f"({problem.task_path.grid_points} intervals per segment"
                 f"{f'; {n_bad} point(s) not converged, not drawn' if n_bad else ''})", fontsize=9)
    ctx.figure("cycle_pareto_gen2", fig,
               f"Pareto front of problems/{problem.name}.toml: the lowest M_gm (hands and fingers, kg; left) of "
               f"the Gen2 arm whose time-optimal ISO/TS 15066-safe cycle on the [path] stays within a bound, "
               f"against the cycle time the optimum reaches (s), and its arm and actuator masses (kg; right); "
               f"the bounds are fractions of HD 100:1's cycle time on the same path and grid, traced by an "
               f"epsilon-constraint sweep (codesign.study.pareto, warm starts along the front); dashed line and "
               f"stars: HD 100:1 (cycle time on the same path and grid, M_gm on the same sample, in the legend); "
               f"left, right axis: the change of M_gm from the loosest bound's (%). Table `cycle_pareto`.")
