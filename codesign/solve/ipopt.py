"""Running IPOPT starts: one start with its log and progress lines.

The multistart (codesign.solve.multistart) and the staged drivers (codesign.solve.staged)
both run their starts through here, so neither imports the other.
"""
from __future__ import annotations

import time

from codesign.infra import interrupt
from codesign.infra.display import duration

PROGRESS_EVERY_S = 2.0     # an iteration line at most this often while a start runs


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


def run_start(nlp, k, z0, ipopt_log, label, progress, on_start, clock=None, **warm) -> tuple:
    """One start: solve, cut its part out of IPOPT's log, report; returns (Start, log text).
    clock: (t_start, starts done after this one, total) for the elapsed time and the time left."""
    offset = ipopt_log.stat().st_size if ipopt_log.exists() else 0
    try:
        st = nlp.solve_from(k, z0, **warm)
    except Exception:
        interrupt.check()                 # IPOPT turns a signal raised in a callback into an error
        raise
    interrupt.check()                     # ... or into a failed start: stop the multistart here
    st.solution = nlp.last_solution       # not a dataclass field: kept for explain(), not recorded
    text = ""
    if ipopt_log.exists():                # IPOPT appends: keep only this start's part
        with open(ipopt_log) as fh:
            fh.seek(offset if ipopt_log.stat().st_size >= offset else 0)
            text = f"===== {label} =====\n" + fh.read()
    obj = "nan" if st.objective is None else f"{st.objective:.6g}"
    when = f"  ({eta_text(*clock)})" if clock is not None else ""
    progress(f"  {label}: {st.status:<28s} objective {obj:>12s}  {st.iterations:4d} it  {st.time_s:6.2f} s{when}")
    if on_start is not None:
        on_start(st, text)
    return st, text
