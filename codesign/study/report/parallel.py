"""Process-pool plumbing: OpenMP thread counts around sweep workers, and balanced partitions."""
from __future__ import annotations

import contextlib
import ctypes
import os


def _libgomp(load=False):
    try:
        return ctypes.CDLL("libgomp.so.1", mode=0 if load else getattr(os, "RTLD_NOLOAD", 4))
    except OSError:
        return None


@contextlib.contextmanager
def one_thread_per_worker(active=True):
    """Local sweep workers run one OpenMP thread each (2 workers x 1 thread on 2 cores).

    OMP_NUM_THREADS=1 reaches spawned workers; this process's libgomp is loaded first, so
    it keeps its own thread count (it reads the variable once, when it is loaded).
    """
    if not active:
        yield
        return
    _libgomp(load=True)
    # numpy's OpenBLAS on one thread in the workers too, unless the user said otherwise: its
    # second thread spins where six processes share two cores (see codesign.solve.ipopt._one_blas_thread)
    values = {"OMP_NUM_THREADS": "1"} | ({} if "OPENBLAS_NUM_THREADS" in os.environ else {"OPENBLAS_NUM_THREADS": "1"})
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def serial_openmp_in_this_thread():
    """One OpenMP thread for the parallel regions started from this thread.

    Used (1) by this process while background sweep workers occupy the cores, and (2) around
    run_sweep for workers forked from this thread: libgomp is not fork-safe, and a child forked
    after the parent ran a 2-thread parallel region hangs in its first one; with the thread
    count at 1 while the pool forks, the children's regions are serial. (codesign.study.sweep
    starts its workers with 'spawn', for which (2) is moot.)"""
    gomp = _libgomp()
    if gomp is None:
        yield
        return
    n = gomp.omp_get_max_threads()
    gomp.omp_set_num_threads(1)
    try:
        yield
    finally:
        gomp.omp_set_num_threads(n)


# Relative costs of a sweep worker (unit: one point, ~0.2 s at the default sample on one core).
_COST_POINT, _COST_CONFIG, _COST_REFERENCE, _COST_SAMPLE = 1.0, 7.0, 5.0, 1.0


def partition_points(points, n):
    """Split points into n lists of whole model configurations, balancing an estimated cost
    (greedy, largest first). A configuration's evaluator, and a reading set's reference and a
    sample, are then built by one worker only, instead of by every worker that gets a share."""
    groups = {}
    for p in points:
        groups.setdefault(p.config(), []).append(p)
    parts = [{"cost": 0.0, "points": [], "refs": set(), "samples": set()} for _ in range(max(1, n))]
    order = sorted(groups.items(), key=lambda kv: -len(kv[1]))
    for cfg, pts in order:
        ref, spec = (cfg[0], cfg[3], cfg[5]), cfg[5]

        def cost(part):
            return (part["cost"] + _COST_CONFIG + _COST_POINT * len(pts)
                    + (0 if ref in part["refs"] else _COST_REFERENCE) + (0 if spec in part["samples"] else _COST_SAMPLE))
        best = min(parts, key=cost)
        best["cost"] = cost(best)
        best["points"] += pts
        best["refs"].add(ref)
        best["samples"].add(spec)
    return [p["points"] for p in parts if p["points"]]
