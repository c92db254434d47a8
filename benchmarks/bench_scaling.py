"""Benchmark: `codesign solve` time and peak memory against the sample size and against the number
of design variables, each run a `codesign solve` subprocess, with the fitted growth.

Sample size: one problem (default problems/codesign_gen2_speed.toml, 14 variables) at
--poses kept poses (default 10k, 30k, 100k, 300k, 1M; the raw Latin-hypercube size `--samples`
is each target over the problem's kept fraction, measured by a first small run). Each size runs
twice: first on a fresh sample (the run draws it, computes the pose data and the reference
M_gm, and keeps them in the cache), then warm (it reads them). Design variables: the
problems of --problems (default 1, 6, 14 and 21 variables: one global Gen2 ratio, six per-joint
ratios, the UR5e task co-design, and the 10-joint synthetic arm of benchmarks/chain_arm.py with
its 10 ratios, 10 torques and reach) at --variables-samples raw poses, each a fresh then a warm run.

The runs use a private compile cache (a temporary folder, removed at the end) holding copies of
the compiled libraries of $CODESIGN_CACHE (or ~/.cache/codesign), not its samples or pose
data: a million poses' pose data is about 1.8 GiB and stays out of the user's cache. A
library missing there is compiled by the problem's first run (--warm-up, excluded from the
tables). Memory: the peak resident set of the solve process (getrusage of the child). Time:
the process's wall time (start-up, sample, solve, result files) and the solve's own
`solver.total_time_s`. The growth: least squares of log(time) on log(poses) (or log(variables)),
and of peak memory on poses (MiB per 1,000 poses). Prints the CPU model and the load.

    python benchmarks/bench_scaling.py [--poses 10000 30000 100000 300000 1000000]
        [--problem FILE] [--problems FILE ...] [--variables-samples 164000] [--skip-poses | --skip-variables]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_joint_solve import load, machine  # noqa: E402
import chain_arm  # noqa: E402

KEPT_OUT = {"samples", "pose_data", "reference_M_gm", "reference_metrics"}   # per sample: not copied


def private_cache(dest: Path) -> Path:
    """A compile cache at dest with copies of the user's compiled libraries and records."""
    src = Path(os.environ.get("CODESIGN_CACHE") or Path.home() / ".cache" / "codesign")
    dest.mkdir(parents=True)
    if src.is_dir():
        for entry in src.iterdir():
            if entry.name not in KEPT_OUT and entry.is_dir():
                shutil.copytree(entry, dest / entry.name, symlinks=True)
    return dest


def solve(problem, raw, out, cache) -> dict:
    """One `codesign solve PROBLEM --samples RAW` subprocess: wall s, peak MiB and its result's figures."""
    if out.exists():
        shutil.rmtree(out)
    env = dict(os.environ, CODESIGN_CACHE=str(cache))
    cmd = [sys.executable, "-m", "codesign.cli", "solve", str(problem), "--samples", str(int(raw)), "--out", str(out),
           "--quiet"]
    t = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        _, status, usage = os.wait4(proc.pid, 0)
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    wall = time.perf_counter() - t
    err = proc.stderr.read()
    proc.stderr.close()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode not in (0, 3):
        raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}:\n{err[-2000:]}")
    res = json.loads((out / "result.json").read_text())
    return {"wall_s": wall, "peak_mib": usage.ru_maxrss / 1024, "solve_s": res["solver"]["total_time_s"],
            "poses": res["provenance"]["n_poses"], "raw": res["provenance"]["sample_n_raw"],
            "variables": sum(len(v) if isinstance(v, list) else 1 for v in res["design"].values()),
            "status": res["status"], "nit": res["nit"], "objective": res["objective"],
            "path": res["solver"].get("path")}


def fit_power(x, y) -> float:
    """The exponent b of y = a x^b, least squares on logs."""
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def row(label, r, extra="") -> str:
    return (f"| {label} | {r['poses']:,} | {r['variables']} | {r['wall_s']:.1f} | {r['solve_s']:.1f} | "
            f"{r['peak_mib']:.0f} | {r['status']} ({r['nit']} it.) | {extra} |")


