"""Benchmark: what this machine charges for memory a process touches for the first time.

The report's processes each read a sample's pose data (~150 MiB) into fresh arrays. On a virtual
machine whose free memory goes back to the host (virtio-balloon free page reporting), the first
touch of such memory costs the host's work as well as the kernel's zeroing, and a run's time then
depends on how much memory its processes touch afresh, not only on its instructions. This script
reads one file into memory five ways and prints the wall, user and system time of each (in this
process, and in a new process for the last two lines):

1. into fresh memory (np.empty, then readinto),
2. into the same memory again,
3. into fresh memory right after freeing the first (the kernel's recently freed pages),
4. into fresh memory in a new process at once (pages freed a moment ago, by another process),
5. into fresh memory in a new process after SECONDS idle (pages freed that long ago).

    python benchmarks/bench_fresh_memory.py [--mb 512] [--idle 10]   # the idle time of line 5, in seconds
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_joint_solve import load, machine  # noqa: E402


def _usage():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return time.perf_counter(), r.ru_utime, r.ru_stime


def _read_into(path, a):
    with open(path, "rb") as fh:
        fh.readinto(memoryview(a).cast("B"))


def _timed(label, fn):
    t0, u0, s0 = _usage()
    out = fn()
    t1, u1, s1 = _usage()
    print(f"  {label:<58s} wall {t1 - t0:6.3f} s  user {u1 - u0:6.3f} s  system {s1 - s0:6.3f} s", flush=True)
    return out


def _fresh(path):
    """The file read into fresh memory (a new array of its size)."""
    a = np.empty(os.path.getsize(path), np.uint8)
    _read_into(path, a)
    return a


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mb", type=int, default=512, help="size of the file read (MiB)")
    ap.add_argument("--idle", type=float, default=10.0, help="seconds idle before line 5")
    ap.add_argument("--one-read", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one_read:                  # in a new process: lines 4 and 5
        path, label = args.one_read
        _timed(label, lambda: _fresh(path))
        return
    print(f"{machine()}; {load()}")
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "data.bin")
        with open(path, "wb") as fh:
            fh.write(np.random.default_rng(0).bytes(args.mb << 20))   # in the page cache from now on
        print(f"reading {args.mb} MiB from the page cache:")
        kept = [_timed("1. into fresh memory", lambda: _fresh(path))]
        _timed("2. into the same memory again", lambda: _read_into(path, kept[0]))
        kept.clear()                                   # freed: its pages go back to the kernel
        _timed("3. into fresh memory, right after freeing the first", lambda: _fresh(path))
        for label, idle in (("4. fresh memory in a new process, at once", 0.0),
                            (f"5. fresh memory in a new process, after {args.idle:g} s idle", args.idle)):
            time.sleep(idle)
            subprocess.run([sys.executable, os.path.abspath(__file__), "--one-read", path, label], check=True)
    print(load())


if __name__ == "__main__":
    main()
