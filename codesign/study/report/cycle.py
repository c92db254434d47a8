"""Safe cycle time on the shipped task path (issue 16): the [path] of ur5e_cycle_gen2.toml at fixed
designs (HD 100:1 and each technology at its optimal global ratio of section 1), each against HD
100:1 on the same path ("x % shorter cycle"), which constraint limits how much of the path, and the
co-designed cycle (the problem solved by codesign.solve, its start design beside it), and the
Pareto front of M_gm against the cycle time (cycle_front).

Every cycle time is the fixed-design time-optimal profile of codesign.path (PathCycle, the same
solve as `codesign evaluate --path FILE`), on one grid for every row: the problem's path.grid_points
or ReportGrid.cycle_grid_points. Units: s, m/s, kg, N m; shares and `shorter_cycle_than_hd_100`
are fractions.
"""
from __future__ import annotations

import dataclasses
from collections import Counter
from dataclasses import dataclass

import numpy as np
import pandas as pd

from codesign.infra.provenance import code_fingerprint
from codesign.model.arm_model import ArmModel
from codesign.path.cycle import PathCycle
from codesign.problem.loader import load_problem
from codesign.records.fields import package_data_path
from codesign.solve.multistart import solve
from codesign.solve.nlp import design_map
from codesign.study.report.cycle_front import CycleFront, fig_front, front_table
from codesign.study.report.global_ratio import GlobalRatio
from codesign.study.report.grids import LABEL
from codesign.study.report.per_joint import _cached, _solve
from codesign.study.report.style import COLOR, plt, styled
from codesign.study.sweep import code_fingerprint as model_fingerprint

CYCLE_PROBLEM = "ur5e_cycle_gen2"
# the limiting-constraint labels of codesign.path.profile, by family ("rest" marks segment ends: not
# counted): the permissible speed; the peak or RMS torque; the torque where the motor envelope's
# voltage-limited line has lowered it (`torque_speed j`: the motor's speed, through the gearing);
# the motor speed limit itself
FAMILIES = ("safety", "torque", "motor_envelope", "motor_speed")
_FAMILY_OF = {"safety": "safety", "torque": "torque", "rms": "torque", "torque_speed": "motor_envelope",
              "motor_speed": "motor_speed"}
PROFILE_COLUMNS = ["design", "segment", "s", "t_s", "tool_speed_m_s", "permissible_speed_m_s", "m_u_kg", "limiting",
                   "limiting_margin"]
HD_100 = "HD 100:1 (reference)"
CODESIGN = "co-design"
CODESIGN_START = "co-design start"
CHECKS_STEP = "safe cycle time: fixed-design profiles at N and 2N"    # fixed_design_checks' timing row
CODESIGN_CHECK_STEP = "safe cycle time: the co-design's profiles at N and 2N"    # codesign_check's


@dataclass(frozen=True, eq=False)
class CycleResults:
    designs: pd.DataFrame          # table cycle_designs: one row per design
    profiles: pd.DataFrame         # table cycle_profiles: the profiles of HD 100:1 and of the fastest design
    problem: object                # the cycle problem as solved (codesign.problem.loader.Problem), for the page
    best: str                      # `design` label of the fastest design
    solve: dict | None = None      # the co-design's result.json record (None: not solved, ReportGrid.cycle_codesign)
    front: pd.DataFrame | None = None   # table cycle_pareto (None: no front, ReportGrid.cycle_front = ())
    front_problem: object = None   # the front's problem (ur5e_cycle_pareto_gen2 as solved), for the page


def problem_path():
    """The packaged cycle problem whose [path] the section uses."""
    return package_data_path("problems", f"{CYCLE_PROBLEM}.toml")


def cycle_problem(ctx):
    """The cycle problem on the report's sample (its workspace metrics), readings (the run's over the
    problem's), starts (ReportGrid.multistart) and grid (ReportGrid.cycle_grid_points, if set)."""
    prob = load_problem(problem_path())
    g = ctx.grid
    path = prob.task_path if g.cycle_grid_points is None else \
        dataclasses.replace(prob.task_path, grid_points=int(g.cycle_grid_points))
    return dataclasses.replace(prob, sample=ctx.spec, readings=prob.readings.replace(**dict(ctx.readings)),
                               solver=dataclasses.replace(prob.solver, multistart=g.multistart), task_path=path)


