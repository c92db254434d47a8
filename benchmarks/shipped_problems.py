"""Benchmark: `codesign solve` of every shipped design problem, one after the other, each as a user
runs it (`codesign solve problems/NAME.toml --out DIR`, a fresh DIR, the default sample and the
problem's own starts), with its wall and CPU time and the load; prints the markdown table of
docs/solving.md's "Expected times and bounds of the shipped problems" (objective, the variables on
a bound, converged starts, wall, CPU, load) and the CPU model.

The calibration problem (calibrate_paper_table4.toml) is `codesign calibrate`'s, not a solve's,
and is left out. A problem whose solve fails or does not converge is listed with its status.

    python benchmarks/shipped_problems.py [NAME ...] [--samples N]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import timed_run  # noqa: E402
from bench_joint_solve import machine  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
NOT_SOLVED = {"calibrate_paper_table4"}       # codesign calibrate's


def _bounds(res: dict) -> str:
    """The variables the optimum ends on, as `name lower|upper`, joined."""
    on = (res.get("explanation") or {}).get("variables_on_bounds") or []
    return "; ".join(f"{v['variable']} {v['bound']}" for v in on) or "none"


def _objective(res: dict) -> str:
    if res["status"] != "converged":
        return res["status"]
    unit = res.get("objective_unit") or ""
    return f"{res['objective_kind']} {res['objective']:.4g} {unit}".strip()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("names", nargs="*", help="problem names (default: every file of problems/ but the calibration)")
    ap.add_argument("--samples", type=int, help="override every problem's sample size (codesign solve --samples)")
    a = ap.parse_args(argv)
    names = a.names or sorted(p.stem for p in (ROOT / "problems").glob("*.toml") if p.stem not in NOT_SOLVED)
    print(f"machine: {machine()}", flush=True)
    rows = []
    with tempfile.TemporaryDirectory(prefix="shipped_problems_") as tmp:
        for name in names:
            out = Path(tmp) / name
            cmd = [sys.executable, "-m", "codesign.cli", "solve", str(ROOT / "problems" / f"{name}.toml"),
                   "--out", str(out), "--quiet"] + (["--samples", str(a.samples)] if a.samples else [])
            r = timed_run.run(cmd, cwd=ROOT)
            try:
                res = json.loads((out / "result.json").read_text())
                obj, bounds = _objective(res), _bounds(res)
                starts = f"{res['solver']['n_converged']}/{res['solver']['multistart']}"
            except (OSError, ValueError, KeyError):
                tail = r["stderr"].strip().splitlines()[-1:] or [""]
                obj, bounds, starts = f"failed (exit {r['returncode']}: {tail[0][:80]})", "", ""
            rows.append((name, obj, bounds, starts, r))
            print(f"  {name}: {obj}, {r['wall_s']:.1f} s", file=sys.stderr, flush=True)
    print("| problem | objective | on a bound | converged starts | wall (s) | CPU (s) | load (start–end) |")
    print("|---|---|---|---|---|---|---|")
    for name, obj, bounds, starts, r in rows:
        print(f"| `{name}` | {obj} | {bounds} | {starts} | {r['wall_s']:.1f} | {r['cpu_s']:.1f} | "
              f"{r['load_start']:.2f}–{r['load_end']:.2f} |")
    print(f"\nsamples: {a.samples or 'each problem its own'}")


if __name__ == "__main__":
    timed_run.run_main(main)
