"""The one IPOPT layer: option defaults, the status table and the definition of success,
the start points, and running one start with its log and progress lines.

`solve` (codesign.solve.multistart and codesign.solve.staged, which run their starts
through here and so do not import each other), `calibrate` (codesign.calibrate.fit) and
`pareto` (through `solve`) all use it. The options of a problem file are validated when
the file is read (codesign.problem.ipopt_options: the loader comes before this stage).

Success: a start has converged only when IPOPT returns Solve_Succeeded (its convergence
test at the requested `tol`). Solved_To_Acceptable_Level is reported verbatim, not as
converged: a staged solve may refine such an end (codesign.solve.staged), but no solve
result claims an optimum from it. Calibration alone also accepts it, and says so where it
asks (`converged(start, acceptable=True)`).
"""
from __future__ import annotations

import ctypes
import functools
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codesign.infra import interrupt
from codesign.infra.cache import cached_arrays, digest
from codesign.infra.display import duration
from codesign.infra.provenance import versions

PROGRESS_EVERY_S = 2.0     # an iteration line at most this often while a start runs

# Every nlpsol: no CasADi timing table and no IPOPT banner in the user's terminal.
BASE_OPTIONS = {"print_time": False, "ipopt.sb": "yes"}

SUCCESS = "Solve_Succeeded"
ACCEPTABLE = "Solved_To_Acceptable_Level"    # IPOPT's acceptable-level test: not a success
# IPOPT's return status -> the status a start reports (any other is reported verbatim)
STATUS = {SUCCESS: "converged", "Infeasible_Problem_Detected": "infeasible"}
CONVERGED = STATUS[SUCCESS]


def nlpsol(name: str, nlp: dict, opts: dict):
    """ca.nlpsol(name, "ipopt", nlp, opts), every solver of the package built here, with CasADi's
    bundled OpenBLAS (the BLAS of IPOPT's linear solver, MUMPS) on one thread."""
    # lazy: casadi, which the start points and status helpers here do not need
    import casadi as ca
    solver = ca.nlpsol(name, "ipopt", nlp, opts)
    _one_blas_thread()                    # after nlpsol: the IPOPT plugin has loaded the library
    return solver


@functools.cache                         # once per process
def _one_blas_thread():
    """CasADi's OpenBLAS on one thread, unless OPENBLAS_NUM_THREADS says otherwise.
    Its second thread buys IPOPT nothing on these problems and costs CPU spinning: one start of
    ur5e_cycle_gen2 (49 iterations) took 8.0 to 8.8 s wall for 13.5 to 14.6 CPU-s (4.1 to 4.3 s of
    it system time) with the default two threads, and 8.4 and 8.5 s wall for 8.4 and 8.5 CPU-s on
    one (AMD EPYC, 2 cores, load 1.2). Where processes share the cores (the report's lanes and
    sweeps beside its own solves) the spin is other processes' lost time."""
    if "OPENBLAS_NUM_THREADS" in os.environ:
        return
    import casadi as ca                   # lazy: as in nlpsol
    lib = Path(ca.__file__).parent / "libcasadi-tp-openblas.so.0"
    try:                                   # only a library already loaded (RTLD_NOLOAD): never load one
        blas = ctypes.CDLL(str(lib), mode=getattr(os, "RTLD_NOLOAD", 4))
        blas.openblas_set_num_threads(1)
    except (OSError, AttributeError):     # another CasADi build: no such library or symbol
        pass


def options(*layers, user=None) -> dict:
    """nlpsol options: BASE_OPTIONS, then each dict of layers in turn, then `user` (a problem's
    [solver.ipopt], names without the "ipopt." prefix), which wins."""
    out = dict(BASE_OPTIONS)
    for layer in layers:
        out.update(layer or {})
    out.update({f"ipopt.{k}": v for k, v in (user or {}).items()})
    return out


def status_of(return_status: str) -> str:
    """The status a start reports for IPOPT's return status (STATUS)."""
    return STATUS.get(return_status, return_status)


def converged(start, acceptable=False) -> bool:
    """The definition of success of a start (the module docstring). acceptable: also
    Solved_To_Acceptable_Level, for a caller that declares IPOPT's acceptable-level test as
    its stop (calibrate: a finite-difference gradient of smooth medians carries noise that
    no tight `tol` gets under; its problem files set `acceptable_tol`). solve never does."""
    return start.status == CONVERGED or (acceptable and start.return_status == ACCEPTABLE)


