"""Task problems: problems/ur5e_task_{gen2,gen3,hd}.toml solved on the report's sample (designs,
active constraints with their prices, warnings), and a Pareto front of the achievable safe speed
against the payload (codesign.study.pareto) for Gen2."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import pandas as pd

from codesign.infra.provenance import code_fingerprint
from codesign.problem.loader import load_problem
from codesign.records.fields import package_data_path
from codesign.solve.multistart import solve
from codesign.solve.staged import presolve_band
from codesign.study.pareto import relative_axis, trace
from codesign.study.report.grids import LABEL
from codesign.study.report.per_joint import _cached, _solve
from codesign.study.report.style import plt, styled
from codesign.study.sweep import code_fingerprint as model_fingerprint

TASK_TECHS = ("gen2", "gen3", "hd")
FRONT_TECH = "gen2"
FRONT_PAYLOADS = (0.0, 2.5, 5.0, 7.5)     # kg, the payloads of the Pareto front


@dataclass(frozen=True, eq=False)
class TaskResults:
    designs: pd.DataFrame          # table task_designs
    constraints: pd.DataFrame      # table task_constraints: variables on bounds and active rows, with prices
    front: pd.DataFrame            # table pareto_payload
    warnings: dict                 # technology -> list of warning sentences
    task: object                   # the front's problem's [task] (codesign.problem.task.Task), for the page
    region: str = "hands_and_fingers"   # the front's problem's objective region (ISO/TS 15066 body region)


def problem_path(tech):
    """The packaged task problem of one technology."""
    return package_data_path("problems", f"ur5e_task_{tech}.toml")


def _problem(ctx, tech):
    prob = load_problem(problem_path(tech))
    # on a smaller sample than the problem's own, the smooth median's band widens with it, as a staged
    # solve's sub-sample does (a band fit for 115,000 poses leaves IPOPT stepping between the order
    # statistics of 2,000); on the problem's own sample size it is the problem's band
    eps = prob.objective.smoothing
    if ctx.spec.n_raw < prob.sample.n_raw:
        eps = presolve_band(eps, prob.sample.n_raw, ctx.spec.n_raw)
    # the report's readings (a preset or readings file) over the problem's own, as for the per-joint solves
    return dataclasses.replace(prob, sample=ctx.spec, readings=prob.readings.replace(**dict(ctx.readings)),
                               solver=dataclasses.replace(prob.solver, multistart=ctx.grid.multistart),
                               objective=dataclasses.replace(prob.objective, smoothing=eps))


# IPOPT's primal-dual point of each task solve of this process (SolveResult.warm_state), by its
# folder: the payload front, a later step of the same lane, starts the anchor's neighbours from it
_WARM_STATES: dict = {}


def solve_tasks(ctx) -> dict:
    """Solve each task problem (multistart reduced to the grid's) on the report's sample; results
    in OUT/solves/<problem>/, reused on a rerun with the same problem, sample, starts and code."""
    solves = {}
    _WARM_STATES.clear()
    for t in TASK_TECHS:
        prob = _problem(ctx, t)
        out = ctx.out / "solves" / prob.name
        marker = {"sha256": prob.sha256, "sample": ctx.spec.key(), "multistart": ctx.grid.multistart,
                  "smoothing": prob.objective.smoothing,
                  "readings": prob.readings.as_dict(), "model_code": model_fingerprint(), "solver_code": code_fingerprint(("solve", "problem"))}
        cached = _cached(out, marker)
        ctx.count_solve(resumed=cached is not None)
        res = cached or _solve(ctx, solve, prob, out, marker)
        if not isinstance(res, dict):
            _WARM_STATES[str(out)] = res.warm_state()
        solves[t] = res if isinstance(res, dict) else res.as_dict()
    return solves


def trace_front(ctx, prob, quantity: str, values, out, anchor=None) -> list:
    """codesign.study.pareto.trace of prob over quantity's values (points kept in out), with the
    report's progress lines, counting the points solved and those reused from an earlier run;
    anchor: trace's (a point already solved, the front run outward from it)."""
    shown = ctx.log if ctx.progress else (lambda *a: None)
    reused, given = [], []

    def log(msg):
        if ": reused " in str(msg):                # trace's line for a point found from an earlier run
            reused.append(msg)
        if ": the given solve " in str(msg):       # ... for the anchor's point (counted where it was solved)
            given.append(msg)
        shown(msg)
    rows = trace(prob, quantity, values, out, progress=log, figures=False, anchor=anchor)   # the page draws its own
    ctx.count_solve(resumed=True, n=len(reused))
    ctx.count_solve(resumed=False, n=len(rows) - len(reused) - len(given))
    return rows


def _front(ctx, prob, solves: dict | None = None) -> pd.DataFrame:
    # the task problem's own solve (more starts) is the front's point at the file's payload, and the
    # front runs outward from it: one solve fewer, and no point needs cold starts
    # (from its primal-dual point too where it was solved in this process)
    anchor = None if not solves or FRONT_TECH not in solves else \
        (prob.task.payload_kg, solves[FRONT_TECH], _WARM_STATES.get(str(ctx.out / "solves" / prob.name)))
    rows = trace_front(ctx, prob, "payload_kg", FRONT_PAYLOADS, ctx.out / "solves" / f"pareto_payload_{FRONT_TECH}",
                       anchor=anchor)
    return pd.DataFrame([{k: v for k, v in r.items() if k != "design"} for r in rows])


def solve_task_front(ctx, solves: dict | None = None) -> pd.DataFrame:
    """The payload front of FRONT_TECH's task problem on the report's sample (the table
    pareto_payload's rows; points kept in OUT/solves/pareto_payload_<tech>/ and reused on a rerun).
    solves: solve_tasks's record; its FRONT_TECH solve is the front's point at that problem's own
    payload (codesign.study.pareto.trace's anchor). None: every point solved here."""
    return _front(ctx, _problem(ctx, FRONT_TECH), solves)


def task_front_after_tasks(ctx) -> pd.DataFrame:
    """solve_task_front as a report lane's step after solve_tasks in the same lane (whose record,
    ctx.lane_records[-1], anchors the front)."""
    return solve_task_front(ctx, ctx.lane_records[-1])


def task_results(ctx, solves: dict | None = None, front: pd.DataFrame | None = None) -> TaskResults:
    """The section's tables and figure; solves: solve_tasks's, front: solve_task_front's (each
    solved here if None)."""
    with ctx.timed("task problems and the payload front"):
        solves = solves if solves is not None else solve_tasks(ctx)
        rows, cons, warns = [], [], {}
        for t in TASK_TECHS:
            r = solves[t]
            row = {"technology": t, "status": r["status"],
                   "converged_starts": f"{r['solver']['n_converged']}/{r['solver']['multistart']}",
                   "solve_time_s": r["solver"].get("total_time_s")}
            if r["status"] == "converged":
                m, d, e = r["metrics"], r["design"], r.get("explanation") or {}
                row.update({"achievable_safe_speed_m_s": r["objective"], "M_gm_kg": m["M_gm_kg"],
                            "safe_speed_m_s": m.get("safe_speed_m_s"), "reachable_fraction": m.get("reachable_fraction"),
                            "reach_m": d.get("reach"), "wrist_position": d.get("wrist_position"),
                            "total_arm_mass_kg": e.get("total_arm_mass_kg"), "actuator_mass_kg": e.get("actuator_mass_kg")})
                row.update({f"ratio_j{j + 1}": x for j, x in enumerate(d["gear_ratios"])})
                row.update({f"torque_j{j + 1}_N_m": x for j, x in enumerate(d["torques"])})
                for b in e.get("variables_on_bounds", []):
                    cons.append({"technology": t, "what": f"{b['variable']} on its {b['bound']} bound "
                                 f"({b['value']:.4g} {b['unit']})".replace(" -)", ")"),
                                 "price_per_unit": b["price_per_unit"], "price_unit": b["price_unit"]})
                for c in e.get("active_constraints", []):
                    cons.append({"technology": t, "what": c["constraint"], "price_per_unit": c["price_per_unit"],
                                 "price_unit": c["price_unit"]})
            rows.append(row)
            warns[t] = list(r.get("warnings") or [])
        designs = ctx.table("task_designs", pd.DataFrame(rows))
        constraints = ctx.table("task_constraints", pd.DataFrame(
            cons, columns=["technology", "what", "price_per_unit", "price_unit"]))
        front_problem = _problem(ctx, FRONT_TECH)
        front = ctx.table("pareto_payload", front if front is not None else _front(ctx, front_problem, solves))
        hd = solves.get("hd") or {}
        reference = hd.get("objective") if hd.get("status") == "converged" else None
        region = front_problem.objective.region
        ctx.draw(_fig_front, front, reference, region)
    return TaskResults(designs, constraints, front, warns, front_problem.task, region)


@styled
def _fig_front(ctx, front, reference=None, region="hands_and_fingers"):
    """The front with its context: the HD optimum of the same task drawn (`reference`, m/s) and a
    right-hand axis of the change from the first payload (%), on an axis spanning >= 10 %."""
    ok = front[front.status == "converged"]
    fig, ax = plt().subplots(1, 1, figsize=(5.5, 3.6))
    ax.plot(ok.payload_kg, ok.objective, "o-", label="median achievable safe speed")
    extra = []
    if "safe_speed_m_s" in ok:
        ax.plot(ok.payload_kg, ok.safe_speed_m_s, "s:", ms=4, label="ISO safe speed at $M_{gm}$")
        extra += list(ok.safe_speed_m_s)
    if reference is not None:
        ax.axhline(reference, color="0.4", ls="--", lw=1,
                   label=f"{LABEL['hd']}: optimum of ur5e_task_hd ({reference:.3g} m/s)")
        extra.append(reference)
    if len(ok):
        relative_axis(ax, list(ok.objective), float(ok.objective.iloc[0]),
                      f"change from {ok.payload_kg.iloc[0]:g} kg (%)", extra)
    ax.set_xlabel("payload (kg)")
    ax.set_ylabel(f"speed (m/s), {region.replace('_', ' ')}")
    ax.legend(fontsize=7)
    ax.set_title(f"ur5e_task_{FRONT_TECH}: safety against payload ({LABEL[FRONT_TECH]})", fontsize=9)
    ctx.figure(f"pareto_payload_{FRONT_TECH}", fig,
               f"Pareto front of problems/ur5e_task_{FRONT_TECH}.toml: the best median achievable safe speed "
               f"({region.replace('_', ' ')}) against the task's payload, by an epsilon-constraint sweep "
               f"(codesign.study.pareto, warm starts outward from the task problem's own solve at its own "
               f"payload); dashed: the HD optimum of the same task's HD file (ur5e_task_hd.toml), right axis: the change from the first payload (%).")

