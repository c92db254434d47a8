"""Benchmark: how quickly the `codesign` command answers, side by side with Python's own start-up.

Times, as subprocesses run back to back (median of --repeat runs each): `python -c 'import
casadi, numpy'` (the floor: any command needs both), `codesign --help` (the parser alone),
and a warm `codesign evaluate --tech gen2 --ratio 57 --json` (cache filled: compiled library,
pose sample, pose data, reference metrics); then the ratio of the warm evaluate to the
import floor, and, with --cold, one evaluate on an empty cache (a fresh $CODESIGN_CACHE:
it compiles the library and draws the sample). Prints the CPU model and the load average.

With --baseline DIR (a checkout of an earlier commit, e.g. `git archive COMMIT | tar -x -C
DIR`), the warm evaluate of that checkout is timed too, in the same interleaved runs.

    python benchmarks/bench_cli.py [--repeat 5] [--cold] [--baseline DIR]
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_joint_solve import load, machine  # noqa: E402

EVALUATE = ["-m", "codesign.cli", "evaluate", "--tech", "gen2", "--ratio", "57", "--json"]


def timed(args, env, cwd=ROOT) -> float:
    t = time.perf_counter()
    subprocess.run([sys.executable, *args], cwd=cwd, env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs of each command (median reported)")
    ap.add_argument("--cold", action="store_true", help="also one evaluate on an empty cache")
    ap.add_argument("--baseline", help="a checkout of another version: its warm evaluate is timed alongside")
    a = ap.parse_args(argv)
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    print(f"{machine()}; {load()} before")
    timed(EVALUATE, env)                       # fills the cache (and the OS page cache)
    cases = {"python -c 'import casadi, numpy'": ["-c", "import casadi, numpy"],
             "codesign --help": ["-m", "codesign.cli", "--help"],
             "codesign evaluate --tech gen2 --ratio 57 --json (warm)": EVALUATE}
    envs, cwds = {k: env for k in cases}, {k: ROOT for k in cases}
    if a.baseline:
        k = f"the same evaluate from {a.baseline} (warm)"
        cases[k], envs[k], cwds[k] = EVALUATE, dict(os.environ, PYTHONPATH=str(Path(a.baseline).resolve())), a.baseline
        subprocess.run([sys.executable, *EVALUATE], cwd=a.baseline, env=envs[k], check=True,
                       stdout=subprocess.DEVNULL)          # its own cache entries
    runs = {k: [] for k in cases}
    for _ in range(a.repeat):                  # interleaved, so a load change hits all alike
        for k, args in cases.items():
            runs[k].append(timed(args, envs[k], cwds[k]))
    med = {k: statistics.median(v) for k, v in runs.items()}
    for k, v in runs.items():
        print(f"  {k:<58s} median {med[k]:6.2f} s  (runs {', '.join(f'{x:.2f}' for x in v)})")
    floor = med["python -c 'import casadi, numpy'"]
    warm = med["codesign evaluate --tech gen2 --ratio 57 --json (warm)"]
    print(f"  warm evaluate / import floor = {warm / floor:.1f}x")
    if a.baseline:
        base = med[f"the same evaluate from {a.baseline} (warm)"]
        print(f"  baseline warm evaluate / import floor = {base / floor:.1f}x; this version is {base / warm:.2f}x faster")
    if a.cold:
        with tempfile.TemporaryDirectory(prefix="codesign-cold-") as d:
            dt = timed(EVALUATE, dict(env, CODESIGN_CACHE=d))
        print(f"  codesign evaluate ... (cold: empty cache, compiles and draws) {dt:6.1f} s")
    print(f"{load()} after")


if __name__ == "__main__":
    main()