def start_points(z_first, count: int, seed: int) -> list:
    """count start points in the unit box: z_first, then count - 1 rows of a Latin hypercube
    seeded by seed (each variable's range cut in count - 1 strata, one point in each)."""
    z0 = [np.asarray(z_first, dtype=float)]
    if count > 1:
        z0.extend(_latin_hypercube(len(z0[0]), count - 1, seed))
    return z0


def _latin_hypercube(d: int, n: int, seed: int) -> np.ndarray:
    """n rows of scipy's seeded Latin hypercube in d dimensions, kept in the cache (`start_points`,
    keyed by d, n, seed and SciPy's version): importing scipy.stats costs about a second, most
    of a warm solve's set-up at small samples."""
    def compute():
        from scipy.stats import qmc     # imported here: scipy.stats costs ~1 s to import
        return {"z": qmc.LatinHypercube(d=d, seed=np.random.default_rng(seed)).random(n)}
    key = digest("start_points", d, n, seed, versions().get("scipy"))
    return cached_arrays("start_points", key, compute,
                         valid=lambda a: a["z"].shape == (n, d) and bool(np.all((a["z"] >= 0) & (a["z"] <= 1))))["z"]


def iteration_reporter(progress, label, every_s=None):
    """An NLP progress callback (iteration, objective, violation) that prints one line at most
    every every_s seconds (default PROGRESS_EVERY_S)."""
    every_s = PROGRESS_EVERY_S if every_s is None else every_s
    last = [time.perf_counter()]
    t_start = last[0]

    def report(it, f, viol):
        now = time.perf_counter()
        if now - last[0] >= every_s:
            last[0] = now
            progress(f"    {label} iteration {it:4d}: objective {f:.6g}, constraint violation {viol:.2e}, "
                     f"elapsed {duration(now - t_start)}")
    return report


def eta_text(t_start, done, total) -> str:
    """'elapsed 1 min 05 s, about 2 min 10 s left' after `done` of `total` starts begun at t_start
    (the time left from the mean time per start so far)."""
    elapsed = time.perf_counter() - t_start
    left = elapsed / done * (total - done) if done else 0.0
    return f"elapsed {duration(elapsed)}" + (f", about {duration(left)} left" if done < total else "")


@dataclass(frozen=True)
class StartOutput:
    """Where a driver's starts report. ipopt_log: the file IPOPT appends to (a Path; None: no
    log); progress: prints one line; on_start(start, log text): called after each start (None:
    nothing)."""
    ipopt_log: object
    progress: Callable
    on_start: Callable | None = None


def run_start(nlp, k, z0, label, output: StartOutput, clock=None, **solve_kw) -> tuple:
    """One start: solve, cut its part out of IPOPT's log, report; returns (Start, log text).
    label: the start's name in the progress lines and the log; output: where it reports;
    clock: (t_start, starts done after this one, total) for the elapsed time and the time left;
    solve_kw: the NLP's solve_from keywords (a warm start's multipliers, the stage)."""
    ipopt_log, progress, on_start = output.ipopt_log, output.progress, output.on_start
    logged = ipopt_log is not None and ipopt_log.exists()
    offset = ipopt_log.stat().st_size if logged else 0
    try:
        st = nlp.solve_from(k, z0, **solve_kw)
    except Exception:
        interrupt.check()                 # IPOPT turns a signal raised in a callback into an error
        raise
    interrupt.check()                     # ... or into a failed start: stop the multistart here
    text = ""
    if ipopt_log is not None and ipopt_log.exists():     # IPOPT appends: keep only this start's part
        with open(ipopt_log) as fh:
            fh.seek(offset if ipopt_log.stat().st_size >= offset else 0)
            text = f"===== {label} =====\n" + fh.read()
    obj = "nan" if st.objective is None else f"{st.objective:.6g}"
    when = f"  ({eta_text(*clock)})" if clock is not None else ""
    progress(f"  {label}: {st.status:<28s} objective {obj:>12s}  {st.iterations:4d} it  {st.time_s:6.2f} s{when}")
    if on_start is not None:
        on_start(st, text)
    return st, text
