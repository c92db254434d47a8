"""Benchmark: how quickly the `codesign` command answers, side by side with Python's own start-up.

Times, as subprocesses run back to back (median of --repeat runs each): `python -c 'import
casadi, numpy'` (the floor: any command needs both), `codesign --help` (the parser alone),
a warm `codesign evaluate --tech gen2 --ratio 57 --json` (cache filled: compiled library,
pose sample, pose data, reference metrics, and the evaluation itself, stored by the run before:
codesign.cli.stored_evaluations) and the same evaluate with --recompute (the store not read: the
pose data read and the pass over the poses, as for a design not evaluated before); then the ratio
of each to the import floor (issue 17's target: at most 2x), and, with --cold, one evaluate on an empty cache
(a fresh $CODESIGN_CACHE: it compiles the library and draws the sample). Prints the CPU model
and the load average before and after, each command's median CPU time (user + system of the
process and its threads) beside its wall time, and for an evaluate the median time from its
last line of output to its end (the interpreter's exit).

The package's bytecode is compiled first (`python -m compileall` of this tree's codesign/, and of
the baseline's), as an installer compiles an installed package's and as numpy's and casadi's in
the floor are: a checkout run with PYTHONDONTWRITEBYTECODE=1 and no __pycache__ would compile
codesign's own modules from source in every run (118 to 341 ms of import time, against 39 to
148 ms from bytecode, `python -X importtime`, 2-core AMD EPYC at load average 5).

With --baseline DIR (a checkout of an earlier commit, e.g. `git archive COMMIT | tar -x -C
DIR`), the warm evaluate of that checkout is timed too, in the same interleaved runs. With
--checks, instead, the damage checks of the cache's largest pose-data entry are timed in this
process (best and median of 7, the arrays in memory): the quick check it carries, zlib's
CRC-32 and SHA-256 of the same bytes. With --phases, instead, --repeat warm evaluates (--recompute) run in
child processes with timers around the steps of PHASES (cumulative, so nested steps are part of
their callers), and each step's median is printed.

    python benchmarks/bench_cli.py [--repeat 5] [--cold] [--baseline DIR] [--checks | --phases]
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import zlib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(Path(__file__).resolve().parent), str(ROOT)]     # this tree's codesign (for --checks)
from bench_joint_solve import load, machine  # noqa: E402

from codesign.infra import cache

EVALUATE = ["-m", "codesign.cli", "evaluate", "--tech", "gen2", "--ratio", "57", "--json"]
FLOOR = "python -c 'import casadi, numpy'"
WARM = "codesign evaluate --tech gen2 --ratio 57 --json (warm)"
ANEW = "the same, evaluated anew (warm, --recompute)"
TARGET = 2.0                                   # issue 17: a warm evaluate at most this many floors


def timed(args, env, cwd=ROOT) -> tuple[float, float, float]:
    """(wall s, CPU s: user + system of the child and its threads, s from its last line of output
    to its end: the exit) of one run."""
    t = time.perf_counter()
    proc = subprocess.Popen([sys.executable, *args], cwd=cwd, env=env, stdout=subprocess.PIPE)
    last = t
    for _ in proc.stdout:
        last = time.perf_counter()
    _, status, usage = os.wait4(proc.pid, 0)
    end = time.perf_counter()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise subprocess.CalledProcessError(proc.returncode, [sys.executable, *args])
    return end - t, usage.ru_utime + usage.ru_stime, end - last


def compile_bytecode(tree: Path):
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(tree / "codesign")], check=True,
                   stdout=subprocess.DEVNULL)


def time_checks():
    """The quick check, CRC-32 and SHA-256 of the largest pose-data entry's bytes (ms)."""
    entries = sorted((cache.cache_root() / "pose_data").glob("*.npz"), key=lambda f: f.stat().st_size)
    if not entries:
        print("  --checks: no pose-data entry in the cache")
        return
    arrays, _ = cache._direct_members(entries[-1])
    data = [cache._file_bytes(a) for a in arrays.values()]
    print(f"  damage checks of {entries[-1].name} ({sum(len(b) for b in data) / 1e6:.0f} MB in memory):")
    for name, check in (("quick check (row and lane sums)", lambda b: cache._quick_sums(b)),
                        ("zlib CRC-32", zlib.crc32), ("SHA-256", lambda b: hashlib.sha256(b).digest())):
        ts = []
        for _ in range(7):
            t = time.perf_counter()
            for b in data:
                check(b)
            ts.append(time.perf_counter() - t)
        print(f"    {name:34s} best {1e3 * min(ts):6.1f} ms, median {1e3 * statistics.median(ts):6.1f} ms")


# The steps of a warm evaluate timed by --phases: (module, function or Class.method)
PHASES = (("codesign.cli", "build_parser"), ("codesign.cli.evaluate", "_catalogue"),
          ("codesign.metric.evaluator_cache", "arm_record"), ("codesign.metric.evaluator_cache", "EvaluatorCache.sample"),
          ("codesign.model.arm_model", "ArmModel.__init__"), ("codesign.metric.evaluator", "WorkspaceEvaluator._library"),
          ("codesign.metric.evaluator", "WorkspaceEvaluator._set_sample"),
          ("codesign.metric.evaluator_cache", "EvaluatorCache.evaluator"),
          ("codesign.metric.evaluator", "WorkspaceEvaluator.report"), ("codesign.metric.workspace", "design_metrics"),
          ("codesign.infra.provenance", "versions"), ("codesign.cli.evaluate", "_add_baseline"))
