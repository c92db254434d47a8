"""build_report: every analysis in an order that overlaps the sweeps with this process's work;
ReportRun: how a report is run (sample, grid, workers, readings, ...)."""
from __future__ import annotations

import dataclasses
import functools
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from codesign.codegen.build import cache_root
from codesign.metric.sampling import SampleSpec
from codesign.study.report.comparison import paper_comparison
from codesign.study.report.context import ReportContext
from codesign.study.report.cycle import (CHECKS_STEP, CODESIGN_CHECK_STEP, codesign_check, cycle_results,
                                         fixed_design_checks, joined_checks, solve_cycle)
from codesign.study.report.cycle_front import as_front, front_record
from codesign.study.report.distribution import distribution
from codesign.study.report.global_ratio import global_points, global_ratio
from codesign.study.report.grids import (CYCLE_FIGURES, CYCLE_TABLES, GRIDS, TASK_FIGURES, TASK_TABLES, TECHS,
                                         ReportGrid)
from codesign.study.report.lane import Lane
from codesign.study.report.page import PageInputs, write_page
from codesign.study.report.parallel import one_thread_per_worker, serial_openmp_in_this_thread
from codesign.study.report.per_joint import per_joint, solve_per_joint
from codesign.study.report.reach import reach_map, reach_points
from codesign.study.report.reachable import reachable
from codesign.study.report.safety import safe_speeds
from codesign.study.report.sensitivity import SENS, sensitivity, sensitivity_points
from codesign.study.report.task import solve_tasks, task_front_after_tasks, task_results
from codesign.study.report.wrist import wrist_at_elbow, wrist_points


TASKS_STEP = "task problems (IPOPT solves)"                       # timing rows
TASK_FRONT_STEP = "payload Pareto front (IPOPT solves along the front)"


def _cache_entries():
    root = cache_root()
    return {p.name for p in root.iterdir()} if root.exists() else set()


@dataclass(frozen=True)
class ReportRun:
    """How one report is run (everything build_report needs but its output folder).

    sample: the pose sample of every analysis (codesign.metric.sampling.SampleSpec);
    docs_page: also write the page to this file (its PNGs to that folder's figures/), None: not;
    scheduler: a Dask scheduler address for the sweeps, None: a local process pool;
    workers: local worker processes, None: the CPU count (as codesign.study.sweep.run_sweep);
    progress: print progress lines and the timing breakdown;
    grid: grid sizes, starts and the cycle front's bounds (ReportGrid);
    command: the command line recorded on the page, None: the equivalent Python call;
    readings: overrides (reading name -> value in its own unit, e.g.
    codesign.records.readings_file.base_overrides("paper")) applied to every analysis, None: none.
    """
    sample: SampleSpec = SampleSpec()
    docs_page: str | Path | None = None
    scheduler: str | None = None
    workers: int | None = None
    progress: bool = True
    grid: ReportGrid = ReportGrid()
    command: str | None = None
    readings: Mapping | None = None


def as_run(run: ReportRun | SampleSpec = ReportRun(), **fields) -> ReportRun:
    """build_report's run: `run` (a SampleSpec: ReportRun(sample=run)) with `fields` (ReportRun's
    field names) over it; an unknown field is a TypeError naming it."""
    run = ReportRun(sample=run) if isinstance(run, SampleSpec) else run
    if not isinstance(run, ReportRun):
        raise TypeError(f"build_report: run: expected a ReportRun or a SampleSpec, got {type(run).__name__}")
    unknown = set(fields) - {f.name for f in dataclasses.fields(ReportRun)}
    if unknown:
        raise TypeError(f"build_report: unknown keyword {', '.join(sorted(unknown))} (ReportRun's fields: "
                        f"{', '.join(f.name for f in dataclasses.fields(ReportRun))})")
    return dataclasses.replace(run, **fields) if fields else run


def _cores_left(ctx, *lanes) -> int | None:
    """Workers of a background sweep that starts while lanes solve: the run's --workers if given,
    else the cores the lanes and this process leave (at least one). On 2 cores, the sensitivity
    windows' two workers used 4.7 CPU-s more than one (each reads and builds its share of 54
    configurations) and ended no sooner, the lanes having the cores (benchmarks/report_process_cpu.py)."""
    if ctx.workers or ctx.scheduler is not None:
        return ctx.workers
    busy = 1 + sum(len(x) if isinstance(x, list) else x is not None for x in lanes)
    return max(1, (os.cpu_count() or 1) - busy)


