"""Solving declared design problems with IPOPT (CasADi nlpsol), multistart, honestly reported.

A start counts as converged only when IPOPT returns Solve_Succeeded; a result claims an
optimum only if some start converged. The NLP itself is codesign.solve.nlp; the result
object codesign.solve.result; its files codesign.solve.outputs.
"""
from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from codesign.infra import interrupt
from codesign.infra.provenance import versions
from codesign.infra.transaction import check_writable, output_transaction
from codesign.problem import Problem
from codesign.solve.nlp import DesignNLP
from codesign.solve.outputs import write_result
from codesign.solve.result import SolveResult


def solve(problem: Problem, out_dir=None, progress=print, sample=None) -> SolveResult:
    """Solve a declared problem by IPOPT multistart and return a SolveResult.

    out_dir: if given, the result's files are also written there (codesign.solve.outputs);
    progress: called with one line of text per event; sample: a PoseSample to use instead
    of drawing the problem's own.

    out_dir is a transaction (codesign.infra.transaction): checked writable before any work,
    written in a fresh folder beside it and swapped in whole when the solve has ended, so a
    SIGINT, SIGTERM or crash leaves the earlier result as it was (the whole folder is
    replaced: other files in it go; the CLI refuses a --out that holds any). SIGINT and SIGTERM raise
    codesign.infra.interrupt.Interrupted (a KeyboardInterrupt) and stop the multistart."""
    if out_dir is not None:
        check_writable(out_dir)
    with interrupt.handling():
        interrupt.reset()
        t0 = time.perf_counter()
        nlp = DesignNLP(problem, sample)
        t_setup = time.perf_counter() - t0
        log_dir = Path(tempfile.mkdtemp(prefix="codesign-ipopt-"))
        try:
            result = _solve(problem, nlp, log_dir / "ipopt.log", progress, t0, t_setup)
        finally:
            shutil.rmtree(log_dir, ignore_errors=True)
        if out_dir is not None:
            with output_transaction(out_dir) as stage:
                write_result(result, stage, nlp)
    return result


def _solve_start(nlp, k, z0):
    """One start; a signal that IPOPT swallowed (it turns an exception raised in a callback
    into a failed start or a CasADi error) is raised here instead."""
    try:
        st = nlp.solve_from(k, z0)
    except Exception:
        interrupt.check()
        raise
    interrupt.check()
    return st


def _solve(problem, nlp, ipopt_log, progress, t0, t_setup) -> SolveResult:
    nlp.build(ipopt_log)
    starts = []
    zs = nlp.starts()
    progress(f"{problem.name}: {nlp.sample.n} poses, {nlp.nx} variables, {len(zs)} starts "
             f"(setup {t_setup:.1f} s)")
    log_lines = []
    for k, z0 in enumerate(zs):
        offset = ipopt_log.stat().st_size if ipopt_log.exists() else 0
        st = _solve_start(nlp, k, z0)
        starts.append(st)
        if ipopt_log.exists():                # IPOPT appends: keep only this start's part
            with open(ipopt_log) as fh:
                fh.seek(offset if ipopt_log.stat().st_size >= offset else 0)
                log_lines.append(f"===== start {k} =====\n" + fh.read())
        obj = "nan" if st.objective is None else f"{st.objective:.6g}"
        progress(f"  start {k + 1}/{len(zs)}: {st.status:<28s} objective {obj:>12s}  "
                 f"{st.iterations:4d} it  {st.time_s:6.2f} s")
    converged = [s for s in starts if s.status == "converged"]
    spec = nlp.objective_metric
    ev_calls = nlp._obj.cached.calls
    common = dict(problem=problem.name, problem_file=str(problem.path), description=problem.description,
                  objective_kind=problem.objective.kind, objective_sense=spec.sense, objective_unit=spec.unit,
                  starts=starts, nfev=ev_calls, log="\n".join(log_lines))
    solver = {"name": "ipopt", "multistart": len(zs), "seed": problem.solver.seed, "n_converged": len(converged),
              "options": nlp.options, "objective_evaluations": ev_calls, "setup_time_s": t_setup}
    provenance = {"versions": versions(), "problem_sha256": problem.sha256,
                  "seed": problem.sample.seed, "sample_n_raw": problem.sample.n_raw,
                  "n_poses": nlp.sample.n, "filtered_fraction": nlp.sample.filtered_fraction,
                  "readings": problem.readings.as_dict(), "technologies": list(problem.technologies),
                  "wrist_delocalised": problem.wrist_delocalised}
    if converged:
        best = min(converged, key=lambda s: spec.sign * s.objective)
        x = np.array(best.x)
        result = SolveResult(status="converged", success=True,
                             message=f"{len(converged)}/{len(zs)} starts converged; best is start {best.index}",
                             x=x, fun=best.objective, design=nlp.design_dict(best.x), metrics=nlp.metrics(x),
                             best_start=best.index, nit=best.iterations, maxcv=best.constraint_violation,
                             **common)
    else:
        statuses = sorted({s.status for s in starts})
        least = min(starts, key=lambda s: s.constraint_violation)
        status = statuses[0] if len(statuses) == 1 else "failed: " + ", ".join(statuses)
        result = SolveResult(status=status, success=False, message=f"no start converged ({', '.join(statuses)})",
                             x=None, fun=None, design=None, metrics=None, best_start=None,
                             nit=least.iterations, maxcv=least.constraint_violation,
                             last_iterate={"design": nlp.design_dict(least.x), "objective": least.objective,
                                           "constraint_violation": least.constraint_violation}, **common)
    result.solver = dict(solver, total_time_s=time.perf_counter() - t0)
    result.provenance = provenance
    return result