HEAD = ("| run | poses | variables | process wall (s) | solve (s) | peak memory (MiB) | status | |\n"
        "|---|---|---|---|---|---|---|---|")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, nargs="+", default=[10_000, 30_000, 100_000, 300_000, 1_000_000])
    ap.add_argument("--problem", default=str(ROOT / "problems" / "codesign_gen2_speed.toml"))
    ap.add_argument("--problems", nargs="+", default=None,
                    help="problems of the variables table (default: 1, 6, 14, 21 variables)")
    ap.add_argument("--variables-samples", type=int, default=164_000, help="raw poses of the variables table")
    ap.add_argument("--skip-poses", action="store_true")
    ap.add_argument("--skip-variables", action="store_true")
    a = ap.parse_args(argv)
    print(f"{machine()}; {load()}", flush=True)
    with tempfile.TemporaryDirectory(prefix="codesign-scaling-") as tmp:
        tmp = Path(tmp)
        cache = private_cache(tmp / "cache")
        if not a.skip_poses:
            warm = solve(a.problem, 2000, tmp / "out", cache)         # compiles what is missing; the kept fraction
            kept = warm["poses"] / warm["raw"]
            print(f"\nsample size: {Path(a.problem).name} (kept fraction {kept:.4f}; warm-up {warm['wall_s']:.1f} s)",
                  flush=True)
            print(HEAD)
            rows = []
            for n in a.poses:
                raw = round(n / kept)
                first = solve(a.problem, raw, tmp / "out", cache)
                print(row("fresh sample", first, f"{load()}"), flush=True)
                again = solve(a.problem, raw, tmp / "out", cache)
                print(row("warm", again, f"objective {again['objective']:.6g}; {load()}"), flush=True)
                rows.append(again)
                shutil.rmtree(cache / "pose_data", ignore_errors=True)   # keep the disk use to one size's
                shutil.rmtree(cache / "samples", ignore_errors=True)
            if len(rows) > 1:
                n = np.array([r["poses"] for r in rows], dtype=float)
                mib = np.array([r["peak_mib"] for r in rows])
                slope, icpt = np.polyfit(n / 1000, mib, 1)
                print(f"growth (warm runs): process wall ~ n^{fit_power(n, [r['wall_s'] for r in rows]):.2f}, "
                      f"solve ~ n^{fit_power(n, [r['solve_s'] for r in rows]):.2f}, peak memory "
                      f"{icpt:.0f} MiB + {slope:.2f} MiB per 1,000 poses (~ n^{fit_power(n, mib):.2f})", flush=True)
        if not a.skip_variables:
            problems = a.problems or [ROOT / "problems" / f for f in (
                "ur5e_global_ratio_gen2.toml", "ur5e_per_joint_gen2.toml", "codesign_gen2_speed.toml")] + [
                chain_arm.write(tmp / "chain")]
            print(f"\ndesign variables, --samples {a.variables_samples}:")
            print(HEAD)
            rows = []
            for prob in problems:
                solve(prob, 2000, tmp / "out", cache)                   # compiles what is missing
                first = solve(prob, a.variables_samples, tmp / "out", cache)
                print(row(f"{Path(prob).stem}, fresh sample", first, load()), flush=True)
                again = solve(prob, a.variables_samples, tmp / "out", cache)
                print(row(f"{Path(prob).stem}, warm", again, f"objective {again['objective']:.6g}; {load()}"),
                      flush=True)
                rows.append(again)
            if len(rows) > 1:
                v = [r["variables"] for r in rows]
                print(f"growth (warm runs): process wall ~ v^{fit_power(v, [r['wall_s'] for r in rows]):.2f}, "
                      f"solve ~ v^{fit_power(v, [r['solve_s'] for r in rows]):.2f}", flush=True)
    print(f"{load()} after")


if __name__ == "__main__":
    main()
