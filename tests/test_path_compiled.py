"""The path's per-point functions from C (codesign.path.pointwise.PathProgram, compiled at
codegen.build.PATH_FLAGS) against the same expressions in CasADi's SX virtual machine: values,
Jacobian, weighted Hessian, and the derivative CasADi's AD takes through the differentiable
library; and the fallback to the virtual machine without a compiler."""
import casadi as ca
import numpy as np
import pytest

from codesign.codegen import build as codegen
from codesign.model.arm_model import ArmModel
from codesign.path import pointwise
from codesign.path.geometry import segment_grids
from codesign.path.pointwise import PathProgram
from codesign.path.spec import load_path_file

CYCLE = "problems/ur5e_cycle_gen2.toml"


@pytest.fixture(scope="module")
def programs():
    """(model, compiled program, SX program) on the shipped cycle's path at 6 intervals per segment."""
    model = ArmModel(technologies="gen2")
    spec = load_path_file(CYCLE, model.n, model.catalogue)
    grids = segment_grids(spec, model, model.design(), 6)
    regions = [model.catalogue.region(s.region) for s in spec.segments]
    return (model, PathProgram(model, spec.payload, grids, regions, compiled=True),
            PathProgram(model, spec.payload, grids, regions, compiled=False))


def _program(model, like, compiled):
    """A program on `like`'s grid with a 1 kg point payload and every segment in the chest region."""
    return PathProgram(model, (1.0, np.zeros((3, 3)), np.zeros(3)), like.grids,
                       [model.catalogue.region("chest")] * len(like.grids), compiled=compiled)


def _args(prog, p):
    return [prog.Q, prog.dQ, prog.ddQ, prog.R, np.tile(np.asarray(p, dtype=float)[:, None], (1, prog.K))]


def test_compiled_functions_are_externals_and_the_sx_ones_are_not(programs):
    _, fast, slow = programs
    for name in pointwise.POINT_FUNCTIONS:
        assert fast.point_function(name).class_name() == "External"
        assert slow.point_function(name).class_name() == "SXFunction"


@pytest.mark.parametrize("ratio", [10.0, 57.0, 180.0])
def test_values_jacobian_and_hessian_equal_the_virtual_machine(programs, ratio):
    model, fast, slow = programs
    p = model.design(ratio=ratio, torques=[120.0, 200.0, 90.0, 20.0, 15.0, 12.0])
    mu = np.random.default_rng(int(ratio)).normal(size=(fast.n_rows, fast.K))
    for name in pointwise.POINT_FUNCTIONS:
        extra = [mu] if name == "path_point_hess" else []
        a = fast.mapped(name)(*_args(fast, p), *extra)
        b = slow.mapped(name)(*_args(slow, p), *extra)
        for x, y in zip(a if isinstance(a, tuple) else [a], b if isinstance(b, tuple) else [b]):
            x, y = np.array(x), np.array(y)
            assert x.shape == y.shape and np.all(np.isfinite(x))
            # the same expressions in the same order (a cut body too, codegen.split): the same bits
            assert np.array_equal(x, y), name
    # the program's own numeric entry points agree too
    np.testing.assert_allclose(fast.values(p)[0], slow.values(p)[0], rtol=1e-13, atol=1e-12)
    for x, y in zip(fast.jacobians(p), slow.jacobians(p)):
        np.testing.assert_allclose(x, y, rtol=1e-13, atol=1e-12)


