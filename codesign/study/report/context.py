"""The run context of one report: output folders, pose sample, evaluators, sweep runner, outputs.

It holds what every analysis shares (where to write, which sample, compiled evaluators, the
sweep checkpoints, timings) and records what was written (tables, figure captions). Analysis
results are not kept here: each analysis returns its own and later analyses take it as an
argument.
"""
from __future__ import annotations

import contextlib
import json
import os
import platform
import sys
import threading
import time
from pathlib import Path

import pandas as pd

from codesign.infra.atomic import atomic_savefig, atomic_write
from codesign.metric.evaluator import WorkspaceEvaluator
from codesign.metric.evaluator_cache import load_sample
from codesign.metric.sampling import SampleSpec
from codesign.metric.workspace import design_metrics
from codesign.model.arm_model import ArmModel
from codesign.records.readings import Readings
from codesign.study.report.grids import ARM, REGION, ReportGrid
from codesign.study.report.parallel import partition_points, serial_openmp_in_this_thread
from codesign.study.report.style import DPI
from codesign.study.sweep import load_points, run_sweep

# how long a stopped background sweep may take to end (its worker processes are terminated at once;
# a task on a Dask cluster is cancelled)
STOP_WAIT_S = 30.0


def _cpu_model() -> str:
    """The CPU model name (Linux /proc/cpuinfo; the platform's processor string elsewhere)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def _load() -> float | None:
    """The 1-minute load average (None where the platform has none)."""
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else None


class ReportContext:
    """State of one report run shared by the analyses (see the module docstring)."""

    def __init__(self, out_dir, sample: SampleSpec = SampleSpec(), grid: ReportGrid = ReportGrid(),
                 scheduler=None, workers=None, progress=True, readings=None):
        self.out = Path(out_dir)
        # readings overrides of the whole run (a preset or readings file: name -> value); every
        # sweep point, evaluator and solve of the report uses them, under any row-specific ones
        self.readings = tuple(sorted(dict(readings or {}).items()))
        for d in ("figures", "tables", "sweeps", "solves"):
            (self.out / d).mkdir(parents=True, exist_ok=True)
        self.spec, self.grid = sample, grid
        self.scheduler, self.workers, self.progress = scheduler, workers, progress
        self.load_at_start = _load()                 # the page states the machine and its load beside the times
        self.tables: dict[str, pd.DataFrame] = {}    # written so far (build_report returns them)
        self.figures: dict[str, str] = {}            # written so far: name -> caption
        self.timings: list[dict] = []
        self.defer_figures = False
        self._deferred = []
        self._evs = {}
        self._samples = {}                  # sample(): spec -> PoseSample
        self.computed_keys, self.found_keys = set(), set()
        self._cur = None
        self.backgrounds: list = []                  # background sweeps and lanes started (stop_backgrounds)
        self.log_prefix = "[report]"                 # a lane's process prints its own (codesign.study.report.lane)
        self.keep_fresh_times = True                 # False in a lane: the report's process keeps them

    # -- bookkeeping
    def log(self, msg):
        if self.progress:
            print(f"{self.log_prefix} {msg}", flush=True)

    @contextlib.contextmanager
    def timed(self, name):
        rec = {"analysis": name, "time_s": 0.0, "points_computed": 0, "points_resumed": 0,
               "solves_computed": 0, "solves_resumed": 0}
        prev, self._cur = self._cur, rec
        t = time.perf_counter()
        try:
            yield rec
        finally:
            rec["time_s"] = time.perf_counter() - t
            self._cur = prev
            self.close_timing(rec)
            self.timings.append(rec)
            self.log(f"{name}: {rec['time_s']:.1f} s ({rec['points_computed']} sweep points computed, "
                     f"{rec['points_resumed']} resumed)")

    # -- outputs
    def table(self, name, df: pd.DataFrame):
        self.tables[name] = df
        atomic_write(self.out / "tables" / f"{name}.csv", df.to_csv(index=False))
        return df

    def count_solve(self, resumed: bool, n: int = 1):
        """Count `n` IPOPT solves of the current timed step as computed now or resumed from an
        earlier run's result files (the step's time then says nothing about their cost)."""
        if self._cur is not None:
            self._cur["solves_resumed" if resumed else "solves_computed"] += n

    def close_timing(self, rec):
        """Mark a finished step `resumed` if any of its work came from checkpoints, and give its
        `fresh_time_s`: its own time when it resumed nothing, else the time the same step took in
        the last run of this output folder that did all its work (None if there was none).
        Fresh times are kept in OUT/timings_fresh.json per step, sample and grid, with the CPU
        model and load they were measured at."""
        rec.setdefault("solves_computed", 0)
        rec.setdefault("solves_resumed", 0)
        rec["resumed"] = bool(rec["points_resumed"] or rec["solves_resumed"])
        if not self.keep_fresh_times:
            return
        path = self.out / "timings_fresh.json"
        try:
            store = json.loads(path.read_text()) if path.exists() else {}
        except json.JSONDecodeError:
            store = {}
        key = f"{rec['analysis']} | sample {self.spec.key()} | {self.grid!r} | readings {self.readings!r}"
        if rec["resumed"]:
            fresh = store.get(key)
            rec["fresh_time_s"] = None if fresh is None else fresh["time_s"]
            rec["fresh_measured"] = None if fresh is None else fresh["measured"]
            return
        rec["fresh_time_s"] = rec["time_s"]
        rec["fresh_measured"] = "this run"
        now = _load()
        load = "" if now is None else f", load {now:.2f}"
        store[key] = {"time_s": rec["time_s"],
                      "measured": f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {_cpu_model()}{load}"}
        atomic_write(path, json.dumps(store, indent=1))

    def machine(self) -> str:
        """Where the run's times were measured: CPU model, core count, and the 1-minute load
        average at the start of the run and now (a shared machine's times scale with its load)."""
        now = _load()
        load = "" if now is None else f"; load average (1 min) {self.load_at_start:.1f} at the start, {now:.1f} at the end"
        return f"{_cpu_model()}, {os.cpu_count()} CPUs{load}"

    def draw(self, fn, *args):
        """Draw a figure now, or later (build_report defers figures to overlap a sweep)."""
        if self.defer_figures:
            self._deferred.append((fn, args))
        else:
            fn(self, *args)

    def draw_deferred(self):
        while self._deferred:
            fn, args = self._deferred.pop(0)
            fn(self, *args)

    def figure(self, name, fig, caption):
        # lazy: matplotlib.pyplot ~0.5 s, only for figures
        import matplotlib.pyplot as plt
        for ext in ("png", "pdf"):
            atomic_savefig(fig, self.out / "figures" / f"{name}.{ext}", dpi=DPI)
            # the layout as the first format laid it out: constrained layout would lay the figure
            # out again for the PDF (a third of its drawing time), to the same places
            fig.set_layout_engine("none")
        plt.close(fig)
        self.figures[name] = caption

    # -- readings of the run
    def merged_readings(self, extra=()) -> tuple:
        """The run's readings overrides with `extra` (name, value) pairs on top, sorted."""
        return tuple(sorted({**dict(self.readings), **dict(extra)}.items()))

    def readings_obj(self, extra=()):
        """codesign.records.readings.Readings of the run (with `extra` on top)."""
        return Readings().replace(**dict(self.merged_readings(extra)))

    # -- sample and evaluators (this process)
    def sample(self, spec=None):
        """The pose sample of spec (default: the run's), read once in this process (the report's
        analyses ask for it some 16 times: each a read of the arm file and of the kept sample)."""
        spec = spec or self.spec
        if spec not in self._samples:
            self._samples[spec] = load_sample(ARM, spec)
        return self._samples[spec]

    def evaluator(self, tech, wrist=False, readings=(), spec=None):
        """Compiled evaluator of one configuration in this process (the report's region), the
        same model and sample as the sweep points of that configuration."""
        spec = spec or self.spec
        readings = self.merged_readings(readings)
        key = (tech, bool(wrist), readings, spec)
        if key not in self._evs:
            model = ArmModel(ARM, tech, Readings().replace(**dict(readings)), bool(wrist))
            self._evs[key] = WorkspaceEvaluator(model, self.sample(spec), model.catalogue.region(REGION))
        return self._evs[key]

    def point_metrics(self, ev, p, M_ref):
        """The sweep's metric set of one design (codesign.metric.workspace.design_metrics), here."""
        res = {k: v for k, v in design_metrics(ev, p, M_ref).items() if not isinstance(v, list)}
        res["n_poses"] = int(ev.n)
        return res

    # -- sweeps
    def todo(self, name, points):
        """Number of points without a checkpoint; records which keys this run computes and which
        it finds from an earlier run."""
        out = self.out / "sweeps" / name
        done = set(load_points(out)) if (out / "points").exists() else set()
        keys = {(name, p.key()) for p in points}
        todo = {k for k in keys if k[1] not in done}
        self.computed_keys |= todo
        self.found_keys |= keys - todo
        return len(todo)

    def run_sweep(self, name, points, chunk, progress, workers=None, stop=None):
        with serial_openmp_in_this_thread():
            return run_sweep(list(dict.fromkeys(points)), self.out / "sweeps" / name, scheduler=self.scheduler,
                             workers=workers or self.workers, progress=progress, chunk=chunk, stop=stop)

    def sweep(self, name, points, chunk=None) -> pd.DataFrame:
        """run_sweep into OUT/sweeps/<name> (resumes); counts computed/resumed points."""
        points = list(dict.fromkeys(points))
        todo = self.todo(name, points)
        # resumed: found from an earlier run; points a background sweep of this run computed are neither
        earlier = len({(name, p.key()) for p in points} - self.computed_keys)
        df = self.run_sweep(name, points, chunk, self.progress)
        if self._cur is not None:
            self._cur["points_computed"] += todo
            self._cur["points_resumed"] += earlier
        return df

    def sweep_background(self, name, points, chunk=None, label=None, workers=None) -> "Background":
        bg = Background(self, name, list(dict.fromkeys(points)), chunk, label, workers)
        self.backgrounds.append(bg)
        return bg

    @contextlib.contextmanager
    def backgrounds_stopped_on_error(self):
        """An error or a signal (Interrupted) in the block stops the background sweeps before it
        propagates: their threads cannot be interrupted, and their worker processes would keep
        computing (and keep the process from ending) after the run has given up."""
        try:
            yield
        except BaseException:
            self.stop_backgrounds()
            raise

    def stop_backgrounds(self):
        """Stop every background sweep and lane still running (the run is ending on an error or a
        signal: no worker may outlive it) and wait for their threads. A failure to stop one (its
        pool already broken) does not keep the others running, nor replace the run's own error."""
        for bg in self.backgrounds:
            try:
                bg.stop()
            except Exception as exc:          # noqa: BLE001 -- cleanup on the way out
                print(f"codesign: warning: stopping {type(bg).__name__.lower()} workers: {type(exc).__name__}: {exc}",
                      file=sys.stderr)


class Background:
    """A sweep running in threads while this process does other work: with the local pool,
    one single-worker sweep per core over a partition of whole configurations."""

    def __init__(self, ctx: ReportContext, name, points, chunk, label=None, workers=None):
        self.ctx, self.name = ctx, name
        self.errors, self.dfs = [], []
        todo = ctx.todo(name, points)
        # resumed: found from an earlier run, not points an earlier sweep of this run computed
        earlier = len({(name, p.key()) for p in points} - ctx.computed_keys)
        if ctx.scheduler is None:
            parts = partition_points(points, workers or ctx.workers or os.cpu_count() or 1)
            jobs = [(part, 1) for part in parts]
        else:
            parts, jobs = [points], [(points, ctx.workers)]
        workers_text = f"{len(parts)} worker" + ("s" if len(parts) > 1 else "")
        self.record = {"analysis": f"background sweep: {label or name} ({workers_text}; overlaps the rows below it)",
                       "time_s": 0.0, "points_computed": todo, "points_resumed": earlier}
        ctx.timings.append(self.record)         # listed where it starts; time_s set when it ends
        self.t0 = time.perf_counter()
        self.finished = []                      # s after the start at which each thread's sweep ended
        self._stop = threading.Event()
        self.threads = [threading.Thread(target=self._run, args=(pts, w, chunk), daemon=True) for pts, w in jobs]
        for th in self.threads:
            th.start()

    def _run(self, pts, workers, chunk):
        try:
            self.dfs.append(self.ctx.run_sweep(self.name, pts, chunk, progress=False, workers=workers,
                                               stop=self._stop))
        except BaseException as exc:          # re-raised in result()
            self.errors.append(exc)
        finally:
            self.finished.append(time.perf_counter() - self.t0)

    def stop(self, timeout_s=STOP_WAIT_S):
        """Stop the sweep's workers (their finished points stay checkpointed) and wait for its threads."""
        self._stop.set()
        for th in self.threads:
            th.join(timeout_s)

    def result(self):
        for th in self.threads:
            th.join()
        self.record["time_s"] = time.perf_counter() - self.t0
        # when its own work ended (the row's time runs until this process needed the result)
        self.record["sweep_ended_s"] = max(self.finished, default=self.record["time_s"])
        self.ctx.close_timing(self.record)
        self.ctx.log(f"{self.record['analysis']}: {self.record['time_s']:.1f} s (its workers done after "
                     f"{self.record['sweep_ended_s']:.1f} s), {self.record['points_computed']} points computed, "
                     f"{self.record['points_resumed']} resumed")
        if self.errors:
            raise self.errors[0]
        return pd.concat(self.dfs, ignore_index=True) if self.dfs else pd.DataFrame()
