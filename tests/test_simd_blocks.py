"""The block drivers (codesign.codegen.simd: several poses a call, each work variable a row of
lanes) against independent evaluations: the CasADi-generated per-pose functions of the same
library called pose by pose, and CasADi's own virtual machine. The values must be the same bit
for bit (no FMA contraction, no vector math library), at every op the blocks write, including
NaN, infinities and signed zeros, and in a last block of fewer poses than lanes."""
from __future__ import annotations

import ctypes

import casadi as ca
import numpy as np
import pytest

from codesign.codegen import build, drivers, simd
from codesign.metric.evaluator import WorkspaceEvaluator
from codesign.model import ArmModel
from codesign.records.catalogue import default_catalogue

_D = ctypes.POINTER(ctypes.c_double)
_L = ctypes.POINTER(ctypes.c_longlong)


def _scalar_call(lib, name, inputs):
    """The generated function `name` of lib at one point (inputs: 1-D float arrays), as CasADi's
    per-pose C calls it (its own work sizes)."""
    sz = [ctypes.c_longlong() for _ in range(4)]
    getattr(lib, f"{name}_work")(*[ctypes.byref(s) for s in sz])
    n_out = getattr(lib, f"{name}_sparsity_out")
    n_out.restype = _L
    out = np.zeros(int(n_out(0)[0]))
    arrs = [np.ascontiguousarray(a, dtype=float) for a in inputs]
    arg = (_D * max(len(arrs), int(sz[0].value) + 1))(*[a.ctypes.data_as(_D) for a in arrs])
    res = (_D * (int(sz[1].value) + 1))(out.ctypes.data_as(_D))
    iw = (ctypes.c_longlong * (int(sz[2].value) + 1))()
    w = (ctypes.c_double * (int(sz[3].value) + 1))()
    assert getattr(lib, name)(arg, res, iw, w, 0) == 0
    return out


@pytest.fixture(scope="module")
def region_evaluator(small_sample):
    model = ArmModel(technologies="gen2")
    return model, WorkspaceEvaluator(model, small_sample, default_catalogue().region("chest"))


def test_the_evaluators_programs_are_the_generated_functions_bit_for_bit(region_evaluator):
    model, ev = region_evaluator
    lib = ctypes.CDLL(str(ev.lib_path))
    n = ev.n
    assert n % simd.LANES != 0 or n > simd.LANES            # a block of every pose ...
    rows = list(range(7)) + list(range(n - 2 * simd.LANES - 3, n))   # ... and the last, partial one
    p = model.design(ratio=57.0)
    for prog in ev.programs:
        c, _ = ev.coefficients(p, speed=(prog == "speed"))
        O = ev._run_uncached(prog, c)
        Y = ev.Y
        want = np.array([_scalar_call(lib, f"p_{prog}", [Y[i, :lib_in(lib, f"p_{prog}")], c]) for i in rows])
        np.testing.assert_array_equal(O[rows], want, err_msg=prog)
        # the gradient pass: a selection of poses (idx) with weights, against the per-pose
        # vector-Jacobian products summed (the threads' partial sums: equal to rounding)
        W = np.zeros_like(O)
        W[rows] = np.random.default_rng(3).normal(size=(len(rows), O.shape[1]))
        g = ev._wsum(prog, c, np.eye(c.size), W)
        ref = sum(_scalar_call(lib, f"p_{prog}_vjp", [Y[i, :lib_in(lib, f"p_{prog}_vjp")], c, W[i]]) for i in rows)
        np.testing.assert_allclose(g, ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref)), err_msg=prog)
    r = ev.report(p)                            # the report program: a block driver of its own
    c, _ = ev.coefficients(p, speed=True)
    assert np.array_equal(r["m_max"][rows], ev._run_uncached("mass", ev.coefficients(p)[0])[rows, 0])


def lib_in(lib, name) -> int:
    f = getattr(lib, f"{name}_sparsity_in")
    f.restype = _L
    return int(f(0)[0])


def _every_op():
    """f(y[6], c[2]) -> 45 values using every instruction simd writes, and infinite, NaN and extreme constants."""
    y, c = ca.SX.sym("y", 6), ca.SX.sym("c", 2)
    a, b, d = y[0] * c[0], y[1] + c[1], y[2]
    e = ca.fabs(y[3]) + 0.5
    outs = [a + b, a - b, a * b, a / b, a < b, a <= b, a == b, a != b, ca.logic_and(a, b), ca.logic_or(a, d),
            ca.if_else(a, b, 0), ca.fmax(a, d), ca.fmin(a, d), ca.fmax(d, a), ca.fmin(d, a), ca.copysign(a, d),
            -a, a ** 2, 2 * a, 1 / a, ca.sqrt(e), ca.fabs(a), ca.logic_not(a), ca.sign(d),
            ca.exp(a), ca.log(e), ca.sin(a), ca.cos(a), ca.tan(a), ca.asin(ca.fmin(e, 1) - 0.5), ca.acos(y[4]),
            ca.atan(a), ca.floor(a), ca.ceil(a), ca.tanh(a), ca.power(e, 1.7), ca.power(e, b), ca.atan2(a, d),
            ca.fmod(a, e), ca.erf(a),
            ca.if_else(a > 0, ca.inf, a), ca.if_else(a > 0, -ca.inf, b), ca.fmin(a, ca.inf) + float("nan") * (d > 1e300),
            1e-300 * a, -2.5e300 * b]
    return ca.Function("f_ops", [y, c], [ca.densify(ca.vertcat(*outs))], ["y", "c"], ["o"])


