"""Benchmark: where a whole `codesign report` spends its CPU, process by process.

Runs `python -m codesign.cli report --out DIR` (a fresh, empty DIR; the compile cache is the
user's) with a `sitecustomize` hook on PYTHONPATH that makes the report and every worker process it
spawns (the background sweeps' workers, the lanes) append its user and system CPU time, maximum
resident memory, start and lifetime at exit to a log; then prints one line per process (start and
end in s after the report's start), their sum against the whole run's, the CPU model and the load.
Which process is which follows from the report's timing breakdown (printed by the report itself,
last lines): the first sweep's two workers start at 0 s and end with it, the three lanes start at
0 s (the co-design's lane also runs the fixed designs' profiles), the sensitivity sweep's two
workers start late. Report options go after `--`.

    python benchmarks/report_process_cpu.py [-- --samples 40000]
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_joint_solve import load, machine  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

HOOK = '''
import atexit, json, os, resource, sys, time
_T0 = time.time()
def _record():
    r = resource.getrusage(resource.RUSAGE_SELF)
    with open(os.environ["CODESIGN_PROCESS_LOG"], "a") as f:
        f.write(json.dumps({"pid": os.getpid(), "ppid": os.getppid(), "start": _T0, "end": time.time(),
                            "user_s": r.ru_utime, "system_s": r.ru_stime, "max_rss_mb": r.ru_maxrss / 1024}) + "\\n")
atexit.register(_record)
'''


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    print(f"{machine()}; {load()}")
    with tempfile.TemporaryDirectory() as tmp:
        hook, log, out = Path(tmp) / "hook", Path(tmp) / "processes.jsonl", Path(tmp) / "report"
        hook.mkdir()
        (hook / "sitecustomize.py").write_text(HOOK)
        env = {**os.environ, "CODESIGN_PROCESS_LOG": str(log),
               "PYTHONPATH": os.pathsep.join([str(hook), str(ROOT), os.environ.get("PYTHONPATH", "")])}
        t0 = time.time()
        before = os.times()
        proc = subprocess.run([sys.executable, "-m", "codesign.cli", "report", "--out", str(out), *extra],
                              env=env, capture_output=True, text=True)
        wall = time.time() - t0
        after = os.times()
        if proc.returncode != 0:
            sys.exit(f"report failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
        rows = [json.loads(line) for line in log.read_text().splitlines()]
    top = next(r for r in rows if r["ppid"] == os.getpid())
    print(f"  {'process':<10s} {'start':>7s} {'end':>7s} {'user':>7s} {'system':>7s} {'CPU':>7s} {'max RSS':>9s}")
    for r in sorted(rows, key=lambda r: (r["start"], r["pid"])):
        cpu = r["user_s"] + r["system_s"]
        if cpu < 0.5:                   # multiprocessing's resource tracker
            continue
        role = "report" if r is top else "worker"
        print(f"  {role:<10s} {r['start'] - t0:7.1f} {r['end'] - t0:7.1f} {r['user_s']:7.1f} {r['system_s']:7.1f} "
              f"{cpu:7.1f} {r['max_rss_mb']:7.0f} MB")
    total = sum(r["user_s"] + r["system_s"] for r in rows)
    whole = (after.children_user - before.children_user) + (after.children_system - before.children_system)
    print(f"  sum over the processes {total:.1f} CPU-s; the whole run {whole:.1f} CPU-s in {wall:.1f} s wall")
    print("  the report's timing breakdown:")
    tail = proc.stdout.splitlines()
    k = next((i for i, s in enumerate(tail) if s.startswith("timing breakdown")), len(tail))
    print("\n".join("    " + s for s in tail[k + 1:]))
    print(load())


if __name__ == "__main__":
    main()
