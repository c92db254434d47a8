"""Fault injection, for real, in subprocesses: signals at several moments of a solve and a
sweep, corrupt cache entries and checkpoints, unwritable and full output locations,
extreme numbers, traversal in problem names, bad solver options, broken tools.

Each test checks that nothing earlier was lost, nothing half-written remains, no process
of the run is left behind, and that the message names the problem (docs/reliability.md).
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.subprocess

SAMPLES = "2000"
GLOBAL = """[problem]
name = "{name}"
technology = "gen2"
[variables.gear_ratio]
unit = "-"
lower = {lo}
upper = {hi}
initial = {x0}
[objective]
kind = "M_gm_smooth"
smoothing = 0.03
[sample]
n_raw = 3000
seed = 3
[solver]
multistart = {k}
"""


# ---- helpers --------------------------------------------------------------------------------
def _env(tmp, **extra):
    env = dict(os.environ, PYTHONUNBUFFERED="1", TMPDIR=str(tmp))
    env.pop("CODESIGN_DEBUG", None)
    env.update({k: str(v) for k, v in extra.items()})
    return env


def cli(args, tmp, timeout=300, **env):
    """Run `codesign ARGS` to the end; (returncode, stdout, stderr)."""
    r = subprocess.run([sys.executable, "-m", "codesign.cli", *args], capture_output=True, text=True,
                       timeout=timeout, env=_env(tmp, **env))
    return r.returncode, r.stdout, r.stderr


def start(args, tmp, **env):
    """Start `codesign ARGS` in its own process group (its workers join the group)."""
    return subprocess.Popen([sys.executable, "-m", "codesign.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=_env(tmp, **env), start_new_session=True)


def live_processes(match) -> list[int]:
    """Pids of live (not zombie) processes for which match(proc_dir, stat_fields) holds."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            fields = stat[stat.rindex(")") + 2:].split()
            if fields[0] != "Z" and match(d, fields):
                out.append(int(d.name))
        except OSError:
            continue
    return out


def group_members(pgid: int) -> list[int]:
    """Live processes of process group pgid (orphaned workers keep their group)."""
    return live_processes(lambda d, fields: int(fields[2]) == pgid)


def assert_no_process_left(pgid: int, wait_s=5.0):
    t = time.monotonic()
    while group_members(pgid) and time.monotonic() - t < wait_s:
        time.sleep(0.1)
    left = group_members(pgid)
    if left:
        os.killpg(pgid, signal.SIGKILL)
    assert not left, f"processes left behind: {left}"


def wait_for_handlers(pid, timeout=60):
    """Wait until the child catches SIGTERM (its handlers are installed once Python has
    started and imported codesign.cli; before that a signal simply kills it, writing nothing)."""
    t = time.monotonic()
    while time.monotonic() - t < timeout:
        try:
            caught = int(next(ln for ln in Path(f"/proc/{pid}/status").read_text().splitlines()
                              if ln.startswith("SigCgt:")).split()[1], 16)
        except (OSError, StopIteration):
            return
        if caught & (1 << (signal.SIGTERM - 1)):
            return
        time.sleep(0.05)
    raise AssertionError("the child never installed its signal handlers")


def wait_for_line(proc, text, timeout=120):
    """Read the child's stdout until a line contains text; the lines read."""
    lines, t = [], time.monotonic()
    while time.monotonic() - t < timeout:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if text in line:
            return lines
    raise AssertionError(f"never printed {text!r}: {lines}")


def snapshot(folder: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())} \
        if folder.exists() else {}


def strays(parent: Path) -> list[str]:
    """Half-written leftovers of a transaction beside an output folder."""
    return [p.name for p in parent.iterdir() if ".new-" in p.name or ".old-" in p.name or ".probe-" in p.name]


def one_line_error(err: str, *words):
    assert "Traceback" not in err, err
    lines = [ln for ln in err.strip().splitlines() if "error:" in ln]
    assert lines, err
    for w in words:
        assert w in lines[-1], (w, err)


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    d = tmp_path_factory.mktemp("problems")
    quick = d / "quick.toml"
    quick.write_text(GLOBAL.format(name="quick", lo=5.0, hi=200.0, x0=30.0, k=1))
    slow = d / "slow.toml"                  # many starts: a signal lands in the middle of the multistart
    slow.write_text(GLOBAL.format(name="slow", lo=5.0, hi=200.0, x0=30.0, k=40))
    return {"quick": quick, "slow": slow}


@pytest.fixture(scope="module")
def earlier(problem, tmp_path_factory):
    """A complete earlier solve result, made once; tests copy it."""
    tmp = tmp_path_factory.mktemp("earlier")
    rc, out, err = cli(["solve", str(problem["quick"]), "--out", str(tmp / "res"), "--quiet"], tmp)
    assert rc == 0, err
    return tmp / "res"


# ---- 1. signals -------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("moment", ["setup", "multistart"])
def test_signal_stops_a_solve_and_keeps_the_earlier_result(sig, moment, problem, earlier, tmp_path):
    out = tmp_path / "res"
    shutil.copytree(earlier, out)
    before = snapshot(out)
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    p = start(["solve", str(problem["slow"]), "--out", str(out)], tmpdir)
    if moment == "setup":
        wait_for_handlers(p.pid)
        time.sleep(0.5)                                 # importing, sampling, compiling
    else:
        wait_for_line(p, "start 2/")                    # IPOPT is inside the multistart
    t = time.monotonic()
    os.kill(p.pid, sig)
    _, err = p.communicate(timeout=30)
    took = time.monotonic() - t
    assert p.returncode == {signal.SIGINT: 130, signal.SIGTERM: 143}[sig], err
    assert took < 10, took
    assert signal.Signals(sig).name in err or moment == "setup" and "Interrupt" in err, err
    assert snapshot(out) == before                      # the earlier result is exactly as it was
    assert json.loads((out / "result.json").read_text())["problem"] == "quick"
    assert strays(tmp_path) == []                       # no half-written folder beside it
    assert not list(tmpdir.glob("codesign-ipopt-*"))    # IPOPT's temporary log folder is gone
    assert_no_process_left(p.pid)


# long enough that a signal sent once the first point is checkpointed finds the workers still computing:
# 8 points on 2,000 poses (3 ms a point) once ended between the first checkpoint and the signal
SWEEP_RATIOS, SWEEP_SAMPLES = 100, "20000"


def _sweep_args(out, n=SWEEP_RATIOS):
    ratios = ",".join(f"{r:.6g}" for r in np.linspace(10.0, 200.0, n))
    return ["sweep", "--tech", "gen2,gen3", "--ratios", ratios, "--samples", SWEEP_SAMPLES, "--out", str(out),
            "--workers", "2", "--quiet"]