_PHASE_CHILD = """
import functools, importlib, json, os, sys, time
T = {}
def timer(mod, name):
    owner = importlib.import_module(mod)
    *path, last = name.split(".")
    for part in path:
        owner = getattr(owner, part)
    f = getattr(owner, last)
    @functools.wraps(f)
    def timed(*a, **k):
        t = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            T[name] = T.get(name, 0.0) + time.perf_counter() - t
    setattr(owner, last, timed)
t0 = time.perf_counter()
from codesign.cli import main
T["imports before main (numpy, casadi, the model)"] = 0.0
for mod, name in PHASES:
    timer(mod, name)
T["imports before main (numpy, casadi, the model)"] = time.perf_counter() - t0
out, sys.stdout = sys.stdout, open(os.devnull, "w")
t1 = time.perf_counter()
main(ARGS)
T["main (the command)"] = time.perf_counter() - t1
sys.stdout = out
print(json.dumps(T))
"""


def time_phases(repeat, env):
    """Median time (ms) of each step of PHASES over `repeat` warm evaluates in child processes."""
    code = f"PHASES = {PHASES!r}\nARGS = {EVALUATE[2:] + ['--recompute']!r}\n" + _PHASE_CHILD
    runs = []
    for _ in range(repeat):
        out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True,
                             check=True).stdout
        runs.append(json.loads(out.splitlines()[-1]))
    print(f"  steps of a warm evaluate (cumulative, median of {repeat} runs):")
    for k in runs[0]:
        print(f"    {k:<52s} {1e3 * statistics.median(r.get(k, 0.0) for r in runs):7.1f} ms")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs of each command (median reported)")
    ap.add_argument("--cold", action="store_true", help="also one evaluate on an empty cache")
    ap.add_argument("--baseline", help="a checkout of another version: its warm evaluate is timed alongside")
    ap.add_argument("--checks", action="store_true", help="time the pose data's damage checks instead")
    ap.add_argument("--phases", action="store_true", help="time the steps of a warm evaluate instead")
    a = ap.parse_args(argv)
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    if a.checks or a.phases:
        print(f"{machine()}; {load()} before")
        if a.checks:
            time_checks()
        else:
            compile_bytecode(ROOT)
            timed(EVALUATE, env)               # fills the cache
            time_phases(a.repeat, env)
        print(f"{load()} after")
        return
    print(f"{machine()}; {load()} before")
    for tree in [ROOT] + ([Path(a.baseline)] if a.baseline else []):
        compile_bytecode(tree)
    print("  codesign's bytecode compiled first (python -m compileall), as an install compiles it")
    timed(EVALUATE, env)                       # fills the cache (and the OS page cache)
    cases = {FLOOR: ["-c", "import casadi, numpy"],
             "codesign --help": ["-m", "codesign.cli", "--help"],
             WARM: EVALUATE, ANEW: EVALUATE + ["--recompute"]}
    envs, cwds = {k: env for k in cases}, {k: ROOT for k in cases}
    if a.baseline:
        k = f"the same evaluate from {a.baseline} (warm)"
        cases[k], envs[k], cwds[k] = EVALUATE, dict(os.environ, PYTHONPATH=str(Path(a.baseline).resolve())), a.baseline
        timed(EVALUATE, envs[k], a.baseline)   # its own cache entries
    runs = {k: [] for k in cases}
    for _ in range(a.repeat):                  # interleaved, so a load change hits all alike
        for k, args in cases.items():
            runs[k].append(timed(args, envs[k], cwds[k]))
    med = {k: statistics.median(w for w, _, _ in v) for k, v in runs.items()}
    cpu = {k: statistics.median(c for _, c, _ in v) for k, v in runs.items()}
    for k, v in runs.items():
        print(f"  {k:<58s} median {med[k]:6.2f} s, CPU {cpu[k]:5.2f} s  (runs {', '.join(f'{w:.2f}' for w, _, _ in v)})")
    for k, v in runs.items():
        if cases[k][:len(EVALUATE)] == EVALUATE:
            print(f"  {k}: from its last line of output to its end, median "
                  f"{1e3 * statistics.median(x for _, _, x in v):.0f} ms")
    floor, warm = med[FLOOR], med[WARM]
    for k, what in ((WARM, "warm evaluate (its result stored)"), (ANEW, "warm evaluate anew (pass over the poses)")):
        print(f"  {what} / import floor = {med[k] / floor:.1f}x (CPU time {cpu[k] / cpu[FLOOR]:.1f}x); "
              f"target at most {TARGET:g}x: {'met' if med[k] / floor <= TARGET else 'not met'}")
    if a.baseline:
        k = f"the same evaluate from {a.baseline} (warm)"
        print(f"  baseline warm evaluate / import floor = {med[k] / floor:.1f}x (CPU time {cpu[k] / cpu[FLOOR]:.1f}x); "
              f"this version is {med[k] / warm:.2f}x faster")
    if a.cold:
        with tempfile.TemporaryDirectory(prefix="codesign-cold-") as d:
            dt, dc, _ = timed(EVALUATE, dict(env, CODESIGN_CACHE=d))
        print(f"  codesign evaluate ... (cold: empty cache, compiles and draws) {dt:6.1f} s, CPU {dc:5.1f} s")
    print(f"{load()} after")


if __name__ == "__main__":
    main()
