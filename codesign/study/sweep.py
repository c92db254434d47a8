"""Sweeps over design grids, checkpointed, on a local process pool or a Dask cluster.

A sweep is a list of SweepPoint. Points that share a model configuration (technology,
wrist delocalisation, readings, region, arm) form one task, so each worker compiles (or
loads from the cache) one evaluator per configuration and evaluates its points in a row.
Every finished point is written atomically to OUT/points/<key>.json; a rerun skips the
points already there, so an interrupted sweep resumes without recomputation or loss.
Execution goes through the concurrent.futures Executor interface: a ProcessPoolExecutor
by default, Dask's `Client(address).get_executor()` with `scheduler=ADDRESS` (or a
Client) -- the same code path for both.
"""
from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import hashlib
import itertools
import json
import multiprocessing
import os
import sys
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path

import pandas as pd

from codesign.infra import interrupt
from codesign.infra.atomic import atomic_write
from codesign.infra.jsonio import dumps
from codesign.infra.provenance import code_fingerprint as fingerprint
from codesign.errors import CodesignError
from codesign.infra.transaction import check_writable
from codesign.metric.evaluator_cache import EvaluatorCache
from codesign.metric.sampling import SampleSpec
from codesign.metric.workspace import METRIC_SETS, design_metrics
from codesign.records.arm import load_arm
from codesign.records.catalogue import default_catalogue, load_catalogue
from codesign.records.readings import Readings
from codesign.records.regions import DEFAULT_REGION
from codesign.records.urdf import is_urdf_arm



@dataclass(frozen=True)
class SweepPoint:
    """One design of a sweep. SI units.

    technology: one name for all joints; ratio: global gearing ratio (-), or ratios: one per
    joint (tuple) -- ratios wins when given; reach: m (None: the arm's own); wrist_position:
    None for actuators at their joints, else the wrist delocalisation in [0, 1] (1 = at the elbow);
    region: ISO/TS 15066 body region; readings: sorted tuple of (name, value) overrides
    of codesign.readings.Readings; arm: arm name or path; sample: the pose sample;
    catalogue: user catalogue files (absolute paths) merged over the packaged records;
    metrics: the metric set of codesign.metric.workspace.design_metrics: "all", or "mass" (M_gm
    and what follows from it, at a quarter of the time: a grid that reads nothing else).
    """
    technology: str
    ratio: float = 100.0
    ratios: tuple | None = None
    reach: float | None = None
    wrist_position: float | None = None
    region: str = DEFAULT_REGION
    readings: tuple = ()
    arm: str = "ur5e"
    sample: SampleSpec = field(default_factory=SampleSpec)
    catalogue: tuple = ()
    metrics: str = "all"

    def __post_init__(self):
        if self.metrics not in METRIC_SETS:
            raise ValueError(f"SweepPoint: metrics: expected one of {', '.join(METRIC_SETS)}, got {self.metrics!r}")

    def config(self):
        """What decides the compiled evaluator (points with equal config share a worker task)."""
        return (self.arm, self.technology, self.wrist_position is not None, self.readings, self.region, self.sample,
                self.catalogue)

    def key(self) -> str:
        """Checkpoint key: the point's fields, the readings resolved to every value, and a
        fingerprint of the package's code and data, so a changed model never reuses a result.
        Computed once per point object (the report asks each point's key a dozen times: 1.6 s of
        its process in dataclasses.asdict at 520 points)."""
        k = self.__dict__.get("_key")
        if k is None:
            k = self._key_of_fields()
            object.__setattr__(self, "_key", k)       # frozen: a memo, not a field (eq, hash, repr unchanged)
        return k

    def __getstate__(self):
        # the memo stays in this process: a worker (another process, perhaps of other code) names
        # its checkpoint by its own key, and a mismatch is caught when the driver gathers it
        return {k: v for k, v in self.__dict__.items() if k != "_key"}

    def _key_of_fields(self) -> str:
        resolved = Readings().replace(**dict(self.readings)).as_dict()
        fields = {k: v for k, v in self._record().items() if k not in ("readings", "catalogue")}
        if self.metrics == "all":          # the keys of every point of earlier releases stay as they were
            fields.pop("metrics")
        extra = (point_catalogue(self.catalogue).key,) if self.catalogue else ()   # by content, not path
        blob = repr((fields, sorted(resolved.items()), code_fingerprint(self.arm)) + extra)
        return hashlib.sha256(blob.encode()).hexdigest()[:20]

    def _record(self):
        d = asdict(self)
        d["sample"] = asdict(self.sample)
        d["readings"] = [list(r) for r in self.readings]
        d["catalogue"] = list(self.catalogue)
        return d

    def record(self) -> dict:
        """Flat dict of the point's fields (for the tidy table)."""
        d = {"technology": self.technology, "ratio": self.ratio,
             "ratios": None if self.ratios is None else ",".join(format(r, "g") for r in self.ratios),
             "reach": self.reach, "wrist_position": self.wrist_position, "region": self.region, "arm": self.arm,
             "readings": ";".join(f"{k}={v}" for k, v in self.readings) or "default",
             "n_raw": self.sample.n_raw, "seed": self.sample.seed, "det_threshold": self.sample.det_threshold,
             "joint_ranges": repr(_arm_ranges(self.arm) or self.sample.ranges)}
        if self.catalogue:
            d["catalogue"] = ";".join(self.catalogue)
        if self.metrics != "all":
            d["metrics"] = self.metrics
        return d