@pytest.mark.slow
@pytest.mark.parametrize("how", ["SIGTERM-early", "SIGTERM-late", "SIGINT-group"])
def test_signal_stops_a_sweep_without_orphans_and_it_resumes(how, tmp_path):
    out = tmp_path / "sw"
    p = start(_sweep_args(out), tmp_path)
    if how == "SIGTERM-early":
        wait_for_handlers(p.pid)
        time.sleep(1.0)
    else:
        t = time.monotonic()
        while not list((out / "points").glob("*.json")) and time.monotonic() - t < 120:
            time.sleep(0.05)
    if how == "SIGINT-group":
        os.killpg(p.pid, signal.SIGINT)                 # Ctrl-C in a terminal reaches the whole group
    else:
        os.kill(p.pid, signal.SIGTERM)                  # a batch system signals the parent only
    _, err = p.communicate(timeout=30)
    assert p.returncode == (130 if how.startswith("SIGINT") else 143), err
    assert_no_process_left(p.pid)                       # no worker keeps computing
    done = {f.name: f.stat().st_mtime_ns for f in (out / "points").glob("*.json")} if (out / "points").exists() else {}
    for f in (out / "points").glob("*.json") if done else []:
        json.loads(f.read_text())                       # every checkpoint is whole
    rc, stdout, err = cli(_sweep_args(out), tmp_path)
    assert rc == 0, err
    assert f"{2 * SWEEP_RATIOS} points" in stdout
    for name, mtime in done.items():                    # nothing checkpointed was recomputed
        assert (out / "points" / name).stat().st_mtime_ns == mtime


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_stops_a_report_and_its_background_sweep(sig, tmp_path):
    """A signal while the report's background sweep runs in threads beside its solves: the run ends
    at once, with the signal's exit code, and no sweep worker keeps computing (the threads' pools
    are stopped, not waited for)."""
    out = tmp_path / "report"
    p = start(["report", "--out", str(out), "--samples", "3000", "--workers", "2"], tmp_path)
    wait_for_line(p, "starts.csv and solve.log grow", timeout=300)      # a solve, beside the sweep
    assert len(group_members(p.pid)) > 2                                # the sweep's workers are running
    os.kill(p.pid, sig)
    t = time.monotonic()
    _, err = p.communicate(timeout=60)
    assert time.monotonic() - t < 30, "the report took too long to end"
    assert p.returncode == {signal.SIGINT: 130, signal.SIGTERM: 143}[sig], err
    assert "Traceback" not in err and "interrupted" in err
    assert_no_process_left(p.pid)
    assert not (out / "results.md").exists()                           # nothing claims a result


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)], ids=["SIGTERM", "SIGINT"])
def test_an_error_after_a_signal_is_that_signal(sig, code, monkeypatch, capsys):
    """A signal that a C library swallowed and turned into its own error (CasADi's RuntimeError
    from an IPOPT callback, a worker stopped mid-write): the run ends with the signal's exit code
    and says it was interrupted, not "internal error" (exit 1); without a signal the same error
    is a bug (exit 1)."""
    import argparse
    import codesign.cli as cli_module
    from codesign.infra import interrupt

    def failing(args):
        if args.signalled:
            interrupt._received.append(sig)      # what the handler records when the signal comes
        raise RuntimeError("Error in Function::call for 'design' [IpoptInterface]")

    def parser():
        ap = argparse.ArgumentParser(prog="codesign")
        sp = ap.add_subparsers(dest="command", required=True).add_parser("fail")
        sp.add_argument("--signalled", action="store_true")
        sp.set_defaults(func=failing)
        return ap
    monkeypatch.setattr(cli_module, "build_parser", parser)
    monkeypatch.delenv("CODESIGN_DEBUG", raising=False)
    interrupt.reset()
    try:
        assert cli_module.main(["fail", "--signalled"]) == code
        err = capsys.readouterr().err
        assert f"interrupted by {signal.Signals(sig).name}" in err and "RuntimeError" in err
        assert "internal error" not in err
    finally:
        interrupt.reset()
    assert cli_module.main(["fail"]) == 1
    assert "internal error: RuntimeError" in capsys.readouterr().err


# ---- 2-3. cache -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def private_cache(tmp_path_factory):
    """A compile cache filled by one evaluate; tests corrupt copies of it."""
    tmp = tmp_path_factory.mktemp("cache")
    cache = tmp / "cache"
    rc, out, err = cli(["evaluate", "--tech", "gen2", "--samples", SAMPLES, "--json"], tmp, CODESIGN_CACHE=cache)
    assert rc == 0, err
    return cache, json.loads(out)["M_gm_kg"]


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["truncated", "empty", "garbage"])
def test_corrupt_cached_library_is_rebuilt(damage, private_cache, tmp_path):
    src, M_gm = private_cache
    cache = tmp_path / "cache"
    shutil.copytree(src, cache)
    for kept in ("samples", "reference_M_gm", "evaluations"):    # so the run loads every library (cs_det too)
        shutil.rmtree(cache / kept, ignore_errors=True)
    entries = sorted(cache.glob("cs_det-*")) if damage != "truncated" else sorted(cache.glob("cs_*-*"))
    for e in entries:
        lib = next(e.glob("*.so"))
        size = lib.stat().st_size
        if damage == "truncated":
            os.truncate(lib, size // 3)
        elif damage == "empty":
            lib.write_bytes(b"")
        else:
            lib.write_bytes(os.urandom(size))
    rc, out, err = cli(["evaluate", "--tech", "gen2", "--samples", SAMPLES, "--json"], tmp_path, CODESIGN_CACHE=cache)
    assert rc == 0, err                                  # no SIGBUS (-7), no OSError
    assert json.loads(out)["M_gm_kg"] == M_gm            # the same numbers from the rebuilt library
    for e in entries:
        assert f"cache entry {e}" in err and "rebuilding" in err, err
        man = json.loads((e / "manifest.json").read_text())
        assert hashlib.sha256(next(e.glob("*.so")).read_bytes()).hexdigest() == man["sha256"]
    rc, _, err = cli(["evaluate", "--tech", "gen2", "--samples", SAMPLES], tmp_path, CODESIGN_CACHE=cache)
    assert rc == 0 and "rebuilding" not in err           # repaired for good


@pytest.mark.slow
def test_garbage_cache_manifest_is_rebuilt(private_cache, tmp_path):
    src, M_gm = private_cache
    cache = tmp_path / "cache"
    shutil.copytree(src, cache)
    for kept in ("samples", "reference_M_gm", "evaluations"):    # so the run loads every library (cs_det too)
        shutil.rmtree(cache / kept, ignore_errors=True)
    entry = next(cache.glob("cs_det-*"))
    (entry / "manifest.json").write_text("{not json")
    rc, out, err = cli(["evaluate", "--tech", "gen2", "--samples", SAMPLES, "--json"], tmp_path, CODESIGN_CACHE=cache)
    assert rc == 0 and json.loads(out)["M_gm_kg"] == M_gm, err
    assert f"cache entry {entry}: has an unreadable manifest" in err


@pytest.mark.slow
def test_unusable_cache_location_is_a_named_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    rc, _, err = cli(["evaluate", "--samples", SAMPLES], tmp_path, CODESIGN_CACHE=blocker / "cache")
    assert rc == 2
    one_line_error(err, "compile cache", "CODESIGN_CACHE")


@pytest.mark.slow
@pytest.mark.parametrize("cc", ["/bin/true", "/bin/false", "no-such-compiler"])
def test_a_compiler_that_is_not_a_compiler(cc, tmp_path):
    rc, _, err = cli(["evaluate", "--samples", SAMPLES], tmp_path, CODESIGN_CACHE=tmp_path / "c", CC=cc)
    assert rc == 2
    one_line_error(err, cc.split("/")[-1])
    assert "CC" in err or "C compiler" in err


# ---- 5. checkpoints --------------------------------------------------------------------------
def _checkpointed_sweep(tmp_path):
    """A finished sweep of three points: (its arguments, out folder, sweep.csv text, checkpoints)."""
    out = tmp_path / "sw"
    args = ["sweep", "--tech", "gen2", "--ratios", "20,40,60", "--samples", SAMPLES, "--out", str(out),
            "--workers", "1", "--quiet"]
    rc, _, err = cli(args, tmp_path)
    assert rc == 0, err
    return args, out, (out / "sweep.csv").read_text(), sorted((out / "points").glob("*.json"))


@pytest.mark.slow
def test_bad_checkpoints_are_named_moved_aside_and_recomputed(tmp_path):
    args, out, table, files = _checkpointed_sweep(tmp_path)
    files[0].write_bytes(os.urandom(64))                             # garbage
    files[1].write_text(json.dumps({"point": {}, "result": [1, 2]}))  # valid JSON, wrong structure
    rc, _, err = cli(args, tmp_path)
    assert rc == 0, err
    for f in files[:2]:
        assert str(f) in err and "recomputed" in err
        assert (out / "points" / "corrupt" / f.name).exists()        # moved aside, not deleted
        assert json.loads(f.read_text())["result"]["M_gm_kg"] > 0    # recomputed
    assert (out / "sweep.csv").read_text() == table                  # the same numbers again


# ---- 2. output locations -----------------------------------------------------------------------
def _mount_tmpfs(where: Path, opts: str) -> bool:
    where.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    return subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(where)],
                          capture_output=True).returncode == 0


