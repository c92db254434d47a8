"""codesign.codegen.split: CasADi's generated C with its long bodies cut into chunk functions.

Baseline: CasADi's SX virtual machine on the same expressions (the unsplit library too), bit for
bit, on functions whose values cross many cuts (a long chain that keeps reading early values, the
work variables that CasADi reuses overwritten between a write and a later read), with an output
left unrequested; and the shapes it must leave alone.
"""
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from codesign.codegen import build as codegen
from codesign.codegen.split import split_source, split_units


def _long_function(n_ops=3000):
    """An SX function of a straight line of n_ops operations, two outputs: each step reads the
    last value, one from far back and one from half way back, so values live across many chunks."""
    x = ca.SX.sym("x", 5)
    v = [x[i] for i in range(5)]
    for k in range(n_ops // 4):
        v.append(ca.sin(v[-1]) * v[k // 3] + v[-2] / (1.0 + v[len(v) // 2] ** 2))
    return ca.Function("long_f", [x], [ca.vertcat(*v[-7:]), v[-50] * v[11] - ca.cos(v[-3])])


def test_the_cut_source_is_chunk_functions_of_the_same_statements():
    f = _long_function()
    src, _ = codegen.generate_source([f], "long_f")
    cut = split_source(src, size=50, above=100)
    assert cut != src and cut.count("_part") > 20 and "CODESIGN_NOINLINE" in cut
    # every statement of the body is still there, once, in the same order
    body = [ln for ln in src.splitlines() if ln.startswith("  a") and "=" in ln and "=s[" not in ln]
    moved = [ln for ln in cut.splitlines() if ln.startswith("  a") and "=" in ln and "=s[" not in ln]
    assert moved == body


@pytest.mark.slow                  # two compiles of a few seconds
@pytest.mark.parametrize("size", [7, 50])
def test_the_cut_library_computes_the_virtual_machines_numbers_bit_for_bit(size, tmp_path, monkeypatch):
    monkeypatch.setattr("codesign.codegen.build.split_units",
                        lambda src, units: split_units(src, units, size=size, above=100))
    f = _long_function(1200 if size == 7 else 3000)
    lib, entry = codegen.build_library([f], f"long_f_{size}", flags=codegen.PATH_FLAGS, split=True)
    # two translation units, compiled side by side and linked; no object file kept
    assert "_part" in (entry / f"long_f_{size}_unit1.c").read_text() and not list(entry.glob("*.o"))
    ext = ca.external("long_f", str(lib))
    rng = np.random.default_rng(size)
    for _ in range(5):
        x = rng.uniform(-2, 2, 5)
        for a, b in zip(ext(x), f(x)):
            assert np.array_equal(np.array(a), np.array(b))
    # an output nobody asks for (a NULL res pointer in the C) leaves the other one intact
    xs = ca.MX.sym("x", 5)
    only_second = ca.Function("g", [xs], [ext(xs)[1]])
    x = rng.uniform(-2, 2, 5)
    assert np.array_equal(np.array(only_second(x)), np.array(f(x)[1]))


def test_short_bodies_and_other_shapes_are_left_as_they_are():
    f = _long_function(400)
    src, _ = codegen.generate_source([f], "short_f")
    assert split_source(src, size=50, above=10**6) == src          # below the threshold
    # a statement of another form (another CasADi's codegen) anywhere in the body: not cut
    lines = src.splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("  a") and "=" in ln)
    lines.insert(k + 3, "  casadi_copy(w, 3, w+3);")
    odd = "\n".join(lines)
    assert split_source(odd, size=50, above=100) == odd


@pytest.mark.slow                  # the path's symbolic functions and their C: seconds
def test_the_paths_long_libraries_are_cut(tmp_path):
    """The cycle's per-point Jacobian and Hessian are compiled cut (their -Og compile in seconds);
    their numbers are checked against the virtual machine in test_path_compiled.py."""
    from codesign.model.arm_model import ArmModel
    from codesign.path.pointwise import PathFunctions
    funcs = PathFunctions(ArmModel(technologies="gen2"), (0.0, np.zeros((3, 3)), np.zeros(3)))
    for name in ("path_point_jac", "path_point_hess"):
        src, _ = codegen.generate_source([funcs.point_function(name)], name)
        assert split_source(src) != src, name
        assert len(split_units(src, codegen.COMPILE_UNITS)) == 1 + codegen.COMPILE_UNITS, name   # side by side
    src, _ = codegen.generate_source([funcs.point_function("path_point")], "path_point")
    assert split_source(src) == src          # short enough for gcc whole (faster uncut)


def test_the_units_share_the_chunks_out_and_declare_what_they_call():
    f = _long_function()
    src, _ = codegen.generate_source([f], "long_f")
    main, *parts = split_units(src, 2, size=50, above=100)
    assert len(parts) == 2
    defined = [ln.split("void ")[1].split("(")[0] for p in parts for ln in p.splitlines()
               if ln.startswith("CODESIGN_NOINLINE void")]
    declared = [ln.split("void ")[1].split("(")[0] for ln in main.splitlines()
                if ln.startswith("CODESIGN_NOINLINE void") and ln.endswith(";")]
    assert defined == declared and len(defined) > 20           # every chunk defined once, declared in the main unit
    assert "_part" not in "".join(ln for ln in main.splitlines() if ln.startswith("static CODESIGN"))
    for p in parts:                                           # a unit calls the file's helpers by declaration
        assert "casadi_real casadi_sq(casadi_real x);" in p and "#define casadi_sq" in p
    assert split_units(src, 2, size=50, above=10**6) == [src]   # nothing cut: one unit
    # a chunk calling a function the head does not declare (a static helper): one unit, cut
    static = src.replace("casadi_real casadi_sq(casadi_real x) {", "static casadi_real casadi_sq(casadi_real x) {")
    assert static != src and split_units(static, 2, size=50, above=100) == [split_source(static, 50, 100)]


@pytest.mark.subprocess
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_side_by_side_compiles_ends_every_compiler(sig, tmp_path):
    """run_compilers under the CLI's signal handling (codesign.infra.interrupt): the signal ends
    every command's process group, not only the one being waited for."""
    child = textwrap.dedent(f"""
        import sys
        from pathlib import Path
        from codesign.codegen.build import run_compilers
        from codesign.infra import interrupt
        interrupt.handle_signals()
        print("ready", flush=True)
        try:
            run_compilers([["sh", "-c", "sleep 60 & wait"], ["sh", "-c", "sleep 61 & wait"]], Path({str(tmp_path)!r}))
        except interrupt.Interrupted as exc:
            sys.exit(exc.exit_code)
    """)
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    p = subprocess.Popen([sys.executable, "-c", child], stdout=subprocess.PIPE, text=True, env=env)
    assert p.stdout.readline().strip() == "ready"

    def sleepers():
        out = []
        for d in Path("/proc").iterdir():
            try:
                if d.name.isdigit() and os.readlink(d / "cwd") == str(tmp_path) and \
                        (d / "comm").read_text().strip() == "sleep" and "Z" not in (d / "stat").read_text().split()[2]:
                    out.append(int(d.name))
            except OSError:
                continue
        return out
    t = time.monotonic()
    while len(sleepers()) < 2 and time.monotonic() - t < 30:
        time.sleep(0.02)
    assert len(sleepers()) == 2                               # both commands run at once
    os.kill(p.pid, sig)
    assert p.wait(timeout=30) == {signal.SIGINT: 130, signal.SIGTERM: 143}[sig]
    t = time.monotonic()
    while sleepers() and time.monotonic() - t < 5:
        time.sleep(0.05)
    left = sleepers()
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert left == []                                         # the grandchildren too: whole groups ended
