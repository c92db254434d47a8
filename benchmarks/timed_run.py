"""One command in a process group of its own, timed: wall and CPU seconds (user + system of it and
its children) and the load average (1 min) at its start and end. Ctrl-C or SIGTERM here ends the
whole group (a report's worker processes too) before it propagates. Shared by the benchmarks that
time whole `codesign` commands (bench_report_sbs.py, shipped_problems.py)."""
from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import time


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_main(main):
    """A benchmark's entry point: main() with SIGTERM raising KeyboardInterrupt (so that run()'s
    cleanup and main's `finally`, its temporary folders, run as on Ctrl-C); exit 130 on either."""
    def _raise(*_):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, _raise)
    try:
        main()
    except KeyboardInterrupt:
        sys.exit(130)


def run(cmd: list[str], cwd=None, env=None) -> dict:
    """Run cmd to its end; {"wall_s", "cpu_s", "load_start", "load_end", "returncode", "stderr"}."""
    load0 = os.getloadavg()[0]
    cpu0, t0 = _children_cpu(), time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)        # its own group: ended whole on an interrupt
    try:
        _, err = proc.communicate()
    except BaseException:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        raise
    return {"wall_s": time.perf_counter() - t0, "cpu_s": _children_cpu() - cpu0, "load_start": load0,
            "load_end": os.getloadavg()[0], "returncode": proc.returncode,
            "stderr": err.decode(errors="replace")}