@lru_cache(maxsize=8)
def point_arm(arm: str):
    """The arm record of a point (read and validated once per worker, not per point: 10 % of a
    point's time on the UR5e's file)."""
    return load_arm(arm)


@lru_cache(maxsize=8)
def _arm_ranges(arm):
    """The sampled joint ranges (rad) of an arm with its own sampler data (URDF arms), else None."""
    if arm is None or not is_urdf_arm(arm):
        return None
    return point_arm(arm).sampling.ranges


@lru_cache(maxsize=8)
def point_catalogue(files: tuple):
    """The catalogue of a point's files (notes about replaced entries are not repeated here)."""
    return load_catalogue(*files, notes=lambda msg: None)


@lru_cache(maxsize=2)
def worker_cache(catalogue: tuple):
    """This worker process's EvaluatorCache for the catalogue of a point's files (the worker owns
    its evaluators; points of one configuration reuse them)."""
    return EvaluatorCache(point_catalogue(catalogue) if catalogue else default_catalogue())


# The modules whose code decides a sweep point's numbers (not the CLI, the report or the solver).
@lru_cache(maxsize=8)
def code_fingerprint(arm="ur5e") -> str:
    """SHA-256 of everything a sweep point's numbers depend on: the records, model, metric
    and codegen subpackages, this module, the packaged data and the arm file."""
    return fingerprint(("records", "model", "metric", "codegen", "data", "study/sweep.py"),
                       (str(point_arm(arm).path),))


@dataclass(frozen=True)
class GridShared:
    """What every point of a grid shares: arm (a packaged name or a path), sample (the pose
    sample), catalogue (user catalogue files, merged over the packaged records)."""
    arm: str = "ur5e"
    sample: SampleSpec = field(default_factory=SampleSpec)
    catalogue: tuple = ()


def grid(technologies, ratios, *, reaches=(None,), wrist_positions=(None,), regions=(DEFAULT_REGION,),
         readings=({},), shared: GridShared | None = None, **fields):
    """The Cartesian product of the given axes as SweepPoints: technologies (names), ratios (-),
    reaches (m; None: the arm's own), wrist_positions (-; None: at the wrist), regions (ISO/TS
    15066 body regions), readings (dicts of reading overrides). shared: the GridShared part of
    every point; fields: its fields as keywords (arm=, sample=, catalogue=), which replace its
    own, and wrists=, the former name of wrist_positions, still accepted."""
    if "wrists" in fields:
        wrist_positions = fields.pop("wrists")
    unknown = set(fields) - {"arm", "sample", "catalogue"}
    if unknown:
        raise TypeError(f"grid() got an unexpected keyword argument {sorted(unknown)[0]!r}; expected the fields "
                        f"arm, sample, catalogue (GridShared) or wrists")
    shared = dataclasses.replace(shared or GridShared(), **fields)
    pts = []
    for tech, r, reach, w, reg, rd in itertools.product(technologies, ratios, reaches, wrist_positions, regions,
                                                        readings):
        pts.append(SweepPoint(tech, float(r), None, reach, w, reg, tuple(sorted(dict(rd).items())), shared.arm,
                              shared.sample, tuple(shared.catalogue)))
    return pts


# ---- worker side ------------------------------------------------------------------------
def evaluate_point(pt: SweepPoint) -> dict:
    """All sweep metrics of one point (runs in a worker; evaluators are cached per process)."""
    arm = point_arm(pt.arm)
    readings = Readings().replace(**dict(pt.readings))
    n = arm.n
    cache = worker_cache(pt.catalogue)
    ev = cache.evaluator(arm, (pt.technology,) * n, readings, pt.wrist_position is not None, pt.sample, pt.region)
    model = ev.model
    p = model.layout.pack(ratio=pt.ratio, ratios=pt.ratios, reach=pt.reach, wrist_position=pt.wrist_position)
    res = design_metrics(ev, p, cache.reference_M_gm(arm, readings, pt.sample), metrics=pt.metrics)
    res = {k: v for k, v in res.items() if not isinstance(v, list)}
    res.update(n_poses=int(ev.n), filtered_fraction=float(ev.sample.filtered_fraction))
    return res