def solve_cycle(ctx) -> dict | None:
    """Solve the cycle co-design (objective.kind = "cycle_time") once; the result is kept in
    OUT/solves/<problem>/ and reused on a rerun with the same problem, sample, grid, starts and code.
    None if ReportGrid.cycle_codesign is off."""
    if not ctx.grid.cycle_codesign:
        return None
    prob = cycle_problem(ctx)
    out = ctx.out / "solves" / prob.name
    marker = {"sha256": prob.sha256, "sample": ctx.spec.key(), "multistart": prob.solver.multistart,
              "grid_points": prob.task_path.grid_points, "readings": prob.readings.as_dict(),
              "model_code": model_fingerprint(), "solver_code": code_fingerprint(("solve", "problem", "path"))}
    cached = _cached(out, marker)
    ctx.count_solve(resumed=cached is not None)
    res = cached or _solve(ctx, solve, prob, out, marker)
    return res if isinstance(res, dict) else res.as_dict()


def design_vector(model, prob, values: dict) -> np.ndarray:
    """The design vector p of `prob`'s model from its fixed parameters and its variables' values
    (values: variable name -> SI value(s), as result.json's `design`; a missing one: its initial)."""
    p0, M = design_map(model.layout, prob)
    x = np.concatenate([np.atleast_1d(np.asarray(values.get(v.name, v.initial), dtype=float))
                        for v in prob.variables]) if prob.variables else np.zeros(0)
    return p0 + M @ x


def limiting_shares(table: pd.DataFrame) -> dict:
    """Share of the path's grid points (segment ends excluded) each constraint family limits."""
    fam = [_FAMILY_OF[lab.split()[0]] for lab in table["limiting"] if lab != "rest"]
    n = Counter(fam)
    return {f: n.get(f, 0) / max(len(fam), 1) for f in FAMILIES}


class _Cycles:
    """The path's PathCycles of one section: one per model, grid and reach (the straight segments'
    IK depends on the kinematics only), each solved cold at every design of that model."""

    def __init__(self, prob):
        self.prob, self.models, self.cycles = prob, {}, {}
        self.grids = {}             # (wrist, N, reach) -> the segments' grids: the IK is the arm's, not the actuators'

    def model(self, technologies, wrist=False):
        techs = tuple(np.atleast_1d(technologies))
        techs = techs[0] if len(set(techs)) == 1 else techs        # one technology: the same model either way
        key = (techs, bool(wrist))
        if key not in self.models:
            self.models[key] = ArmModel(self.prob.arm, techs, self.prob.readings, bool(wrist),
                                        catalogue=self.prob.catalogue)
        return self.models[key]

    def cycle(self, model, p, N) -> PathCycle:
        reach = float(model.layout.reach_of(p))
        key = (id(model), N, reach)
        if key not in self.cycles:
            where = (model.wrist_delocalised, N, reach)
            self.cycles[key] = cyc = PathCycle(model, self.prob.task_path, p, N, grids=self.grids.get(where))
            self.grids[where] = cyc.grids
        return self.cycles[key]

    def evaluate(self, model, p) -> tuple[dict, pd.DataFrame | None]:
        """(row, profile table) of one design: the TOPP on N intervals per segment (cold start) and
        on 2N from it (the grid-convergence check), as `codesign evaluate --path FILE` solves them."""
        N = self.prob.task_path.grid_points
        coarse = self.cycle(model, p, N)
        sol, Y, D = coarse.solve(p, warm=False)
        if not sol.converged:
            return {"status": sol.status}, None
        table = coarse.table(sol, Y, D)
        fine = self.cycle(model, p, 2 * N).solve(p, warm=False, refine_of=(coarse, sol))[0]
        row = {"status": "converged", "cycle_time_s": sol.time_s,
               "cycle_time_2N_s": fine.time_s if fine.converged else np.nan,
               **{f"share_{f}": v for f, v in limiting_shares(table).items()},
               "m_u_min_kg": float(table.m_u_kg.min()), "m_u_max_kg": float(table.m_u_kg.max())}
        row.update({f"ratio_j{j + 1}": float(r) for j, r in enumerate(p[model.layout.ratios])})
        row.update({f"torque_j{j + 1}_N_m": float(t) for j, t in enumerate(p[model.layout.torques])})
        row["reach_m"] = float(model.layout.reach_of(p))
        return row, table