def test_the_hessian_is_the_derivative_of_the_weighted_jacobian(programs):
    """path_point_hess against central differences of mu^T dy/dp (path_point_jac), so the
    compiled Hessian is checked against something other than its own expression."""
    model, fast, _ = programs
    p = model.design(ratio=40.0)
    rng = np.random.default_rng(3)
    mu = rng.normal(size=(fast.n_rows, fast.K))
    H = np.array(fast.mapped("path_point_hess")(*_args(fast, p), mu))            # (n_p, n_p K)
    n_p = p.size
    H = H.reshape(n_p, fast.K, n_p).sum(axis=1)

    def weighted_gradient(pp):
        _, J = fast.mapped("path_point_jac")(*_args(fast, pp))
        J = np.array(J).reshape(fast.n_rows, fast.K, n_p)                      # dy/dp per point
        return np.einsum("rk,rkp->p", mu, J)
    for j in range(n_p):
        h = 1e-6 * max(1.0, abs(p[j]))
        e = np.zeros(n_p)
        e[j] = h
        col = (weighted_gradient(p + e) - weighted_gradient(p - e)) / (2 * h)
        np.testing.assert_allclose(H[:, j], col, rtol=1e-5, atol=1e-6 * max(1.0, np.abs(H).max()))


def test_casadi_differentiates_through_the_differentiable_library(programs):
    """The lifting rows of the one-NLP cycle co-design are MX expressions of p through the compiled
    map: CasADi's gradient there equals the SX function's."""
    model, fast, slow = programs
    p = ca.MX.sym("p", model.n_design)
    w = np.random.default_rng(1).normal(size=(fast.n_rows, fast.K))
    grads = []
    for prog in (fast, slow):
        y = prog.mapped("path_point", differentiable=True)(prog.Q, prog.dQ, prog.ddQ, prog.R, ca.repmat(p, 1, prog.K))
        grads.append(np.array(ca.Function("g", [p], [ca.gradient(ca.sum1(ca.sum2(y * w)), p)])(model.design(ratio=60.0))))
    np.testing.assert_allclose(grads[0], grads[1], rtol=1e-12, atol=1e-12 * np.abs(grads[1]).max())


def test_without_a_compiler_the_virtual_machine_runs_with_one_warning(programs, monkeypatch, capsys):
    model, _, slow = programs

    def no_compiler(*a, **k):
        raise codegen.CompilerError("no C compiler found (set CC)")
    monkeypatch.setattr(codegen, "find_compiler", no_compiler)
    monkeypatch.setattr(pointwise, "_UNCOMPILED_WARNED", [])
    monkeypatch.setattr(pointwise, "_LOADED", {})
    auto = _program(model, slow, compiled=None)
    assert auto.point_function("path_point").class_name() == "SXFunction"
    assert auto.point_function("path_point_jac").class_name() == "SXFunction"
    err = capsys.readouterr().err
    assert err.count("run uncompiled") == 1 and "no C compiler" in err
    required = _program(model, slow, compiled=True)
    with pytest.raises(codegen.CompilerError, match="no C compiler"):
        required.point_function("path_point")


def test_a_damaged_library_is_built_again(programs, monkeypatch, tmp_path):
    """A library truncated in the cache (a full disk, a crash) is found bad on the next load and
    rebuilt; the values are the virtual machine's."""
    model, _, slow = programs
    monkeypatch.setenv("CODESIGN_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(pointwise, "_LOADED", {})
    p = model.design(ratio=30.0)
    prog = _program(model, slow, compiled=True)
    ref = _program(model, slow, compiled=False).values(p)[0]
    np.testing.assert_allclose(prog.values(p)[0], ref, rtol=1e-13)
    libs = list((tmp_path / "cache").rglob("libpath_point.so"))
    assert len(libs) == 1
    damaged = libs[0].with_name("damaged")
    damaged.write_bytes(libs[0].read_bytes()[:1000])
    damaged.replace(libs[0])          # a new file: the loaded library's pages stay as they were
    monkeypatch.setattr(pointwise, "_LOADED", {})                 # a new process
    again = _program(model, slow, compiled=True)
    np.testing.assert_allclose(again.values(p)[0], ref, rtol=1e-13)
    rebuilt = list((tmp_path / "cache").rglob("libpath_point.so"))
    assert len(rebuilt) == 1 and rebuilt[0].stat().st_size > 1000
