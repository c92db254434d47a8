"""Benchmark: the whole `codesign report` of this checkout against that of an earlier commit, run
side by side on this machine (issue 17, item 4: the default report at least 2x faster than commit
1a16e8f's, from an empty result folder with a warm compile cache).

Each code runs as its own `python -m codesign.cli report --out DIR` (a fresh, empty DIR every
run; the compile cache is the user's, shared and content-keyed), the baseline from a checkout of
its commit (`git archive REV`, in a temporary folder). The runs alternate (baseline, this, this,
baseline, ...), so that a drift of the machine's load hits both alike. One unmeasured warm-up run
of each code first fills the compile and pose-data caches under that code's keys (an edit of the
evaluator changes the pose data's key: its first run also computes them, 40 s more).

`--sections` names this checkout's reports to time, comma-separated: `all` (the whole report),
`paper` (`report --paper-only`: sections 1 to 9, the analyses 1a16e8f's report has) and `no-cycle`
(`report --no-cycle`: sections 1 to 10, the report that issue 17's figures describe; section 11, the
safe cycle time, came with issue 16); `both` is `all,paper`.

Prints the CPU model, each run's wall and CPU time (user + system of the report and its worker
processes) with the load average (1 min) at its start and end, the means and the ratios
baseline / this. Report options (e.g. `--samples 40000` for a quick look) go after `--`.

    python benchmarks/bench_report_sbs.py --baseline 1a16e8f [--rounds 2] [--sections all,paper,no-cycle]
        [--no-warmup] [-- --samples 40000]

Needs a git clone (the baseline's code comes from its history) and the baseline's dependencies
(those of this checkout serve every commit since 1a16e8f). Ctrl-C or SIGTERM ends the running
report's whole process group and removes the temporary folders.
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
import timed_run  # noqa: E402
from bench_joint_solve import machine  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def checkout(rev: str, into: Path) -> Path:
    """The tree of commit `rev` of this clone, extracted into `into` (git archive | tar)."""
    into.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(REPO), "archive", rev], capture_output=True)
    if archive.returncode:
        raise SystemExit(f"bench_report_sbs: --baseline {rev}: git archive failed: "
                         f"{archive.stderr.decode(errors='replace').strip()} (expected a commit of this clone)")
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive.stdout, check=True)
    return into


def run_report(code: Path, out: Path, args: list[str]) -> dict:
    """One `codesign report --out OUT` of the code in `code` (its own PYTHONPATH); wall and CPU seconds."""
    r = timed_run.run([sys.executable, "-m", "codesign.cli", "report", "--out", str(out), "--quiet", *args],
                      cwd=code, env={**os.environ, "PYTHONPATH": str(code)})
    if r["returncode"]:
        tail = r["stderr"].strip().splitlines()[-5:]
        raise SystemExit(f"bench_report_sbs: the report of {code} failed (exit {r['returncode']}):\n  "
                         + "\n  ".join(tail))
    return r


SECTIONS = {"all": ["this"], "paper": ["this_paper"], "no-cycle": ["this_no_cycle"], "both": ["this", "this_paper"]}


def _sections(text: str) -> list[str]:
    """--sections: comma-separated names of SECTIONS -> the runners, each once, in the order given."""
    names = [t.strip() for t in text.split(",") if t.strip()]
    bad = [t for t in names if t not in SECTIONS]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of {', '.join(SECTIONS)}, got {text!r}")
    return list(dict.fromkeys(who for t in names for who in SECTIONS[t]))


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    argv = argv[:argv.index("--")] if "--" in argv else argv
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", default="1a16e8f", help="the commit to compare with (default 1a16e8f)")
    ap.add_argument("--rounds", type=int, default=2, help="measured runs of each code (default 2)")
    ap.add_argument("--sections", type=_sections, default=["this"],
                    help="this checkout's reports, comma-separated: all (the whole report, the default), paper "
                         "(--paper-only), no-cycle (--no-cycle); both = all,paper")
    ap.add_argument("--no-warmup", action="store_true", help="skip the unmeasured first run of each code")
    a = ap.parse_args(argv)
    if a.rounds < 1:
        ap.error("--rounds: expected an integer >= 1")
    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory(prefix="bench_report_sbs_") as tmp:
        tmp = Path(tmp)
        # who -> (the code's folder, its report's own flags, its name in the output)
        runner = {"baseline": (checkout(a.baseline, tmp / "baseline"), [], a.baseline),
                  "this": (REPO, [], "this checkout"), "this_paper": (REPO, ["--paper-only"], "this --paper-only"),
                  "this_no_cycle": (REPO, ["--no-cycle"], "this --no-cycle")}
        names = {who: name for who, (_, _, name) in runner.items()}

        def report(who, out):
            code, flags, _ = runner[who]
            return run_report(code, out, flags + extra)
        mine = a.sections
        if not a.no_warmup:                    # one run per code: --paper-only's caches are the whole run's
            for who in ("baseline", mine[0]):
                r = report(who, tmp / f"warmup_{who}")
                print(f"warm-up {names[who]:<18s} wall {r['wall_s']:7.1f} s  (not counted)", flush=True)
        order = []
        for k in range(a.rounds):              # baseline first, then last, then first, ...
            order += ["baseline", *mine] if k % 2 == 0 else [*mine[::-1], "baseline"]
        runs = {who: [] for who in ["baseline", *mine]}
        print(f"{'code':<18s} {'start':>8s} {'wall (s)':>9s} {'CPU (s)':>9s}  load start -> end")
        for k, who in enumerate(order):
            start = time.strftime("%H:%M:%S")
            r = report(who, tmp / f"run{k}_{who}")
            runs[who].append(r)
            print(f"{names[who]:<18s} {start:>8s} {r['wall_s']:9.1f} {r['cpu_s']:9.1f}  "
                  f"{r['load_start']:.1f} -> {r['load_end']:.1f}", flush=True)
    wall = {who: statistics.fmean(r["wall_s"] for r in rs) for who, rs in runs.items()}
    cpu = {who: statistics.fmean(r["cpu_s"] for r in rs) for who, rs in runs.items()}
    for who in mine:
        print(f"{names[who]}: mean wall {wall[who]:.1f} s against {a.baseline}'s {wall['baseline']:.1f} s: "
              f"ratio {wall['baseline'] / wall[who]:.2f}x; mean CPU {cpu[who]:.1f} s against "
              f"{cpu['baseline']:.1f} s: ratio {cpu['baseline'] / cpu[who]:.2f}x")
    print(f"report options: {' '.join(extra) or '(defaults)'}")


if __name__ == "__main__":
    timed_run.run_main(main)