def run_task(points, points_dir: str):
    """Evaluate a group of same-configuration points, checkpointing each one as it finishes."""
    d = Path(points_dir)
    done = []
    # SIGTERM (the driver stopping its pool) raises Interrupted in this worker, so that a compiler
    # it started is ended with it (codegen.build.run_compiler) rather than left running
    with interrupt.handling():
        for pt in points:
            res = evaluate_point(pt)
            atomic_write(d / f"{pt.key()}.json", dumps({"point": pt.record(), "result": res}))
            done.append(pt.key())
    return done


# ---- driver side ----------------------------------------------------------------------
# an unreachable --scheduler is an error after this many seconds, not a hang
SCHEDULER_TIMEOUT_S = float(os.environ.get("CODESIGN_SCHEDULER_TIMEOUT", 10.0))
def _executor(scheduler, workers):
    if scheduler is None:
        # spawn, not fork: a forked child of a process that has run OpenMP hangs in libgomp
        ctx = multiprocessing.get_context("spawn")
        return cf.ProcessPoolExecutor(max_workers=workers or os.cpu_count(), mp_context=ctx), None
    # lazy: distributed ~0.5 s
    from distributed import Client
    if isinstance(scheduler, Client):
        client = scheduler
    else:
        try:
            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise CodesignError(f"--scheduler {scheduler}: cannot connect to a Dask scheduler there within "
                                f"{SCHEDULER_TIMEOUT_S:g} s ({exc.__class__.__name__}: {str(exc).splitlines()[0] if str(exc) else ''}); "
                                f"expected an address such as tcp://HOST:8786") from None
    return client.get_executor(), (None if isinstance(scheduler, Client) else client)


def _reject_constant(name):
    raise ValueError(f"{name} is not JSON")


def _checkpoint_problem(f: Path):
    """None if f is a well-formed checkpoint, else what is wrong with it (one phrase): strict
    JSON (no NaN or Infinity), a `point` and a `result` object, a result with a finite
    M_gm_kg > 0 (kg), an integer n_poses >= 1 and every other number finite."""
    try:
        data = json.loads(f.read_text(), parse_constant=_reject_constant)
    except OSError as exc:
        return f"unreadable ({exc.strerror})"
    except (UnicodeDecodeError, ValueError) as exc:   # JSONDecodeError, and NaN / Infinity
        return f"not strict JSON ({exc.__class__.__name__}: {str(exc).splitlines()[0][:80]})"
    if not (isinstance(data, dict) and isinstance(data.get("point"), dict) and isinstance(data.get("result"), dict)):
        return "not a checkpoint (expected an object with 'point' and 'result' objects)"
    res = data["result"]
    missing = [k for k in ("M_gm_kg", "n_poses") if k not in res]
    if missing:
        return f"result lacks {', '.join(missing)}"
    m = res.get("M_gm_kg")
    if not isinstance(m, (int, float)) or isinstance(m, bool):
        return "result's M_gm_kg is not a number"
    if not m > 0:
        return f"result's M_gm_kg = {m!r} is not a mass > 0 (kg)"
    n = res.get("n_poses")
    if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
        return f"result's n_poses = {n!r} is not an integer >= 1"
    ff = res.get("filtered_fraction", 0.0)
    if not (isinstance(ff, (int, float)) and 0.0 <= ff <= 1.0):
        return f"result's filtered_fraction = {ff!r} is not in [0, 1]"
    return None


def _stop(ex, futs):
    """For the local pool, terminate its worker processes; else cancel every task. (The local
    pool's futures are not cancelled first: Python 3.11's pool then fails on the cancelled ones,
    with a traceback from its manager thread, when it marks the pending tasks broken.)"""
    if not isinstance(ex, cf.ProcessPoolExecutor):
        for f in futs:
            f.cancel()
    else:
        procs = list((getattr(ex, "_processes", None) or {}).values())   # no public API before 3.14
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)
            if p.is_alive():
                p.kill()
        manager = getattr(ex, "_executor_manager_thread", None)
        ex.shutdown(wait=False)          # the pool is broken now: its pending tasks fail, none runs
        # Its manager thread then closes the pool's wakeup pipe. Wait for it: Python 3.11's exit hook
        # (concurrent.futures.process._python_exit) writes to that pipe without the pool's lock, and
        # racing the close it prints "OSError: [Errno 9] Bad file descriptor" as the process ends
        # (later Pythons take a lock there: CPython gh-125451)
        if manager is not None:
            manager.join(timeout=5)