def _umount(where: Path):
    subprocess.run(["umount", "-l", str(where)], capture_output=True)


def test_unwritable_output_is_reported_before_any_work(problem, tmp_path):
    ro = tmp_path / "ro"
    if not _mount_tmpfs(ro, "ro,size=64k"):
        pytest.skip("cannot mount a read-only tmpfs here (needs root)")
    try:
        t = time.monotonic()
        rc, stdout, err = cli(["solve", str(problem["quick"]), "--out", str(ro / "res")], tmp_path)
        assert rc == 2
        one_line_error(err, str(ro), "--out")
        assert "poses" not in stdout and time.monotonic() - t < 20      # failed before sampling/solving
        rc, _, err = cli(["codegen", "--out", str(ro / "cg")], tmp_path)
        assert rc == 2
        one_line_error(err, "--out")
    finally:
        _umount(ro)


@pytest.mark.slow
def test_full_disk_keeps_the_earlier_result(problem, earlier, tmp_path):
    size_kb = sum(f.stat().st_size for f in earlier.iterdir()) // 1024
    full = tmp_path / "full"
    # room for one result (plus tmpfs block rounding) but not for a second one beside it
    if not _mount_tmpfs(full, f"size={int(size_kb * 1.5) + 16}k"):
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        shutil.copytree(earlier, full / "res")
        before = snapshot(full / "res")
        rc, _, err = cli(["solve", str(problem["quick"]), "--out", str(full / "res"), "--quiet"], tmp_path)
        assert rc == 4, err
        one_line_error(err, "No space left on device", str(full))     # the file is named
        assert snapshot(full / "res") == before
        assert strays(full) == []
    finally:
        _umount(full)


def test_out_that_is_a_file_or_holds_foreign_files(problem, tmp_path):
    f = tmp_path / "afile"
    f.write_text("keep me")
    rc, _, err = cli(["solve", str(problem["quick"]), "--out", str(f)], tmp_path)
    assert rc == 2 and f.read_text() == "keep me"
    one_line_error(err, "not a folder")
    d = tmp_path / "mine"
    d.mkdir()
    (d / "notes.txt").write_text("mine")
    rc, _, err = cli(["solve", str(problem["quick"]), "--out", str(d)], tmp_path)
    assert rc == 2 and (d / "notes.txt").read_text() == "mine"
    one_line_error(err, "notes.txt")



def test_report_checks_its_outputs_before_any_work(tmp_path):
    """`report` refuses an --out that is a file, and a --docs that is a folder, at once (before
    any sample is drawn or library compiled: a private, empty cache stays empty)."""
    f = tmp_path / "afile"
    f.write_text("keep me")
    cache = tmp_path / "cache"
    t = time.perf_counter()
    rc, _, err = cli(["report", "--out", str(f), "--samples", "500"], tmp_path, CODESIGN_CACHE=cache)
    assert rc == 2 and f.read_text() == "keep me"
    one_line_error(err, "--out", "not a folder")
    rc, _, err = cli(["report", "--out", str(tmp_path / "r"), "--docs", str(tmp_path), "--samples", "500"],
                     tmp_path, CODESIGN_CACHE=cache)
    assert rc == 2
    one_line_error(err, "--docs", "is a folder")
    assert not (tmp_path / "r").exists() and not any(cache.rglob("*.so")) and time.perf_counter() - t < 120

# ---- 4, 8. numbers and options -------------------------------------------------------------
EXTREME = [
    (["actuator", "hd", "--ratio", "1e308", "--torque", "10"], "--ratio"),
    (["actuator", "hd", "--ratio", "1e-300", "--torque", "10"], "--ratio"),
    (["actuator", "hd", "--ratio", "10", "--torque", "1e308"], "--torque"),
    (["actuator", "hd", "--ratio", "10", "--torque", "1e-300"], "--torque"),
    (["actuator", "hd", "--ratio", "inf", "--torque", "10"], "--ratio"),
    (["actuator", "hd", "--ratio", "nan", "--torque", "10"], "--ratio"),
    (["evaluate", "--reach", "1e-300"], "--reach"),
    (["evaluate", "--reach", "1e308"], "--reach"),
    (["evaluate", "--ratio", "1e308"], "--ratio"),
    (["evaluate", "--ratios", "1e308,1,1,1,1,1"], "--ratios"),
    (["evaluate", "--samples", "0"], "--samples"),
    (["evaluate", "--samples", "-5"], "--samples"),
    (["evaluate", "--samples", "1e12"], "--samples"),
    (["evaluate", "--samples", "1000000000000"], "--samples"),
    (["evaluate", "--seed", "-1"], "--seed"),
    (["evaluate", "--set", "clutch_mass_exponent=1e308"], "clutch_mass_exponent"),
    (["evaluate", "--set", "mechanical_efficiency=inf"], "mechanical_efficiency"),
    (["codegen", "--reach", "1e-300", "--out", "x"], "--reach"),
    (["solve", "problems/default.toml", "--multistart", "0"], "--multistart"),
    (["solve", "problems/default.toml", "--samples", "0"], "--samples"),
    (["sweep", "--ratios", "10", "--out", "x", "--workers", "0"], "--workers"),
    (["sweep", "--ratios", "10", "--out", "x", "--workers", "-2"], "--workers"),
    (["sweep", "--ratios", "1e308", "--out", "x"], "--ratios"),
    (["sweep", "--ratios", "10", "--reach", "1e-300", "--out", "x"], "--reach"),
    (["sweep", "--ratios", "10", "--wrist", "7", "--out", "x"], "--wrist"),
    (["report", "--out", "x", "--workers", "0"], "--workers"),
]


