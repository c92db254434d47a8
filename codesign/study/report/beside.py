"""A whole report in a worker process beside this process's own: `codesign report --fidelity` runs
its paper-preset report so, while this process runs the default one. The two share the cores and
each fills the other's idle time (a report alone leaves a core idle in parts: its start, its
waits on its sweeps, its tail of figures). Its output folder is its own (OUT/preset_paper), so
nothing is written twice; its compiled libraries go to the shared compile cache, whose entries are
written atomically and content-keyed (two processes building one library write the same file).

A stop (an error or a signal here) sends the worker SIGTERM: it raises Interrupted there
(codesign.infra.interrupt), so the worker's report stops its own sweeps and lanes before it ends;
it is killed if it has not ended within STOP_WAIT_S.
"""
from __future__ import annotations

import concurrent.futures as cf
import multiprocessing

from codesign.infra import interrupt
from codesign.study.sweep import _stop

STOP_WAIT_S = 60.0      # s for a stopped worker to end its own workers before it is killed


def _run_report(out_dir, run):
    """build_report(out_dir, run) in the worker; SIGINT and SIGTERM raise Interrupted in it."""
    # lazy: the worker's own import of the report (this module is imported by the CLI before it)
    from codesign.study.report.build import build_report
    with interrupt.ends_worker():
        return build_report(out_dir, run)


class ReportBeside:
    """build_report(out_dir, run) started now in a spawned worker process (a forked child of a
    process that has run OpenMP hangs in libgomp); result() waits for its tables."""

    def __init__(self, out_dir, run, target=None):
        """target: a module-level function (out_dir, run) -> result run in the worker instead of
        build_report (under interrupt.handling, as _run_report does)."""
        self.ex = cf.ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
        self.future = self.ex.submit(target or _run_report, str(out_dir), run)

    def result(self) -> dict:
        """The report's tables (an error of the report is raised here)."""
        try:
            return self.future.result()
        finally:
            self.ex.shutdown(wait=True)

    def stop(self):
        """End the worker now (this process's report failed or was interrupted)."""
        if not self.future.done():
            _stop(self.ex, [self.future], wait_s=STOP_WAIT_S)
        self.ex.shutdown(wait=True)