# the section's _Cycles of this process: the co-design's row (codesign_check, a later step of the
# lane that ran fixed_design_checks) reuses its models, grids and built NLP layouts
_SECTION_CYCLES: dict = {}


def _section_cycles(prob) -> _Cycles:
    key = (prob.sha256, repr(prob.task_path), repr(prob.readings.as_dict()))
    if key not in _SECTION_CYCLES:
        _SECTION_CYCLES.clear()
        _SECTION_CYCLES[key] = _Cycles(prob)
    return _SECTION_CYCLES[key]


def _codesign_model(cycles, prob) -> tuple:
    """(the co-design's model in the section's _Cycles, its technologies as the table's label)."""
    return cycles.model(prob.technologies, prob.wrist_delocalised), "+".join(dict.fromkeys(prob.technologies))


def fixed_design_checks(ctx, designs) -> dict:
    """The fixed-design time-optimal profiles of the section, at N and 2N intervals per segment, of
    the designs (GlobalRatio.designs()) and, with ReportGrid.cycle_codesign, of the co-design's start
    design: {"rows": one dict per design (table cycle_designs' columns but the comparisons with HD
    100:1), "tables": design label -> its profile table at N (None where it did not converge)}.
    Independent of the co-design's solve, so a lane runs it beside that solve (build_report)."""
    prob = cycle_problem(ctx)
    cycles = _section_cycles(prob)
    rows, tables = [], {}
    M_ref = next(M for _, _, M, ref in designs if ref)
    for t, r, M, ref in designs:
        label = HD_100 if ref else f"{LABEL[t]} {r:.3g}:1 (global-ratio optimum)"
        m = cycles.model(t)
        row, tables[label] = cycles.evaluate(m, m.design(ratio=r))
        rows.append({"design": label, "technology": t, "source": "reference" if ref else "section 1 optimum",
                     "ratio": r, "R_100_HD": M_ref / M, **row})
    if ctx.grid.cycle_codesign:
        m, tech = _codesign_model(cycles, prob)
        row, tables[CODESIGN_START] = cycles.evaluate(m, design_vector(m, prob, {}))
        rows.append({"design": CODESIGN_START, "technology": tech, "source": f"{prob.name} initial design", **row})
    return {"rows": rows, "tables": tables}


def codesign_check(ctx, solved: dict | None) -> dict:
    """The co-design's row of table cycle_designs (its solved design's profiles at N and 2N, beside
    the solve's own record), in fixed_design_checks' layout; no row if solved is None."""
    if solved is None:
        return {"rows": [], "tables": {}}
    prob = cycle_problem(ctx)
    cycles = _section_cycles(prob)
    m, tech = _codesign_model(cycles, prob)
    starts = f"{solved['solver']['n_converged']}/{solved['solver']['multistart']}"
    tables = {}
    if solved["status"] == "converged":
        row, tables[CODESIGN] = cycles.evaluate(m, design_vector(m, prob, solved["design"]))
        row["solve_cycle_time_s"] = solved["metrics"]["cycle_time_s"]
        row["R_100_HD"] = solved["metrics"].get("R_100_HD", np.nan)     # on the report's sample
    else:
        row = {"status": solved["status"]}
    return {"rows": [{"design": CODESIGN, "technology": tech, "source": f"{prob.name} solved", **row,
                      "converged_starts": starts, "solve_time_s": solved["solver"].get("total_time_s")}],
            "tables": tables}


def joined_checks(*parts) -> dict:
    """fixed_design_checks' and codesign_check's records as one, rows in order."""
    return {"rows": [r for part in parts for r in part["rows"]],
            "tables": {k: v for part in parts for k, v in part["tables"].items()}}


def cycle_checks(ctx, designs, solved: dict | None = None) -> dict:
    """fixed_design_checks and codesign_check in one (14 cold profile solves, two NLP layouts)."""
    return joined_checks(fixed_design_checks(ctx, designs), codesign_check(ctx, solved))


