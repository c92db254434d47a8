"""A lane of the report: a few of its steps in one worker process of their own, beside this
process's steps and the background sweeps (the machine's cores are shared by all three).

The lane's steps are module-level functions step(ctx) -> a picklable record (JSON-like: a
result.json record, a front's rows; a later step reads the earlier steps' records of its lane as
ctx.lane_records), run in a spawned process (as the sweeps' workers: a forked
child of a process that has run OpenMP hangs in libgomp) on a ReportContext of the same output
folder, sample, grid and readings. Their timing rows come back with the records and take the
lane's place in this run's timing table. A lane is stopped like a background sweep
(ReportContext.stop_backgrounds: an error or a signal here ends its process, whose solves then
leave their earlier results as they were).
"""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import time

from codesign.infra import interrupt
from codesign.study.report.context import ReportContext
from codesign.study.report.parallel import serial_openmp_in_this_thread
from codesign.study.sweep import _stop


def _run_steps(out_dir, spec, grid, readings, progress, steps) -> dict:
    """In the lane's process: each (label, step) timed on a context of the report's output folder."""
    ctx = ReportContext(out_dir, spec, grid, None, None, progress, dict(readings))
    ctx.log_prefix = "[report lane]"
    ctx.keep_fresh_times = False                  # the report's own process records them (one writer)
    records = ctx.lane_records = []               # a later step may build on an earlier one's record
    # SIGTERM (the report stopping its lanes) raises here too, outside a solve: a compiler this
    # process started is then ended with it (codegen.build.run_compiler), not left running
    with interrupt.ends_worker(), serial_openmp_in_this_thread():   # one core's share: the others have the rest
        for label, step in steps:
            with ctx.timed(label):
                records.append(step(ctx))
    return {"records": records, "timings": ctx.timings}


class Lane:
    """steps (label, step) run in one worker process from now on; result() waits for their records;
    then() gives the same process more steps."""

    def __init__(self, ctx: ReportContext, label: str, steps):
        self.ctx = ctx
        self.ex = cf.ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
        self.future, self._ended = None, False
        self._submit(label, steps)
        ctx.backgrounds.append(self)

    def _submit(self, label, steps):
        ctx = self.ctx
        self.record = {"analysis": f"lane: {label} (a worker process; overlaps the rows below it)",
                       "time_s": 0.0, "points_computed": 0, "points_resumed": 0}
        ctx.timings.append(self.record)            # listed where it starts; its steps follow it
        self.t0 = time.perf_counter()
        self.future = self.ex.submit(_run_steps, ctx.out, ctx.spec, ctx.grid, ctx.readings, ctx.progress, list(steps))

    def then(self, label: str, steps) -> "Lane":
        """More steps in this lane's process, after result(keep=True): its imports, loaded libraries
        and built NLPs (codesign.path.topp.ToppNLP.shared) serve them. The timing table lists them as
        a lane of their own, from now on."""
        if self._ended:
            raise RuntimeError("Lane.then: the lane's process has ended (result() without keep)")
        if self.future is not None:
            raise RuntimeError("Lane.then: the lane's earlier steps have not been collected (result(keep=True))")
        self._submit(label, steps)
        return self

    def stop(self):
        """End the lane's process now (the run is ending on an error or a signal)."""
        if self.future is not None and not self.future.done():
            _stop(self.ex, [self.future])
        self.ex.shutdown(wait=True)
        self._ended = True

    def result(self, keep: bool = False) -> list:
        """The steps' records, in order (an error of a step is raised here). keep: the process stays
        for then()'s steps (an idle process until then; stop() or the last result() ends it)."""
        try:
            out = self.future.result()
        except BaseException:
            # a signal while waiting: end the running steps' process now (the shutdown below and
            # stop() would otherwise wait for its solve to end)
            if not self.future.done():
                self.stop()
            raise
        finally:
            self.future = None
            if not keep:
                self.ex.shutdown(wait=True)
                self._ended = True
        self.record["time_s"] = time.perf_counter() - self.t0
        self.ctx.close_timing(self.record)
        at = self.ctx.timings.index(self.record) + 1
        for k, rec in enumerate(out["timings"]):
            rec["analysis"] = f"{rec['analysis']} (in the lane)"
            self.ctx.close_timing(rec)
            self.ctx.timings.insert(at + k, rec)
        self.ctx.log(f"{self.record['analysis']}: {self.record['time_s']:.1f} s")
        return out["records"]