def _python_call(out_dir, run: ReportRun) -> str:
    """The Python call that repeats this run (the page's command when none is given)."""
    fields = [f"sample=SampleSpec(n_raw={run.sample.n_raw}, seed={run.sample.seed})"]
    fields += [f"docs_page={str(run.docs_page)!r}"] if run.docs_page else []
    fields += [f"grid={run.grid!r}"] if run.grid != ReportGrid() else []
    fields += [f"readings={dict(run.readings)!r}"] if run.readings else []
    return (f"python -c \"from codesign.study.report import ReportGrid, ReportRun, build_report; "
            f"from codesign.metric.sampling import SampleSpec; "
            f"build_report({str(out_dir)!r}, ReportRun({', '.join(fields)}))\"")


def build_report(out_dir, run: ReportRun | SampleSpec = ReportRun(), **fields) -> dict:
    """Run every analysis, write figures, tables and the results page; return the tables.

    out_dir: output folder (figures/, tables/, sweeps/, solves/, results.md); run: how (ReportRun).
    The keywords of earlier releases still work: `fields` are ReportRun's fields over `run`, and a
    SampleSpec as `run` is ReportRun(sample=...), so build_report(out, SampleSpec(n_raw=3000),
    grid=g) is build_report(out, ReportRun(sample=SampleSpec(n_raw=3000), grid=g)).

    With grid.beyond_paper off, sections 10 and 11 (the task problems, the payload front and the
    safe cycle time) are not run, and the page has sections 1 to 9 and the timing; with
    grid.cycle_section off, section 11 (the safe cycle time) is not run: sections 1 to 10.

    Order: the grids of the global-ratio, wrist and reach analyses run as one background sweep,
    and the cycle co-design, its Pareto front, and the task problems with their payload front each
    in a lane (a worker process), while this process builds its evaluators and solves the per-joint
    problems; as soon as the first sweep has ended, the sensitivity windows (which need its optima)
    run as a second background sweep (on the cores the lanes leave, _cores_left) and the cycle
    section's fixed-design profiles in a fourth lane (then the co-design's own, as soon as it is
    solved), while this process draws the figures and does the analytic analyses and the
    sensitivity; whatever waits on a lane comes last.
    """
    run = as_run(run, **fields)
    sample, grid, docs_page, progress = run.sample, run.grid, run.docs_page, run.progress
    t0 = time.perf_counter()
    before = _cache_entries()
    ctx = ReportContext(out_dir, sample, grid, run.scheduler, run.workers, progress, run.readings)
    ctx.defer_figures = True
    with one_thread_per_worker(run.scheduler is None), ctx.backgrounds_stopped_on_error():
        with ctx.timed("setup: pose sample"):
            s = ctx.sample()
            ctx.log(f"sample: {s.n:,} poses of {s.n_raw:,} ({100 * s.filtered_fraction:.2f} % filtered)")
        # one task per model configuration: each worker builds a configuration once
        bg = ctx.sweep_background(GRIDS, global_points(ctx) + wrist_points(ctx) + reach_points(ctx), chunk=10 ** 6,
                                  label="global ratio, wrist and reach grids")
        beyond, cycle = grid.beyond_paper, grid.cycle
        # the cycle's solves (the longest chains of solves) in processes of their own beside this one's:
        # the co-design and the front are independent, and one lane for both left a core idle
        lanes = [Lane(ctx, "cycle co-design", [("cycle co-design (IPOPT solve of the task path)", solve_cycle)]),
                 Lane(ctx, "cycle-time Pareto front", [("cycle-time Pareto front (IPOPT solves along the front)",
                                                        front_record)])] if cycle else []
        # the task problems and their payload front (one chain: the front starts from the Gen2 solve) in
        # a lane too: solved here, they kept this process from the first sweep's analyses and from
        # starting the second sweep, and without the cycle's lanes a core then idled (--no-cycle, one run
        # each: 43.3 s against 39.0 s)
        task_lane = Lane(ctx, "task problems and the payload front", [
            (TASKS_STEP, solve_tasks), (TASK_FRONT_STEP, task_front_after_tasks)]) if beyond else None
        with serial_openmp_in_this_thread():       # the workers have both cores
            with ctx.timed("setup: evaluators of this process (8 configurations)"):
                for t in TECHS:
                    ctx.evaluator(t)
                    ctx.evaluator(t, wrist=True)
            with ctx.timed("per-joint IPOPT solves (Table 3)"):
                solves = solve_per_joint(ctx)
            bg.result()
        gr = global_ratio(ctx)
        # the cycle section's fixed-design profiles (the section-1 optima, so only now) in a lane of
        # their own, beside the cycle's solves; the co-design's row follows in the same process
        checks = Lane(ctx, "safe cycle time: fixed designs", [
            (CHECKS_STEP, functools.partial(fixed_design_checks, designs=gr.designs()))]) if cycle else None
        wr = wrist_at_elbow(ctx, gr)
        rm = reach_map(ctx)
        bg = ctx.sweep_background(SENS, sensitivity_points(ctx, gr, rm), chunk=2 * grid.window_points,
                                  label="sensitivity windows", workers=_cores_left(ctx, lanes, task_lane, checks))
        with serial_openmp_in_this_thread():
            pj = per_joint(ctx, gr, solves)
            ss = safe_speeds(ctx, gr)
            rf = reachable(ctx, gr)
            dist = distribution(ctx, gr)
            with ctx.timed("figures (PNG + PDF)"):
                ctx.draw_deferred()
            bg.result()
            sens = sensitivity(ctx, gr, rm)       # while the lanes solve
            # section 8's figure now, beside the lanes, rather than after them with a core idle
            with ctx.timed("figures of section 8 (PNG + PDF)"):
                ctx.draw_deferred()
            if cycle:
                # the co-design's profiles as soon as it is solved (the checks lane has its N and 2N
                # NLPs built), beside the front's and the task lane's last solves
                (cycle_solve,) = lanes[0].result()
                (fixed,) = checks.result(keep=True)
                checks.then("safe cycle time: the co-design", [
                    (CODESIGN_CHECK_STEP, functools.partial(codesign_check, solved=cycle_solve))])
                (cycle_front,) = lanes[1].result()
                cycle_front = as_front(ctx, cycle_front)
            tk = None
            if beyond:                           # the figures above were drawn while the task lane solved
                task_solves, task_front = task_lane.result()
                tk = task_results(ctx, task_solves, task_front)
                # section 10's figures while the co-design's profiles may still be solving
                with ctx.timed("figures of section 10 (PNG + PDF)"):
                    ctx.draw_deferred()
            cy = None
            if cycle:
                (co,) = checks.result()
                cy = cycle_results(ctx, gr, cycle_solve, cycle_front, joined_checks(fixed, co))
            with ctx.timed("figures of section 11 (PNG + PDF)"):
                ctx.draw_deferred()
        ctx.defer_figures = False
        pc = paper_comparison(ctx, gr, wr, rm, pj)
    compiled = len(_cache_entries() - before)
    total = time.perf_counter() - t0
    tm = ctx.table("timing", pd.DataFrame(ctx.timings + [
        {"analysis": "total (wall, before writing the page)", "time_s": total,
         "points_computed": len(ctx.computed_keys),
         "points_resumed": len(ctx.found_keys - ctx.computed_keys)}]))
    command = run.command if run.command is not None else _python_call(out_dir, run)
    t_page = time.perf_counter()
    write_page(ctx, PageInputs(command, global_ratio=gr, reach=rm, wrist=wr, per_joint=pj, safe_speeds=ss,
                               reachable=rf, distribution=dist, sensitivity=sens, comparison=pc, timing=tm,
                               compiled=compiled, task=tk, cycle=cy, docs_page=docs_page))
    t_page = time.perf_counter() - t_page
    # an earlier whole report's section 10 or 11 is not left beside a page without it
    tables_off = (() if beyond else TASK_TABLES) + (() if cycle else CYCLE_TABLES)
    figures_off = (() if beyond else TASK_FIGURES) + (() if cycle else CYCLE_FIGURES)
    for name in tables_off:
        (ctx.out / "tables" / f"{name}.csv").unlink(missing_ok=True)
    for name in figures_off:
        for ext in ("png", "pdf"):
            (ctx.out / "figures" / f"{name}.{ext}").unlink(missing_ok=True)
    if progress:
        print("\ntiming breakdown (wall s; background sweeps overlap the rows after them):")
        for r in tm.itertuples():
            print(f"  {r.analysis:<72s} {r.time_s:7.1f}   sweep points computed {r.points_computed:4d}, "
                  f"resumed {r.points_resumed:4d}")
        print(f"  {'page (markdown, figure copies)':<72s} {t_page:7.1f}")
        print(f"  compiled libraries built during the run: {compiled}")
        print(f"wrote {ctx.out}/results.md" + (f" and {docs_page}" if docs_page else ""))
    return ctx.tables
