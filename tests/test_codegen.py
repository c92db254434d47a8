"""Generated C against the in-process evaluation, from Python (casadi.external) and from C."""
import ctypes
import json
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from codesign.codegen import build as codegen
from codesign.codegen import compiler
from codesign.cli import main
from codesign.records.catalogue import default_catalogue

region = default_catalogue().region
from codesign.codegen.export import export
from codesign.model import ArmModel
from codesign.metric.smoothing import median_with_gradient

pytestmark = [pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc"),
              pytest.mark.xdist_group("codegen")]       # one compile per module: one worker runs it


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("cg")
    model = ArmModel(technologies="gen3", wrist_delocalised=True)
    lib = export(model, region("chest"), out)
    return model, lib, out


def test_external_pose_safety_matches_in_process(exported, small_sample):
    model, lib, _ = exported
    ext = ca.external("pose_safety", str(lib))
    reg = region("chest")
    from codesign.model.safety import safe_speed
    rng = np.random.default_rng(2)
    for q in small_sample.q[:20]:
        p = model.design(ratios=rng.uniform(5, 200, 6), reach_scale=rng.uniform(0.7, 1.3), wrist_position=rng.uniform())
        m_ext, v_ext = (float(x) for x in ext(q, p))
        m_in = float(model.f_m_max(q, p))
        assert m_ext == pytest.approx(m_in, rel=1e-12)
        assert v_ext == pytest.approx(float(safe_speed(m_in, reg, model.readings)), rel=1e-12)


def test_generated_sample_metric_matches_in_process(exported, small_sample):
    model, lib, _ = exported
    so = ctypes.CDLL(str(lib))
    so.codesign_metric.restype = ctypes.c_longlong
    D = ctypes.POINTER(ctypes.c_double)
    q = np.ascontiguousarray(small_sample.q[:400])
    p = model.design(ratios=[30, 60, 90, 120, 150, 20], reach_scale=1.1, wrist_position=0.7)
    med, mean = ctypes.c_double(), ctypes.c_double()
    gmed, gmean = np.zeros(model.n_design), np.zeros(model.n_design)
    n = so.codesign_metric(q.ctypes.data_as(D), ctypes.c_longlong(q.shape[0]), p.ctypes.data_as(D),
                           ctypes.byref(med), gmed.ctypes.data_as(D), ctypes.byref(mean), gmean.ctypes.data_as(D))
    assert n == q.shape[0]
    m = np.array([float(model.f_m_max(qi, p)) for qi in q])
    assert med.value == pytest.approx(np.median(m), rel=1e-12)
    assert mean.value == pytest.approx(m.mean(), rel=1e-12)
    # gradients against the direct model's own AD, through the median pose(s)
    g = ca.Function("g", [model.q, model.p], [ca.gradient(model.m_max, model.p)])
    _, w = median_with_gradient(m)
    gref = sum(w[i] * np.array(g(q[i], p)).ravel() for i in np.flatnonzero(w))
    np.testing.assert_allclose(gmed, gref, rtol=1e-10, atol=1e-14)
    gmean_ref = sum(np.array(g(qi, p)).ravel() for qi in q) / q.shape[0]
    np.testing.assert_allclose(gmean, gmean_ref, rtol=1e-10, atol=1e-14)


@pytest.mark.slow
@pytest.mark.subprocess
def test_c_program_calls_generated_function(exported, tmp_path):
    model, lib, out = exported
    q = [0.0, 0.4, -1.1, 0.8, 1.3, 0.0]
    p = model.design(ratio=80, wrist_position=0.5)
    prog = tmp_path / "main.c"
    prog.write_text(f"""
#include <stdio.h>
#include "codesign_model.h"
int main(void) {{
  double q[6] = {{{', '.join(repr(x) for x in q)}}};
  double p[{model.n_design}] = {{{', '.join(repr(float(x)) for x in p)}}};
  double m, v; const double* arg[2] = {{q, p}}; double* res[2] = {{&m, &v}};
  casadi_int sz_arg, sz_res, sz_iw, sz_w; pose_safety_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  casadi_int iw[sz_iw + 1]; double w[sz_w + 1];
  if (pose_safety(arg, res, iw, w, 0)) return 1;
  printf("%.17g %.17g\\n", m, v);
  return 0;
}}
""")
    exe = tmp_path / "main"
    subprocess.run(["gcc", "-O2", str(prog), str(out / "codesign_model.c"), f"-I{out}", "-lm", "-o", str(exe)],
                   check=True)
    m, v = (float(x) for x in subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split())
    assert m == pytest.approx(float(model.f_m_max(q, p)), rel=1e-12)
    from codesign.model.safety import safe_speed
    assert v == pytest.approx(float(safe_speed(m, region("chest"), model.readings)), rel=1e-12)


