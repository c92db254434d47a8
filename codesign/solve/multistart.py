"""Solving declared design problems with IPOPT (CasADi nlpsol), multistart, honestly reported.

A start counts as converged only when IPOPT returns Solve_Succeeded (the one definition,
codesign.solve.ipopt.converged); a result claims an optimum only if some start converged. The NLP itself is codesign.solve.nlp; the result
object codesign.solve.result; its files codesign.solve.outputs.
"""
from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

import codesign.solve.ipopt as ipopt
from codesign.infra import interrupt
from codesign.infra.provenance import versions
from codesign.infra.transaction import check_writable, output_transaction
from codesign.problem import Problem
from codesign.solve.ipopt import StartOutput, iteration_reporter, run_start
from codesign.solve.nlp import DesignNLP
from codesign.solve.outputs import append_start, write_result
from codesign.solve.result import SolveResult
from codesign.solve.staged import middle_size, presolve_plan, solve_staged, subsample_curvature, warm_start


def solve(problem: Problem, out_dir=None, progress=print, sample=None, overrides=None, figure=True,
          warm=None) -> SolveResult:
    """Solve a declared problem by IPOPT multistart and return a SolveResult.

    out_dir: if given, the result's files are also written there (codesign.solve.outputs),
    and starts.csv / solve.log are appended as each start ends; progress: called with one
    line of text per event (each start, and IPOPT's iteration, objective and constraint
    violation every codesign.solve.ipopt.PROGRESS_EVERY_S while a start runs); sample: a PoseSample to use
    instead of drawing the problem's own; overrides: what the command line changed over the
    problem file (recorded as result.json `overrides`); figure: also write out_dir/distribution.png
    (False: the report's own solves, whose page draws its own figures: 0.25 s each, the first of a
    process 0.8 s with matplotlib's import); warm: IPOPT's primal-dual point of a nearby problem of the
    same NLP layout (SolveResult.warm_state of the last point of a front, codesign.study.pareto) for
    the first start (its first stage, with its multipliers and profile: a few iterations instead of a
    cold start's tens); a warm start that does not fit the layout or does not converge leaves the
    starts cold, as without it. With
    `[solver] presolve_poses` > 0 and a sample of at least 4 x staged.MIN_POSES poses, the starts
    run on a sub-sample and the best is refined on the full sample
    (codesign.solve.staged.presolve_plan; result.solver["path"] says which path was taken and why).

    out_dir is a transaction (codesign.infra.transaction): checked writable before any work,
    written in a fresh folder beside it (where starts.csv and solve.log grow as each start
    ends) and swapped in whole when the solve has ended, so a SIGINT, SIGTERM or crash leaves
    the earlier result as it was (the whole folder is replaced: other files in it go; the CLI
    refuses a --out that holds any). SIGINT and SIGTERM raise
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
            if out_dir is None:
                result = _solve(problem, nlp, log_dir / "ipopt.log", progress, t0, t_setup, warm=warm)
                result.overrides = dict(overrides or {})
            else:
                with output_transaction(out_dir) as stage:
                    progress(f"  starts.csv and solve.log grow in {stage} while the solve runs")
                    on_start = lambda st, log: append_start(stage, st, nlp.names, log)  # noqa: E731
                    result = _solve(problem, nlp, log_dir / "ipopt.log", progress, t0, t_setup, on_start, warm)
                    result.overrides = dict(overrides or {})
                    write_result(result, stage, nlp, figure=figure)
        finally:
            shutil.rmtree(log_dir, ignore_errors=True)
    return result


def _solve(problem, nlp, ipopt_log, progress, t0, t_setup, on_start=None, warm=None) -> SolveResult:
    zs = nlp.starts()
    n_sub, why = presolve_plan(problem, nlp.sample.n)
    progress(f"{problem.name}: {nlp.sample.n} poses, {nlp.nx} variables, {len(zs)} starts "
             f"(setup {t_setup:.1f} s)")
    n_mid = middle_size(problem, nlp.sample.n, n_sub)
    path = {"kind": "staged" if n_sub else "full", "presolve_poses": n_sub, "middle_poses": n_mid, "reason": why,
            "warm_start": warm is not None}      # a nearby problem's primal-dual point for the first start
    middle = f" on {n_mid} poses, then" if n_mid else ""
    progress(f"  path: staged, every start on {n_sub} poses ({why}), the best refined{middle} on all {nlp.sample.n}"
             if n_sub else f"  path: full-sample multistart ({why})")
    extra = {}
    if n_sub:
        starts, log_lines, converged, extra = solve_staged(nlp, zs, n_sub, ipopt_log, progress, on_start, warm)
    else:
        starts, log_lines = [], []
        output = StartOutput(ipopt_log, progress, on_start)
        t_loop = time.perf_counter()
        curvature = subsample_curvature(nlp)      # a [path] NLP's metric curvature from a sub-sample
        if warm is not None:
            st_text = warm_start(nlp, zs[0], warm, f"warm start 1/{len(zs)}", output, (t_loop, 1, len(zs)),
                                 ipopt.converged, curvature_from=curvature)
            if st_text is not None:
                starts.append(st_text[0])
                log_lines.append(st_text[1])
                if ipopt.converged(st_text[0]):
                    zs = []                  # the warm start stands for the starts
        if zs:
            nlp.build(ipopt_log, progress=iteration_reporter(progress, "start"), curvature_from=curvature)
        for k, z0 in enumerate(zs):
            st, text = run_start(nlp, k, z0, f"start {k + 1}/{len(zs)}", output, clock=(t_loop, k + 1, len(zs)))
            starts.append(st)
            log_lines.append(text)
        converged = [s for s in starts if ipopt.converged(s)]
    spec = nlp.objective_metric
    ev_calls = nlp.objective_evaluations
    common = dict(problem=problem.name, problem_file=str(problem.path), description=problem.description,
                  objective_kind=problem.objective.kind, objective_sense=spec.sense, objective_unit=spec.unit,
                  starts=starts, nfev=ev_calls, log="\n".join(log_lines))
    message = extra.pop("message", None)
    extra["path"] = path
    solver = {"name": "ipopt", "multistart": len(zs), "seed": problem.solver.seed, "n_converged": len(converged),
              "options": nlp.options, "objective_evaluations": ev_calls, "setup_time_s": t_setup, **extra}
    provenance = {"versions": versions(), "problem_sha256": problem.sha256,
                  "seed": problem.sample.seed, "sample_n_raw": problem.sample.n_raw,
                  "n_poses": nlp.sample.n, "filtered_fraction": nlp.sample.filtered_fraction,
                  "readings": problem.readings.as_dict(), "technologies": list(problem.technologies),
                  "wrist_delocalised": problem.wrist_delocalised,
                  "catalogue": {"sources": list(nlp.model.catalogue.sources), "key": nlp.model.catalogue.key}}
    if converged:
        best = min(converged, key=lambda s: spec.sign * s.objective)
        x = np.array(best.x)
        result = SolveResult(status=ipopt.CONVERGED, success=True,
                             message=message or f"{len(converged)}/{len(zs)} starts converged; best is start {best.index + 1}",
                             x=x, fun=best.objective, design=nlp.design_dict(best.x), metrics=nlp.metrics(x),
                             best_start=best.index + 1, nit=best.iterations, maxcv=best.constraint_violation,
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
    if converged:
        # here: solve.explain imports solve.multistart (a cycle)
        from codesign.solve.explain import explain
        result.explanation, result.warnings = explain(nlp, best, result.metrics)
        # here: solve.explain imports solve.multistart (a cycle)
        from codesign.solve.explain import baseline_of
        t_base = time.perf_counter()
        result.baseline, result.region_effect = baseline_of(nlp, result.metrics)
        solver["baseline_time_s"] = time.perf_counter() - t_base     # the reference design's evaluation
    result.solver = dict(solver, total_time_s=time.perf_counter() - t0)
    result.provenance = provenance
    result.nlp = nlp
    return result
