"""Per-joint ratios (paper Tables 3, 4): the problems ur5e_per_joint_{tech}.toml solved with IPOPT on
the report's sample, and R_100:1,HD with one global ratio against six ratios."""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass

import numpy as np
import pandas as pd

from codesign.infra.atomic import atomic_write
from codesign.infra.provenance import code_fingerprint
from codesign.problem.loader import load_problem
from codesign.records.fields import package_data_path
from codesign.solve.multistart import solve
from codesign.study.report.global_ratio import GlobalRatio
from codesign.study.report.grids import TECHS, at_bound
from codesign.study.sweep import code_fingerprint as model_fingerprint


@dataclass(frozen=True, eq=False)
class PerJoint:
    table3: pd.DataFrame           # table table3_per_joint_ratios
    table4: pd.DataFrame           # table table4_R_one_vs_six


def problem_path(tech):
    """The packaged problem file of one technology's per-joint solve."""
    return package_data_path("problems", f"ur5e_per_joint_{tech}.toml")


def solve_per_joint(ctx) -> dict:
    """Solve each technology's per-joint problem (multistart reduced to the grid's) on the report's
    sample; results kept in OUT/solves/<problem>/ and reused on a rerun with the same key."""
    solves = {}
    for t in TECHS:
        prob = load_problem(problem_path(t))
        prob = dataclasses.replace(prob, sample=ctx.spec, readings=prob.readings.replace(**dict(ctx.readings)),
                                   solver=dataclasses.replace(prob.solver, multistart=ctx.grid.multistart))
        out = ctx.out / "solves" / prob.name
        # a cached result is reused only for the same problem, sample, starts, model and solver code
        marker = {"sha256": prob.sha256, "sample": ctx.spec.key(), "multistart": ctx.grid.multistart,
                  "readings": prob.readings.as_dict(),
                  "model_code": model_fingerprint(), "solver_code": code_fingerprint(("solve", "problem"))}
        cached = _cached(out, marker)
        ctx.count_solve(resumed=cached is not None)
        solves[t] = cached or _solve(ctx, solve, prob, out, marker)
    return solves


def _cached(out, marker):
    mfile, rfile = out / "report_key.json", out / "result.json"
    if not (mfile.exists() and rfile.exists()):
        return None
    try:
        return json.loads(rfile.read_text()) if json.loads(mfile.read_text()) == marker else None
    except json.JSONDecodeError:
        return None


def _solve(ctx, solve, prob, out, marker):
    log = (lambda *a: ctx.log(" ".join(map(str, a)))) if ctx.progress else (lambda *a: None)
    # no distribution.png per solve: the page draws its own figures (0.25 s each, 0.8 s for a process's first)
    res = solve(prob, out, progress=log, sample=ctx.sample(), figure=False)
    atomic_write(out / "report_key.json", json.dumps(marker))
    return res


def per_joint(ctx, global_ratio: GlobalRatio, solves: dict | None = None) -> PerJoint:
    """Tables 3 and 4 from the solves (solve_per_joint's, solved now if not given) and the
    global optima."""
    opt = global_ratio.by_tech
    rows, t4 = [], []
    with ctx.timed("per-joint ratios (Tables 3, 4)"):
        solves = solves if solves is not None else solve_per_joint(ctx)
        for t in TECHS:
            res = solves[t]
            row = {"technology": t, "status": res["status"],
                   "converged_starts": f"{res['solver']['n_converged']}/{res['solver']['multistart']}"}
            if res["status"] == "converged":
                rr = res["design"]["gear_ratios"]
                m = res["metrics"]
                row.update({f"ratio_j{j + 1}": rr[j] for j in range(6)})
                row.update({"M_gm_kg": m["M_gm_kg"], "M_gm_smooth_kg": m["M_gm_smooth_kg"], "R_100_HD": m["R_100_HD"],
                            "joints_at_bound": ",".join(f"{j + 1}{'L' if at_bound(t, x) == 'lower' else 'U'}"
                                                        for j, x in enumerate(rr) if at_bound(t, x))})
            rows.append(row)
            o = opt.loc[t]
            t4.append({"technology": t, "ratio_global_opt": o.ratio_opt, "M_gm_global_kg": o.M_gm_opt_kg,
                       "R_global": o.R_100_HD_opt, "M_gm_six_ratios_kg": row.get("M_gm_kg", np.nan),
                       "R_six_ratios": row.get("R_100_HD", np.nan),
                       # ratio of the Eq 54 factors = M_gm(one ratio) / M_gm(six ratios)
                       "gain_factor": row.get("R_100_HD", np.nan) / o.R_100_HD_opt})
        table3 = ctx.table("table3_per_joint_ratios", pd.DataFrame(rows))
        table4 = ctx.table("table4_R_one_vs_six", pd.DataFrame(t4))
    return PerJoint(table3, table4)