def load_points(out_dir) -> dict:
    """Finished points on disk: key -> {"point": ..., "result": ...}.

    A checkpoint that cannot be read or is malformed (a foreign file, a disk fault) is moved
    aside to points/corrupt/ with a one-line warning, and its point is recomputed."""
    d = Path(out_dir) / "points"
    out = {}
    if d.exists():
        for f in sorted(d.glob("*.json")):
            problem = _checkpoint_problem(f)
            if problem is None:
                out[f.stem] = json.loads(f.read_text())
                continue
            aside = d / "corrupt"
            try:
                aside.mkdir(exist_ok=True)
                os.replace(f, aside / f.name)
                where = f"moved to {aside / f.name}"
            except OSError as exc:
                where = f"could not be moved aside ({exc.strerror}); ignored"
            print(f"codesign: warning: checkpoint {f} is {problem}: {where}; the point will be recomputed",
                  file=sys.stderr)
    return out


def owned(name: str) -> bool:
    """The names a sweep folder holds: points/ (checkpoints), sweep.csv and its temporary files."""
    return name in ("points", "sweep.csv") or name.startswith(".sweep.csv.")


def check_out(out_dir, option="--out") -> Path:
    """The sweep folder, checked before any work: a folder (or none yet) that can be written and
    holds nothing but a sweep's files (codesign.infra.transaction.check_writable)."""
    return check_writable(out_dir, option, owned=owned)


class SweepStopped(Exception):
    """A sweep stopped from outside (its `stop` event set): its workers are gone, its finished
    points checkpointed."""


STOP_POLL_S = 0.2      # how often a sweep run with a `stop` event looks at it


def run_sweep(points, out_dir, scheduler=None, workers=None, progress=True, chunk=None, stop=None) -> pd.DataFrame:
    """Run (or resume) a sweep and return the tidy table (one row per point, in order).

    scheduler: None (local process pool of `workers` processes), a Dask scheduler address
    or a distributed.Client. chunk: points per task (default: all points of a config split
    into as many tasks as workers). stop: a threading.Event; once set, the sweep stops its
    workers and raises SweepStopped (a sweep run in a thread, which no signal reaches: the
    report's background sweeps).
    """
    points = list(dict.fromkeys(points))            # de-duplicate, keep order
    out = check_writable(out_dir, "out_dir")        # the CLI also refuses foreign files (check_out)
    (out / "points").mkdir(parents=True, exist_ok=True)
    done = load_points(out)
    todo = [pt for pt in points if pt.key() not in done]
    groups = {}
    for pt in todo:
        groups.setdefault(pt.config(), []).append(pt)
    n_workers = workers or os.cpu_count() or 1
    tasks = []
    for pts in groups.values():
        size = chunk or max(1, -(-len(pts) // n_workers))
        tasks.extend(pts[i:i + size] for i in range(0, len(pts), size))
    if tasks:
        # lazy: tqdm ~0.04 s
        from tqdm import tqdm
        ex, own_client = _executor(scheduler, workers)
        futs = []
        try:
            bar = tqdm(total=len(todo), desc="sweep", unit="pt", disable=not progress,
                       initial=0, postfix={"resumed": len(points) - len(todo)})
            futs = [ex.submit(run_task, t, str(out / "points")) for t in tasks]
            pending = set(futs)
            while pending:
                done_now, pending = cf.wait(pending, timeout=None if stop is None else STOP_POLL_S,
                                            return_when=cf.FIRST_COMPLETED)
                for f in done_now:
                    bar.update(len(f.result()))
                if stop is not None and stop.is_set():
                    raise SweepStopped(f"sweep {out} stopped")
            bar.close()
        except BaseException:
            # SIGINT, SIGTERM or a failed task: stop the workers now (finished points are
            # checkpointed; a rerun resumes from them), leave no process behind
            _stop(ex, futs)
            raise
        finally:
            ex.shutdown(wait=True)
            if own_client is not None:
                own_client.close()
    return gather(points, out)


def gather(points, out_dir) -> pd.DataFrame:
    """The tidy table of the given points from the checkpoints (missing points raise)."""
    done = load_points(out_dir)
    rows = []
    for pt in points:
        k = pt.key()
        if k not in done:
            raise CodesignError(f"sweep point {pt.record()} has no checkpoint in {out_dir}/points")
        rows.append({**pt.record(), **done[k]["result"], "key": k})
    df = pd.DataFrame(rows)
    if len(df):
        atomic_write(Path(out_dir) / "sweep.csv", df.to_csv(index=False))
    return df