@pytest.mark.parametrize("args,option", EXTREME, ids=[" ".join(a[:1] + a[-2:]) for a, _ in EXTREME])
def test_extreme_numbers_are_rejected_with_the_option_named(args, option, tmp_path, monkeypatch, capsys):
    # in-process (no fault to inject here, only parsing): main() as the console script runs it
    from codesign.cli import main
    monkeypatch.chdir(tmp_path)
    try:
        rc = main(args)
    except SystemExit as exc:             # argparse's own usage errors
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2, err
    one_line_error(err, option)
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_json_is_strict_at_the_corners_of_the_ranges(tmp_path):
    def strict(text):
        return json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in JSON output"))
    for ratio in ("0.1", "10000"):
        for torque in ("0.01", "100000"):
            rc, out, err = cli(["actuator", "gen3", "--ratio", ratio, "--torque", torque, "--json"], tmp_path)
            assert rc == 0, err
            d = strict(out)
            assert d["mass_kg"] > 0 and d["output_inertia_kg_m2"] > 0
    rc, out, err = cli(["evaluate", "--tech", "gen2", "--ratio", "10000", "--reach", "100", "--samples", SAMPLES,
                        "--json"], tmp_path)
    assert rc == 0, err
    assert strict(out)["M_gm_kg"] > 0


@pytest.mark.parametrize("extra,field", [("", "variables.gear_ratio.upper"),
                                         ("[constraints]\npayload_kg = 1e308\n", "constraints.payload_kg"),
                                         ("[constraints]\ntorque_safety_factor = 1e300\n",
                                          "constraints.torque_safety_factor")])
def test_problem_file_numbers_outside_the_model_range(extra, field, tmp_path):
    f = tmp_path / "p.toml"
    f.write_text(GLOBAL.format(name="p", lo=5.0, hi=1e308 if not extra else 200.0, x0=30.0, k=1) + extra)
    rc, _, err = cli(["solve", str(f)], tmp_path)
    assert rc == 2
    one_line_error(err, str(f), field)


# ---- 6. solver options ------------------------------------------------------------------------
@pytest.mark.parametrize("line,words", [("max_itr = 5", ["solver.ipopt.max_itr", "max_iter"]),
                                        ('mu_strategy = "fast"', ["solver.ipopt.mu_strategy", "adaptive"]),
                                        ("tol = -1.0", ["solver.ipopt.tol", "0 <"])])
def test_bad_ipopt_options_fail_before_any_work(line, words, earlier, tmp_path):
    f = tmp_path / "p.toml"
    f.write_text(GLOBAL.format(name="p", lo=5.0, hi=200.0, x0=30.0, k=1) + f"[solver.ipopt]\n{line}\n")
    out = tmp_path / "res"
    shutil.copytree(earlier, out)
    before = snapshot(out)
    rc, stdout, err = cli(["solve", str(f), "--out", str(out)], tmp_path)
    assert rc == 2
    one_line_error(err, str(f), *words)
    assert "poses" not in stdout                         # nothing was sampled or solved
    assert snapshot(out) == before