def test_cache_key_changes_with_model_and_flags(tmp_path, monkeypatch):
    monkeypatch.setenv("CODESIGN_CACHE", str(tmp_path / "cache"))
    x = ca.SX.sym("x")
    f1 = ca.Function("f", [x], [ca.sin(x)])
    f2 = ca.Function("f", [x], [ca.cos(x)])
    lib1, e1 = codegen.build_library([f1], "k")
    lib1b, e1b = codegen.build_library([f1], "k")
    lib2, e2 = codegen.build_library([f2], "k")
    lib3, e3 = codegen.build_library([f1], "k", flags=("-O1", "-fPIC", "-shared"))
    assert e1 == e1b and len({e1, e2, e3}) == 3
    assert float(ca.external("f", str(lib2))(0.3)) == pytest.approx(np.cos(0.3), rel=1e-15)
    assert json.loads((e3 / "manifest.json").read_text())["flags"] == ["-O1", "-fPIC", "-shared"]


def test_missing_compiler_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-xyz")
    with pytest.raises(codegen.CompilerError, match="no-such-compiler-xyz"):
        codegen.find_compiler()


def test_cli_codegen_writes_files(tmp_path, capsys):
    assert main(["codegen", "--tech", "gen2", "--ratio", "57", "--out", str(tmp_path / "o")]) == 0
    info = json.loads((tmp_path / "o" / "model.json").read_text())
    assert info["design"][:6] == [57.0] * 6
    for f in ("codesign_model.c", "codesign_model.h", "libcodesign_model.so"):
        assert (tmp_path / "o" / f).exists()


@pytest.mark.slow
def test_exported_path_functions_equal_the_in_process_ones(tmp_path):
    """`export(..., path_payload=...)` (`codesign codegen --path FILE`) writes the per-point path
    functions as their own library; loaded from the output folder they give the in-process values."""
    from codesign.path.pointwise import PathFunctions
    from codesign.path.spec import load_path_file
    model = ArmModel(technologies="gen2")
    payload = load_path_file("problems/ur5e_cycle_gen2.toml", model.n, model.catalogue).payload
    quick = ("-O0", "-fPIC", "-shared")               # the same C; -O0 keeps the test's compile short
    export(model, region("chest"), tmp_path, flags=quick, path_payload=payload)
    info = json.loads((tmp_path / "model.json").read_text())
    assert info["path_library"]["functions"] == ["path_point", "path_point_jac", "path_design", "path_design_jac"]
    lib = str(tmp_path / info["path_library"]["library"])
    ref = PathFunctions(model, payload)
    rng = np.random.default_rng(5)
    p = model.design(ratio=40.0)
    for _ in range(3):
        q, dq, ddq = rng.uniform(-2, 2, 6), rng.uniform(-1, 1, 6), rng.uniform(-3, 3, 6)
        reg = [150e3, 40.0, 140.0]                     # k N/m, m_H kg, F N (a chest-like region)
        for name, f in (("path_point", ref.f_point), ("path_point_jac", ref.f_point_jac)):
            ext = ca.external(name, lib)
            for a, b in zip(ext.call([q, dq, ddq, reg, p]), f.call([q, dq, ddq, reg, p])):
                np.testing.assert_allclose(np.array(a), np.array(b), rtol=1e-10, atol=1e-12)
    for name, f in (("path_design", ref.f_design), ("path_design_jac", ref.f_design_jac)):
        for a, b in zip(ca.external(name, lib).call([p]), f.call([p])):
            np.testing.assert_allclose(np.array(a), np.array(b), rtol=1e-12, atol=0)


def test_cli_codegen_path_file_is_checked_before_anything_is_written(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[problem]\nname = 'x'\n")
    assert main(["codegen", "--tech", "gen2", "--path", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "path" in err and not (tmp_path / "o").exists()


def test_compiler_flags_come_from_codesign_cflags_and_must_build_a_shared_library(monkeypatch):
    monkeypatch.delenv("CODESIGN_CFLAGS", raising=False)
    assert compiler._default_flags() == ("-O1", "-fPIC", "-shared", "-fopenmp", "-fno-math-errno")
    monkeypatch.setenv("CODESIGN_CFLAGS", " -O3  -fPIC -shared ")
    assert compiler._default_flags() == ("-O3", "-fPIC", "-shared")
    monkeypatch.setenv("CODESIGN_CFLAGS", "-O2")
    with pytest.raises(codegen.CompilerError, match="CODESIGN_CFLAGS.*-fPIC and -shared"):
        compiler._default_flags()