def cycle_results(ctx, global_ratio: GlobalRatio, solved: dict | None = None,
                  front: CycleFront | None = None, checks: dict | None = None) -> CycleResults:
    """The section's tables and figures. solved: solve_cycle's record (None: no co-design rows);
    front: solve_cycle_front's (None: no Pareto front); checks: cycle_checks' record of the same
    designs and solved (computed here if None)."""
    if checks is None:
        with ctx.timed(CHECKS_STEP):
            checks = cycle_checks(ctx, global_ratio.designs(), solved)
    with ctx.timed("safe cycle time on the task path"):
        prob = cycle_problem(ctx)
        N = prob.task_path.grid_points
        M_ref = float(global_ratio.reference.M_gm_kg)
        rows, tables = checks["rows"], checks["tables"]
        df = pd.DataFrame(rows)
        for c in ("cycle_time_s", "cycle_time_2N_s"):       # present even if no profile converged
            df[c] = df.get(c, np.nan)
        hd = df.set_index("design").cycle_time_s.get(HD_100, np.nan)
        df.insert(df.columns.get_loc("cycle_time_s") + 1, "hd_100_cycle_time_s", hd)
        df.insert(df.columns.get_loc("hd_100_cycle_time_s") + 1, "shorter_cycle_than_hd_100", 1 - df.cycle_time_s / hd)
        df["grid_relative_difference"] = (df.cycle_time_s - df.cycle_time_2N_s).abs() / df.cycle_time_2N_s
        df["grid_points"] = N
        designs = ctx.table("cycle_designs", df)
        ok = df[df.cycle_time_s.notna() & (df.design != HD_100)]
        best = str(ok.loc[ok.cycle_time_s.idxmin(), "design"]) if len(ok) else HD_100
        shown = [d for d in dict.fromkeys([HD_100, best]) if tables.get(d) is not None]
        profiles = ctx.table("cycle_profiles", pd.concat(
            [tables[d].assign(design=d)[PROFILE_COLUMNS] for d in shown], ignore_index=True))
        ctx.draw(_fig_profile, profiles, designs, shown, prob)
        pareto = None
        if front is not None:
            pareto = ctx.table("cycle_pareto", front_table(front, M_ref))
            ctx.draw(fig_front, pareto, front.problem)
    return CycleResults(designs, profiles, prob, best, solved, pareto, None if front is None else front.problem)


@styled
def _fig_profile(ctx, profiles, designs, shown, prob):
    """Tool-point speed (solid) against the permissible speed (dashed) over the path coordinate
    (segment k spans [k, k + 1]), HD 100:1 and the fastest design; segments labelled by region."""
    fig, ax = plt().subplots(1, 1, figsize=(9, 3.8))
    times = designs.set_index("design").cycle_time_s
    colors = {HD_100: COLOR["hd"]}
    for d in shown:
        c = colors.get(d, COLOR.get(designs.set_index("design").technology[d], "C0"))
        for i, (_, seg) in enumerate(profiles[profiles.design == d].groupby("segment")):
            s = seg.s.to_numpy() + 1
            ax.plot(s, seg.tool_speed_m_s, "-", color=c, lw=1.4,
                    label=f"{d}: tool-point speed (cycle {times[d]:.3f} s)" if i == 0 else None)
            ax.plot(s, seg.permissible_speed_m_s, "--", color=c, lw=1.0,
                    label=f"{d}: permissible speed" if i == 0 else None)
    for k, seg in enumerate(prob.task_path.segments):
        ax.axvline(k + 1, color="0.8", lw=0.8, zorder=0)
        ax.text(k + 1.5, 0.98, seg.region.replace("_", " "), transform=ax.get_xaxis_transform(), ha="center",
                va="top", fontsize=7, color="0.35")
    ax.set_xlim(1, len(prob.task_path.segments) + 1)
    ax.set_ylim(0, 1.12 * float(profiles[["tool_speed_m_s", "permissible_speed_m_s"]].to_numpy().max()))  # room for the labels
    ax.set_xlabel("path coordinate (segment number + s within it, -)")
    ax.set_ylabel("speed (m/s)")
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(f"{prob.name}: tool-point speed and ISO/TS 15066 permissible speed along the path "
                 f"({prob.task_path.grid_points} intervals per segment)", fontsize=9)
    ctx.figure("cycle_speed_profile", fig,
               f"Tool-point speed (solid) and the ISO/TS 15066 permissible speed of each segment's body region at "
               f"the reflected mass in the direction of motion (dashed), m/s, along the [path] of "
               f"problems/{prob.name}.toml ({prob.task_path.payload_kg:g} kg payload), for HD 100:1 and the "
               f"fastest design of table `cycle_designs`; the time-optimal profile of each fixed design "
               f"(codesign.path, the solve of `codesign evaluate --path FILE`).")