# ---- 7. names ---------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["../escape", "/tmp/abs", "a/b", ".hidden", "x" * 65, "sp ace"])
def test_problem_names_are_not_paths(name, tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    f = work / "p.toml"
    f.write_text(GLOBAL.format(name=name, lo=5.0, hi=200.0, x0=30.0, k=1))
    r = subprocess.run([sys.executable, "-m", "codesign.cli", "solve", str(f)], capture_output=True, text=True,
                       cwd=work, env=_env(tmp_path), timeout=120)
    assert r.returncode == 2
    one_line_error(r.stderr, "problem.name")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["work"] and sorted(os.listdir(work)) == ["p.toml"]


# ---- 8. one-line errors, --debug ----------------------------------------------------------------
@pytest.mark.parametrize("arm,words", [("/", ["a directory"]), (sys.executable, ["binary"]),
                                       ("/no/such/arm.toml", ["no such file"])])
def test_arm_path_that_is_not_an_arm_file(arm, words, tmp_path):
    rc, _, err = cli(["evaluate", "--arm", arm, "--samples", SAMPLES], tmp_path)
    assert rc == 2
    one_line_error(err, arm, *words)


def test_debug_shows_the_traceback(tmp_path):
    args = ["evaluate", "--arm", "/", "--samples", SAMPLES]
    for extra, env in (([], {"CODESIGN_DEBUG": "1"}), (["--debug"], {})):
        rc, _, err = cli(args + extra, tmp_path, **env)
        assert rc != 0 and "Traceback" in err and "DataError" in err


@pytest.mark.slow
def test_unreachable_scheduler_is_a_named_error(tmp_path):
    t = time.monotonic()
    rc, _, err = cli(["sweep", "--ratios", "10", "--samples", SAMPLES, "--out", str(tmp_path / "s"),
                      "--scheduler", "tcp://127.0.0.1:9", "--quiet"], tmp_path, CODESIGN_SCHEDULER_TIMEOUT=2)
    assert rc == 2 and time.monotonic() - t < 30
    one_line_error(err, "--scheduler", "tcp://127.0.0.1:9")


@pytest.mark.slow
def test_out_of_memory_is_one_line(tmp_path):
    import resource
    limit = 1 << 31                                    # 2 GiB of address space: 20 million poses do not fit

    def cap():
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    r = subprocess.run([sys.executable, "-m", "codesign.cli", "evaluate", "--samples", "20000000"],
                       capture_output=True, text=True, env=_env(tmp_path), preexec_fn=cap, timeout=300)
    if r.returncode == 0:
        pytest.skip("20 million poses fit in 2 GiB here")
    assert r.returncode in (2, 4), r.stderr
    one_line_error(r.stderr, "memory")


# ---- 9-10. spelling and honest designs ----------------------------------------------------------
@pytest.mark.slow
def test_paper_spelling_of_technologies_and_regions(tmp_path):
    rc, out, err = cli(["actuator", "Gen2", "--ratio", "50", "--torque", "28", "--json"], tmp_path)
    assert rc == 0 and json.loads(out)["technology"] == "gen2", err
    rc, out, err = cli(["evaluate", "--tech", "HD", "--region", "Hands_And_Fingers", "--samples", SAMPLES,
                        "--json"], tmp_path)
    assert rc == 0, err
    d = json.loads(out)
    assert d["technologies"] == ["hd"] * 6 and d["region"] == "hands_and_fingers"


def test_reported_design_lies_inside_its_bounds(tmp_path):
    f = tmp_path / "p.toml"                      # the optimum of Gen2 is above 100: the bound is active
    f.write_text(GLOBAL.format(name="p", lo=5.0, hi=100.0, x0=30.0, k=1))
    rc, _, err = cli(["solve", str(f), "--out", str(tmp_path / "r"), "--quiet"], tmp_path)
    assert rc == 0, err
    res = json.loads((tmp_path / "r" / "result.json").read_text())
    assert 5.0 <= res["design"]["gear_ratio"] <= 100.0
    assert res["design"]["gear_ratio"] > 99.0    # at the bound, as the dense sweep of test_solve says


@pytest.mark.slow
def test_tiny_sample_is_warned_with_its_sampling_error(tmp_path):
    rc, _, err = cli(["evaluate", "--samples", "300"], tmp_path)
    assert rc == 0
    assert "warning: only" in err and "percentile points" in err


def test_interrupted_codegen_keeps_the_earlier_output(tmp_path):
    out = tmp_path / "cg"
    rc, _, err = cli(["codegen", "--tech", "gen2", "--out", str(out)], tmp_path)
    assert rc == 0, err
    before = snapshot(out)
    # an empty cache of its own, so that gen3's libraries must compile (the suite's cache has them,
    # and a warm codegen is done before a signal timed by a sleep); the signal comes while cc1 runs
    p = start(["codegen", "--tech", "gen3", "--out", str(out)], tmp_path, CODESIGN_CACHE=tmp_path / "cache")
    wait_for_handlers(p.pid)
    t = time.monotonic()
    while not _compilers_in(tmp_path, "cc1") and time.monotonic() - t < 120 and p.poll() is None:
        time.sleep(0.02)
    assert _compilers_in(tmp_path, "cc1"), "codegen compiled nothing on an empty cache"
    os.kill(p.pid, signal.SIGTERM)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 143, err
    assert snapshot(out) == before and strays(tmp_path) == []
    assert_no_process_left(p.pid)
    rc, _, err = cli(["codegen", "--tech", "gen3", "--out", str(out)], tmp_path)   # a completed rerun replaces it
    assert rc == 0, err
    assert json.loads((out / "model.json").read_text())["technologies"] == ["gen3"] * 6


# ---- 11. calibrate: signals, --out first, one unit (issue 20, items 2-3) ------------------------
CALIBRATION = """name = "{name}"
[sample]
n_raw = 800
seed = 3
[solver]
multistart = {k}
seed = 1
max_iter = {it}
tol = 1e-12
[calibration.structure_share]
lower = 0.2
upper = 1.0
start = 0.9
[[targets]]
quantity = "M_gm_kg"
technology = "gen2"
ratio = 57
value = {value}
sigma = 0.01
"""


@pytest.fixture(scope="module")
def calibration(tmp_path_factory):
    """Calibration problems (a quick one that converges, a slow one of many starts, one that fails)
    and a complete earlier calibration made once; tests copy it."""
    d = tmp_path_factory.mktemp("calibration")
    files = {}
    for name, k, it, value in (("quick", 1, 50, 0.9), ("slow", 40, 200, 0.9), ("fails", 1, 1, 0.9)):
        files[name] = d / f"{name}.toml"
        files[name].write_text(CALIBRATION.format(name=name, k=k, it=it, value=value))
    rc, _, err = cli(["calibrate", str(files["quick"]), "--out", str(d / "earlier"), "--quiet"], d)
    assert rc == 0, err
    assert sorted(os.listdir(d / "earlier")) == ["parameters.csv", "readings.toml", "result.json", "targets.csv"]
    files["earlier"] = d / "earlier"
    return files


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_stops_a_calibration_and_keeps_the_earlier_one(sig, calibration, tmp_path):
    out = tmp_path / "cal"
    shutil.copytree(calibration["earlier"], out)
    before = snapshot(out)
    p = start(["calibrate", str(calibration["slow"]), "--out", str(out)], tmp_path)
    wait_for_line(p, "evaluation 3:")                     # inside IPOPT's callbacks
    t = time.monotonic()
    os.kill(p.pid, sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == {signal.SIGINT: 130, signal.SIGTERM: 143}[sig], err
    assert time.monotonic() - t < 20
    assert signal.Signals(sig).name in err, err
    assert snapshot(out) == before                        # result.json, readings.toml: the earlier fit's
    assert strays(tmp_path) == []
    assert_no_process_left(p.pid)


def test_calibrate_out_is_checked_before_any_work(calibration, tmp_path):
    f = tmp_path / "afile"
    f.write_text("keep me")
    t = time.monotonic()
    rc, stdout, err = cli(["calibrate", str(calibration["slow"]), "--out", str(f)], tmp_path)
    assert rc == 2 and f.read_text() == "keep me"
    one_line_error(err, "--out", "not a folder")
    assert "calibrating" not in stdout and time.monotonic() - t < 20    # refused before the fit
    d = tmp_path / "mine"
    d.mkdir()
    (d / "notes.txt").write_text("mine")
    rc, _, err = cli(["calibrate", str(calibration["slow"]), "--out", str(d)], tmp_path)
    assert rc == 2 and (d / "notes.txt").read_text() == "mine"
    one_line_error(err, "--out", "notes.txt")


@pytest.mark.slow
def test_failed_calibration_replaces_the_earlier_files_whole(calibration, tmp_path):
    out = tmp_path / "cal"
    shutil.copytree(calibration["earlier"], out)
    rc, _, err = cli(["calibrate", str(calibration["fails"]), "--out", str(out), "--quiet"], tmp_path)
    assert rc == 3, err
    assert sorted(os.listdir(out)) == ["result.json"]     # no readings.toml of another run beside it
    res = json.loads((out / "result.json").read_text())
    assert res["status"] == "failed" and res["name"] == "fails"
    assert strays(tmp_path) == []


@pytest.mark.parametrize("option,value", [("--multistart", "0"), ("--multistart", "-1"), ("--samples", "0"),
                                          ("--seed", "-1")])
def test_calibrate_counts_are_range_checked(option, value, calibration, tmp_path):
    rc, _, err = cli(["calibrate", str(calibration["quick"]), "--out", str(tmp_path / "c"), option, value],
                     tmp_path)
    assert rc == 2
    one_line_error(err, option)
    assert not (tmp_path / "c").exists()


# ---- 12. one validation path for quantities: [task], pareto --values, CLI (issue 20, items 1, 10) -----
TASK = GLOBAL.format(name="task", lo=5.0, hi=200.0, x0=30.0, k=1) + "[task]\n{line}\n"


@pytest.mark.parametrize("quantity,values,words", [
    ("reach_m", "0.5,2000", ["--values", "[0.01, 100]", "2000"]),
    ("reach_m", "0.5,2", ["--values", "fixed reach 0.85"]),          # the UR5e's reach is fixed here
    ("reach_m", "nan,0.5", ["--values", "nan"]),
    ("payload_kg", "1,inf", ["--values", "inf"]),
    ("payload_kg", "1,2,1", ["--values", "distinct", "1 twice"]),
    ("payload_kg", "-1", ["--values", "[0, 10000]"]),
    ("payload_kg", "20000", ["--values", "[0, 10000]"]),
    ("speed_m_s", "0", ["--values", "(0, 100]"]),
])
def test_pareto_values_are_checked_as_the_task_is(quantity, values, words, tmp_path):
    f = tmp_path / "p.toml"
    f.write_text(TASK.format(line="payload_kg = 1.0"))
    t = time.monotonic()
    rc, stdout, err = cli(["pareto", str(f), "--quantity", quantity, "--values", values,
                           "--out", str(tmp_path / "front")], tmp_path)
    assert rc == 2, err
    one_line_error(err, *words)
    assert "poses" not in stdout and time.monotonic() - t < 30       # refused before sampling or solving
    assert not (tmp_path / "front").exists()


@pytest.mark.parametrize("line,words", [
    ("reach_m = 2000.0", ["task.reach_m", "[0.01, 100]"]),
    ("reach_m = 2.0", ["task.reach_m", "fixed reach 0.85"]),
    ("payload_kg = 20000.0", ["task.payload_kg", "[0, 10000]"]),     # the CLI's --payload-kg cap
    ("payload_kg = nan", ["task.payload_kg", "nan"]),
    ("acceleration_m_s2 = inf", ["task.acceleration_m_s2", "inf"]),
    ("speed_m_s = -1.0", ["task.speed_m_s", "(0, 100]"]),
])
def test_task_requirements_share_the_ranges_of_the_command_line(line, words, tmp_path):
    f = tmp_path / "p.toml"
    f.write_text(TASK.format(line=line))
    for cmd in (["solve", str(f), "--out", str(tmp_path / "r")],
                ["pareto", str(f), "--values", "1", "--out", str(tmp_path / "front")]):
        rc, _, err = cli(cmd, tmp_path)
        assert rc == 2, err
        one_line_error(err, str(f), *words)
    rc, _, err = cli(["evaluate", "--payload-kg", "20000"], tmp_path)      # the same cap on the command line
    assert rc == 2
    one_line_error(err, "--payload-kg", "[0, 10000]")


def test_pareto_out_is_checked_before_any_work(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text(TASK.format(line="payload_kg = 1.0"))
    d = tmp_path / "mine"
    d.mkdir()
    (d / "notes.txt").write_text("mine")
    rc, stdout, err = cli(["pareto", str(f), "--values", "1,2", "--out", str(d)], tmp_path)
    assert rc == 2 and (d / "notes.txt").read_text() == "mine" and "poses" not in stdout
    one_line_error(err, "--out", "notes.txt")
    rc, _, err = cli(["pareto", str(f), "--values", "1", "--out", str(f)], tmp_path)
    assert rc == 2
    one_line_error(err, "--out", "not a folder")


# ---- 13. URDF import: tree, XML, masses, inertia tensors (issue 20, items 4, 6, 9) ---------------
FOREARM_INERTIA = 'ixx="0.049443313556" ixy="0.0" ixz="0.0" iyy="0.049443313556" iyz="0.0" izz="0.004095"'
URDF_DAMAGE = {   # name -> (edit of the UR5 URDF text, words of the one-line error)
    "cycle": (lambda t: t.replace('<parent link="base_link"/>\n    <child link="shoulder_link"/>',
                                  '<parent link="wrist_3_link"/>\n    <child link="shoulder_link"/>'),
              ["cycle of joints", "shoulder_pan_joint"]),
    "missing-link": (lambda t: t.replace('<child link="forearm_link"/>', '<child link="no_such_link"/>'),
                     ["joint elbow_joint", "no_such_link"]),
    "duplicated-link": (lambda t: t.replace('<link name="forearm_link">', '<link name="upper_arm_link">'),
                        ["link upper_arm_link", "defined twice"]),
    "truncated": (lambda t: t[:len(t) // 2], ["not well-formed XML", "truncated"]),
    "negative-mass": (lambda t: t.replace('<mass value="2.275"/>', '<mass value="-2.275"/>'),
                      ["link forearm_link", "mass", "-2.275"]),
    "nan-mass": (lambda t: t.replace('<mass value="2.275"/>', '<mass value="nan"/>'),
                 ["link forearm_link", "mass", "nan"]),
    "not-positive-definite": (lambda t: t.replace(FOREARM_INERTIA, FOREARM_INERTIA.replace(
        'izz="0.004095"', 'izz="-0.004095"')), ["link forearm_link", "positive definite"]),
    "triangle-inequality": (lambda t: t.replace(FOREARM_INERTIA, FOREARM_INERTIA.replace(
        'izz="0.004095"', 'izz="0.2"')), ["link forearm_link", "triangle inequality"]),
}


@pytest.fixture(scope="module")
def ur5_urdf(tmp_path_factory):
    """The UR5 URDF of example-robot-data and a placement file made by `codesign urdf-placement`
    (add_actuators: the URDF inertials are the structure, used as given)."""
    try:
        from codesign.records.urdf import locate_distribution_file
        urdf = locate_distribution_file("example-robot-data", "ur_description/urdf/ur5_robot.urdf")
    except Exception:                                  # pragma: no cover - test extra not installed
        pytest.skip("example-robot-data is not installed")
    d = tmp_path_factory.mktemp("urdf")
    rc, text, err = cli(["urdf-placement", str(urdf), "--base-link", "base_link", "--tool-link", "tool0"], d)
    assert rc == 0, err
    placement = d / "ur5.placement.toml"
    placement.write_text(text.replace('structure = "subtract_actuators"', 'structure = "add_actuators"')
                         .replace("reach = 1.0 ", "reach = 0.85 "))
    return urdf, placement


@pytest.mark.slow
@pytest.mark.parametrize("damage", list(URDF_DAMAGE))
def test_damaged_urdf_is_refused_naming_the_element(damage, ur5_urdf, tmp_path):
    urdf, placement = ur5_urdf
    edit, words = URDF_DAMAGE[damage]
    bad = tmp_path / "robot.urdf"
    text = edit(urdf.read_text())
    assert text != urdf.read_text()
    bad.write_text(text)
    commands = [["evaluate", "--arm", str(bad), "--placement", str(placement), "--samples", SAMPLES]]
    if damage in ("cycle", "missing-link", "duplicated-link", "truncated"):
        commands.append(["urdf-placement", str(bad), "--base-link", "base_link", "--tool-link", "tool0"])
    for cmd in commands:
        t = time.monotonic()
        rc, _, err = cli(cmd, tmp_path, timeout=120)        # a cycle used to run without end
        assert rc == 2, (cmd, err)
        assert time.monotonic() - t < 60
        one_line_error(err, str(bad), *words)


@pytest.mark.slow
def test_the_undamaged_urdf_passes_the_same_checks(ur5_urdf, tmp_path):
    urdf, placement = ur5_urdf
    rc, out, err = cli(["evaluate", "--arm", str(urdf), "--placement", str(placement), "--samples", SAMPLES,
                        "--json"], tmp_path)
    assert rc == 0, err
    assert json.loads(out)["M_gm_kg"] > 0


# ---- 14. single-file outputs: fit-actuator --out, urdf-placement --out, a full disk (issue 20, item 9) ---
FIT_FILE = """[actuator]
name = "fitted"
base = "hd"
fit = ["mass.tau_g_r_c"]
[[points]]
ratio = 50
torque = 20
mass = 1.2
[[points]]
ratio = 100
torque = 60
mass = 2.1
"""


def test_fit_actuator_out_is_named_not_its_temporary_file(tmp_path):
    f = tmp_path / "fit.toml"
    f.write_text(FIT_FILE)
    folder = tmp_path / "a_folder"
    folder.mkdir()
    rc, _, err = cli(["fit-actuator", str(f), "--out", str(folder)], tmp_path)
    assert rc == 2
    one_line_error(err, "--out", str(folder), "is a folder")
    assert ".a_folder." not in err and os.listdir(folder) == [] and strays(tmp_path) == []
    rc, _, err = cli(["fit-actuator", str(f), "--out", str(tmp_path / "no" / "such" / "cat.toml")], tmp_path)
    assert rc == 0, err                                  # a missing folder is made, as for solve --out


@pytest.mark.slow
def test_urdf_placement_out_is_checked_first_and_written_whole(ur5_urdf, tmp_path):
    urdf, _ = ur5_urdf
    args = ["urdf-placement", str(urdf), "--base-link", "base_link", "--tool-link", "tool0"]
    rc, _, err = cli(args + ["--out", str(tmp_path)], tmp_path)
    assert rc == 2
    one_line_error(err, "--out", "is a folder")
    out = tmp_path / "p.toml"
    rc, printed, err = cli(args, tmp_path)
    assert rc == 0, err
    rc, _, err = cli(args + ["--out", str(out)], tmp_path)
    assert rc == 0, err
    assert out.read_text() == printed and strays(tmp_path) == []


def test_full_disk_names_the_file_of_a_single_file_output(ur5_urdf, tmp_path):
    urdf, _ = ur5_urdf
    full = tmp_path / "full"
    if not _mount_tmpfs(full, "size=4k"):
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        (full / "filler").write_bytes(b"x" * 4096)      # the disk is now full
        rc, _, err = cli(["urdf-placement", str(urdf), "--base-link", "base_link", "--tool-link", "tool0",
                          "--out", str(full / "p.toml")], tmp_path)
        assert rc == 4, err
        one_line_error(err, str(full / "p.toml"), "No space left on device")
        assert os.listdir(full) == ["filler"]            # no temporary file left
    finally:
        _umount(full)


# ---- 15. a signal during compilation (issue 20, item 7) -------------------------------------------
COMPILER_COMMANDS = ("gcc", "cc", "cc1", "as", "collect2", "ld")


def _compilers_in(folder: Path, command=None, entry="") -> list[int]:
    """Live compiler processes (gcc, cc1, as, ...; or only `command`) whose working directory is inside
    folder (and names `entry`): not the short check that loads a finished library in a child process,
    which runs there too."""
    names = COMPILER_COMMANDS if command is None else (command,)
    return live_processes(lambda d, fields: os.readlink(d / "cwd").startswith(str(folder))
                          and entry in os.readlink(d / "cwd")[len(str(folder)):]
                          and (d / "comm").read_text().strip() in names)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_during_compilation_ends_the_compiler_and_removes_its_files(sig, tmp_path):
    cache, tmpdir = tmp_path / "cache", tmp_path / "tmp"
    tmpdir.mkdir()
    p = start(["evaluate", "--tech", "gen2", "--samples", SAMPLES], tmpdir, CODESIGN_CACHE=cache)
    t = time.monotonic()
    # wait for cc1 on an evaluator library (over a second of work even at -O1), not the pose filter's
    # small library: that one is done within 0.3 s, and a signal timed from it may find the run ending
    while not _compilers_in(cache, "cc1", "cs_eval") and time.monotonic() - t < 120 and p.poll() is None:
        time.sleep(0.02)
    if not _compilers_in(cache, "cc1", "cs_eval"):
        p.kill()
        pytest.skip("no compiler was seen running")
    time.sleep(0.3)                                      # cc1 is compiling
    os.kill(p.pid, sig)                                  # the parent only: the compiler is ended with it
    _, err = p.communicate(timeout=30)
    assert p.returncode == {signal.SIGINT: 130, signal.SIGTERM: 143}[sig], err
    t = time.monotonic()
    while _compilers_in(cache) and time.monotonic() - t < 1.0:
        time.sleep(0.02)
    assert _compilers_in(cache) == []                    # no cc1 outlives codesign
    assert list(tmpdir.iterdir()) == []                  # no temporary .s file left
    assert [e.name for e in cache.glob("*-*") if not (e / "manifest.json").exists()] == []   # no half-built entry
    assert_no_process_left(p.pid)


# ---- 16. input files: size limit, empty, BOM (issue 20, items 5, 9) --------------------------------
@pytest.mark.parametrize("args", [
    ["evaluate", "--catalogue", "{f}", "--samples", SAMPLES],
    ["evaluate", "--arm", "{f}", "--samples", SAMPLES],
    ["evaluate", "--readings-file", "{f}", "--samples", SAMPLES],
    ["solve", "{f}", "--out", "{tmp}/r"],
    ["calibrate", "{f}", "--out", "{tmp}/c"],
    ["fit-actuator", "{f}"],
    ["urdf-placement", "{f}", "--base-link", "a", "--tool-link", "b"],
], ids=lambda a: a[0] + " " + next(x for x in a if x.startswith("--") or x == "{f}"))
@pytest.mark.parametrize("device", ["/dev/zero", "/dev/null"])
def test_endless_and_empty_input_files_are_named(device, args, tmp_path):
    import resource
    limit = 3 << 30                                      # 3 GiB of address space: reading /dev/zero whole fails

    def cap():
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    argv = [a.format(f=device, tmp=tmp_path) for a in args]
    r = subprocess.run([sys.executable, "-m", "codesign.cli", *argv], capture_output=True, text=True,
                       env=_env(tmp_path), preexec_fn=cap, timeout=120)
    assert r.returncode == 2, r.stderr
    one_line_error(r.stderr, device)
    assert "no such file" not in r.stderr and "memory" not in r.stderr and "--samples" not in r.stderr
    if device == "/dev/zero":
        assert "MiB" in r.stderr


@pytest.mark.slow
def test_a_utf8_byte_order_mark_is_accepted(problem, tmp_path):
    f = tmp_path / "bom.toml"
    f.write_bytes(b"\xef\xbb\xbf" + problem["quick"].read_bytes())
    rc, _, err = cli(["solve", str(f), "--out", str(tmp_path / "r"), "--quiet"], tmp_path)
    assert rc == 0, err
    rd = tmp_path / "readings.toml"
    rd.write_bytes(b"\xef\xbb\xbf[readings]\nstructure_share = 0.7\n")
    rc, out, err = cli(["evaluate", "--readings-file", str(rd), "--samples", SAMPLES, "--json"], tmp_path)
    assert rc == 0, err
    assert json.loads(out)["readings"]["structure_share"] == 0.7


# ---- 17. checkpoints and value caches validated on read (issue 20, item 8) -------------------------
@pytest.mark.slow
def test_checkpoints_out_of_range_or_not_strict_json_are_recomputed(tmp_path):
    args, out, table, files = _checkpointed_sweep(tmp_path)
    for f, (key, value) in zip(files, [("M_gm_kg", "NaN"), ("M_gm_kg", "-3.0"), ("n_poses", "0")]):
        d = json.loads(f.read_text())
        d["result"][key] = "@"
        f.write_text(json.dumps(d).replace('"@"', value))  # NaN is not JSON; -3 kg is not a mass
    rc, _, err = cli(args, tmp_path)
    assert rc == 0, err
    for f in files:
        assert str(f) in err and (out / "points" / "corrupt" / f.name).exists()
        assert json.loads(f.read_text())["result"]["M_gm_kg"] > 0
    assert "not strict JSON" in err and "not a mass > 0" in err and "n_poses" in err
    assert (out / "sweep.csv").read_text() == table                  # the same numbers again


@pytest.mark.slow
def test_value_caches_carry_a_content_hash(private_cache, tmp_path):
    src, M_gm = private_cache
    cache = tmp_path / "cache"
    shutil.copytree(src, cache)
    args = ["evaluate", "--tech", "gen2", "--samples", SAMPLES, "--json"]
    rc, out, err = cli(args, tmp_path, CODESIGN_CACHE=cache)
    assert rc == 0 and "warning" not in err, err
    R = json.loads(out)["R_100_HD"]
    [ref] = list((cache / "reference_M_gm").glob("*.json"))
    ref.write_text(json.dumps({"value": 7.0}))                       # valid JSON, a plausible number, wrong
    [smp] = list((cache / "samples").glob("*.npz"))
    import numpy as np
    with np.load(smp) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["q"] = arrays["q"][::-1].copy()                           # a loadable archive with other poses
    np.savez(smp, **arrays)
    shutil.rmtree(cache / "evaluations")                             # so the run reads both entries
    rc, out, err = cli(args, tmp_path, CODESIGN_CACHE=cache)
    assert rc == 0, err
    d = json.loads(out)
    assert d["M_gm_kg"] == M_gm and d["R_100_HD"] == R              # the numbers of a clean cache
    for entry in (ref, smp):
        assert f"cache entry {entry}" in err and "recomputing" in err
        assert (entry.parent / "corrupt" / entry.name).exists()
    assert err.count("warning") == 2                                  # one warning each
    rc, _, err = cli(args, tmp_path, CODESIGN_CACHE=cache)
    assert rc == 0 and "warning" not in err                           # stored again, whole


# ---- 18. sweep --out (issue 20, items 9-10) -----------------------------------------------------------
@pytest.mark.slow
def test_sweep_out_is_named_and_a_folder_of_foreign_files_refused(tmp_path):
    f = tmp_path / "afile"
    f.write_text("keep me")
    args = ["sweep", "--tech", "gen2", "--ratios", "20", "--samples", SAMPLES, "--workers", "1", "--quiet"]
    rc, _, err = cli(args + ["--out", str(f)], tmp_path)
    assert rc == 2 and f.read_text() == "keep me"
    one_line_error(err, "--out", str(f), "not a folder")
    d = tmp_path / "mine"
    d.mkdir()
    (d / "notes.txt").write_text("mine")
    rc, _, err = cli(args + ["--out", str(d)], tmp_path)
    assert rc == 2 and sorted(os.listdir(d)) == ["notes.txt"]
    one_line_error(err, "--out", "notes.txt")
    rc, _, err = cli(args + ["--out", str(f / "sub")], tmp_path)
    assert rc == 2
    one_line_error(err, "--out")


# ---- 19. catalogue plausibility (issue 20, item 10) --------------------------------------------------
def test_implausible_catalogue_values_are_warned_with_the_range(tmp_path):
    from test_catalogue import PLANETARY        # the worked example of docs/data-files.md
    cat = tmp_path / "cat.toml"
    args = ["actuator", "planetary", "--ratio", "50", "--torque", "100", "--json", "--catalogue", str(cat)]
    assert "tau_f_c = 365.0\n" in PLANETARY
    cat.write_text(PLANETARY)
    rc, out, err = cli(args, tmp_path)
    assert rc == 0 and "warning" not in err, err
    sane = json.loads(out)["mass_kg"]
    cat.write_text(PLANETARY.replace("tau_f_c = 365.0\n", "tau_f_c = 1e-38\n"))   # a frame of 1e40 kg
    rc, out, err = cli(args, tmp_path)
    assert rc == 0, err                                               # a warning, not an error
    assert json.loads(out)["mass_kg"] > 1e30 * sane                   # the value is used as given
    [line] = [ln for ln in err.splitlines() if "warning" in ln]
    assert str(cat) in line and "technologies.planetary.mass.tau_f_c = 1e-38" in line
    assert "0.01 to 10000 N m/kg" in line


# ---- 20. docs/reliability.md covers every command ------------------------------------------------
def test_reliability_table_lists_every_command():
    """Generated from the argparse parser: a command added to the CLI without a row in the
    table "Every command" of docs/reliability.md fails here (and a row of a removed one)."""
    import argparse
    import re
    from codesign.cli import build_parser
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    text = (Path(__file__).resolve().parents[1] / "docs" / "reliability.md").read_text()
    section = text.split("## Every command", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| `([a-z-]+)` \|", section, flags=re.M)
    assert len(rows) == len(set(rows)), rows
    assert sorted(rows) == sorted(sub.choices), (sorted(set(sub.choices) - set(rows)), sorted(set(rows) - set(sub.choices)))


# ---- 21. pareto: a signal keeps the earlier front (issue 20, deliverable 2) -------------------------
def _tree(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _front_problems(tmp_path):
    """Task problems of one start (quick) and of 40 starts (slow)."""
    quick, slow = tmp_path / "quick.toml", tmp_path / "slow.toml"
    quick.write_text(GLOBAL.format(name="front", lo=5.0, hi=200.0, x0=30.0, k=1) + "[task]\npayload_kg = 1.0\n")
    slow.write_text(GLOBAL.format(name="front", lo=5.0, hi=200.0, x0=30.0, k=40) + "[task]\npayload_kg = 1.0\n")
    return quick, slow


@pytest.mark.slow
def test_signal_stops_a_pareto_front_and_keeps_the_earlier_one(tmp_path):
    quick, slow = _front_problems(tmp_path)
    out = tmp_path / "front"
    rc, _, err = cli(["pareto", str(quick), "--values", "1", "--out", str(out), "--quiet"], tmp_path)
    assert rc == 0, err
    before = _tree(out)
    assert "point_00/result.json" in before and "pareto.csv" in before
    p = start(["pareto", str(slow), "--values", "1,2", "--out", str(out)], tmp_path)
    wait_for_line(p, "start 2/")                          # point 0 is being solved again (another problem)
    os.kill(p.pid, signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 143, err
    assert _tree(out) == before                           # the earlier point and front files as they were
    assert strays(out) == [] and strays(tmp_path) == []
    assert_no_process_left(p.pid)


@pytest.mark.slow
def test_a_shorter_front_leaves_no_point_of_the_earlier_one(tmp_path):
    quick, _ = _front_problems(tmp_path)
    out = tmp_path / "front"
    rc, _, err = cli(["pareto", str(quick), "--values", "1,2", "--out", str(out), "--quiet"], tmp_path)
    assert rc == 0, err
    assert (out / "point_01" / "result.json").exists()
    rc, _, err = cli(["pareto", str(quick), "--values", "3", "--out", str(out), "--quiet"], tmp_path)
    assert rc == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["pareto.csv", "pareto.json", "pareto.png", "point_00"]
    assert [pt["payload_kg"] for pt in json.loads((out / "pareto.json").read_text())["points"]] == [3.0]