def test_every_op_of_the_blocks_is_casadis_own_value(tmp_path, monkeypatch):
    monkeypatch.setenv("CODESIGN_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("CODESIGN_BLOCKS", raising=False)      # the blocks on, whatever the caller's environment
    f = _every_op()
    driver = drivers.driver("cs_ops", batches=("f_ops",), blocks={"f_ops": f})
    assert "cs_f_ops_blk" in driver                     # the block driver, not the scalar one
    lib_path, _ = build.build_library([f], "cs_ops", driver)
    batch = ctypes.CDLL(str(lib_path)).cs_f_ops_batch
    batch.restype = ctypes.c_longlong
    rng = np.random.default_rng(0)
    Y = rng.uniform(-2, 2, size=(2 * simd.LANES + 3, 7))    # stride 7 > the 6 entries read; a partial block
    Y[0, :3] = [np.nan, 1.0, 2.0]
    Y[1, :3] = [0.0, -0.0, -0.0]
    Y[2, :3] = [np.inf, -np.inf, np.nan]
    Y[3, :3] = [1.0, 0.0, np.nan]
    Y[:, 4] = rng.uniform(-1, 1, size=Y.shape[0])
    c = np.array([1.5, -0.25])
    O = np.empty((Y.shape[0], f.nnz_out(0)))
    assert batch(Y.ctypes.data_as(_D), ctypes.c_longlong(7), ctypes.c_longlong(Y.shape[0]), c.ctypes.data_as(_D),
                 O.ctypes.data_as(_D)) == Y.shape[0]
    want = np.array([np.array(f(Y[i, :6], c)).ravel() for i in range(Y.shape[0])])
    # equal bit for bit, NaN where CasADi has NaN; signed zeros too
    np.testing.assert_array_equal(O, want)
    assert np.array_equal(np.signbit(O), np.signbit(want))


def test_the_work_rows_hold_every_slot_the_block_function_addresses():
    """block_source's work rows (the buffer each thread allocates) cover every w[slot] its C reads
    or writes, in the vector and the C library stretches alike (a chain of library calls whose
    middle value no later stretch reads included)."""
    import re
    y, c = ca.SX.sym("y", 3), ca.SX.sym("c", 1)
    chain = ca.Function("chain", [y, c], [ca.vertcat(ca.exp(ca.sin(ca.cos(y[0] * c))) + y[1], y[2] * c)])
    for f in (_every_op(), chain):
        body, n_work = simd.block_source(f)
        slots = [int(k) // simd.LANES for k in re.findall(r"w\[(\d+)\+b\]", body)]
        assert slots and max(slots) < n_work, f.name()


def test_a_function_the_blocks_do_not_write_keeps_the_scalar_driver():
    x, c = ca.MX.sym("x", 2), ca.MX.sym("c", 1)
    mx = ca.Function("f_mx", [x, c], [x * c])
    assert "cs_f_mx_blk" not in drivers.driver("cs_mx", batches=("f_mx",), blocks={"f_mx": mx})
    with pytest.raises(simd.Unsupported, match="not an SX function"):
        simd.block_source(mx)
    y, c = ca.SX.sym("y", 2), ca.SX.sym("c", 1)
    sparse = ca.Function("f_sp", [y, c], [ca.vertcat(y[0] * c, ca.SX(1, 1))])    # a structural zero
    assert "cs_f_sp_blk" not in drivers.driver("cs_sp", batches=("f_sp",), blocks={"f_sp": sparse})


def test_codesign_blocks_0_gives_the_per_pose_driver_under_another_key(monkeypatch):
    monkeypatch.delenv("CODESIGN_BLOCKS", raising=False)
    f = _every_op()
    on_key = drivers.block_templates()
    assert "cs_f_ops_blk" in drivers.driver("cs_ops", batches=("f_ops",), blocks={"f_ops": f})
    monkeypatch.setenv("CODESIGN_BLOCKS", "0")
    off = drivers.driver("cs_ops", batches=("f_ops",), blocks={"f_ops": f})
    assert "cs_f_ops_blk" not in off and "cs_f_ops_batch" in off
    assert drivers.block_templates() != on_key           # an evaluator's record key changes with it
