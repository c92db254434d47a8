"""The NLP callbacks' copy-free interface (eval_buffer) gives what their DM interface (eval) gives:
values, Jacobians (column-major into CasADi's buffers) and Hessians, through CasADi's own
differentiation of an MX graph, against the numpy functions they wrap."""
import casadi as ca
import numpy as np
import pytest

from codesign.solve import callbacks
from codesign.solve.callbacks import MetricCallback, VectorCallback

A = np.array([[1.0, 2.0, 0.5], [0.0, -1.0, 3.0]])           # a non-square Jacobian: its layout shows


def _scalar(x):
    return float(np.sin(x[0]) * x[1] + x[2] ** 3), np.array([np.cos(x[0]) * x[1], np.sin(x[0]), 3 * x[2] ** 2])


def _hessian(x):
    return np.array([[-np.sin(x[0]) * x[1], np.cos(x[0]), 0.0], [np.cos(x[0]), 0.0, 0.0], [0.0, 0.0, 6 * x[2]]])


def _vector(x):
    return A @ x + np.array([x[0] * x[1], 0.0]), A + np.array([[x[1], x[0], 0.0], [0.0, 0.0, 0.0]])


def _evaluate():
    """Values, gradient, Hessian of the scalar callback and value, Jacobian of the vector one at x0."""
    x = ca.MX.sym("x", 3)
    s = MetricCallback("s", _scalar, 3, hessian=_hessian)
    v = VectorCallback("v", _vector, 3, 2)
    fs, fv = s(x), v(x)
    F = ca.Function("F", [x], [fs, ca.gradient(fs, x), ca.hessian(fs, x)[0], fv, ca.jacobian(fv, x)])
    out = [np.array(o) for o in F(np.array([0.3, -1.2, 0.7]))]
    parts = MetricCallback("p", None, 3, parts=(lambda z: _scalar(z)[0], lambda z: _scalar(z)[1]))
    G = ca.Function("G", [x], [parts(x), ca.gradient(parts(x), x)])
    return out + [np.array(o) for o in G(np.array([0.3, -1.2, 0.7]))], (s, v, parts)


@pytest.mark.parametrize("buffered", [True, False])
def test_buffers_and_dms_give_the_wrapped_functions(monkeypatch, buffered):
    if not buffered:      # CasADi then calls eval (the DM interface) for every callback
        for cls in (callbacks._Hessian, callbacks._Jacobian, MetricCallback, callbacks._VectorJacobian,
                    VectorCallback):
            monkeypatch.setattr(cls, "has_eval_buffer", lambda self: False)
    (f, g, H, fv, J, fp, gp), _keep = _evaluate()
    x0 = np.array([0.3, -1.2, 0.7])
    val, grad = _scalar(x0)
    assert f.item() == val and fp.item() == val
    assert np.array_equal(g.ravel(), grad) and np.array_equal(gp.ravel(), grad)
    assert np.array_equal(H, _hessian(x0))
    assert np.array_equal(fv.ravel(), _vector(x0)[0])
    assert np.array_equal(J, _vector(x0)[1])


def test_the_buffered_callbacks_are_the_ones_casadi_calls():
    """has_eval_buffer is on for every callback of the NLPs (a regression would silently fall back
    to the slower DM interface: the values above would still agree)."""
    _, (s, v, parts) = _evaluate()
    for cb in (s, v, parts, s._jac, s._jac._hess, v._jac):
        assert cb.has_eval_buffer()
