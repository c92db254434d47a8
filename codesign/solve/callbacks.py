"""CasADi callbacks that put a compiled function of x (a workspace metric, task rows, a
least-squares cost) into an NLP: its value, its exact first derivative, and where the caller
has one, a second derivative for IPOPT's exact-Hessian mode. The one family of callbacks of
`solve`, `calibrate` and the cycle co-design.

IPOPT asks for the value and the gradient at the same x in separate calls; `Cached`
computes both once per x, as scipy's MemoizeJac does. Where the value costs less alone (a
workspace metric without its reverse pass; a calibration cost without its finite-difference
gradient) and IPOPT asks for it at trial points it then rejects, `CachedParts` computes each
only when asked.

Each callback also takes CasADi's copy-free interface (`eval_buffer`: the inputs and outputs as
buffers of their nonzeros, column-major), which the NLP's evaluations use: a DM built from a numpy
array and the DM inputs' conversions cost 30 to 70 microseconds a call, some six calls an IPOPT
iteration (benchmarks/bench_iteration.py). `eval` stays for CasADi versions and uses without it.
"""
from __future__ import annotations

import casadi as ca
import numpy as np


def _vector(x) -> np.ndarray:
    """x (a CasADi DM, as a callback's input arrives, or an array) as a flat float array; a dense
    vector DM through its nonzeros (2 us for 14 numbers, against 16 us through numpy's array
    protocol; a matrix's nonzeros are column-major, so a matrix takes numpy's row-major path)."""
    if isinstance(x, ca.DM) and x.is_dense() and x.is_vector():
        return np.array(x.nonzeros(), dtype=float)
    return np.asarray(x, dtype=float).ravel()


def _arg(buf) -> np.ndarray:
    """An input buffer of eval_buffer as a flat float array of its own (the values are kept)."""
    return np.frombuffer(buf, dtype=float).copy()


def _put(buf, values):
    """Write values (a scalar, vector or matrix: its nonzeros column-major) into an output buffer of
    eval_buffer; CasADi passes none (or an empty one) for an output it does not need."""
    if buf is not None and len(buf):
        np.frombuffer(buf, dtype=float)[:] = np.asarray(values, dtype=float).ravel(order="F")


class Cached:
    """Value and gradient of one scalar function of x, fun(x) -> (value, gradient), once per x."""

    def __init__(self, fun):
        self.fun, self.x, self.val = fun, None, None
        self.calls = 0

    @property
    def caches(self) -> tuple:
        """The Cached objects that call the functions (this one): what a benchmark times."""
        return (self,)

    def __call__(self, x):
        x = _vector(x)
        if self.x is None or not np.array_equal(x, self.x):
            self.val = self.fun(x)
            self.x = x.copy()
            self.calls += 1
        return self.val

    def value(self, x):
        return self(x)[0]

    def gradient(self, x):
        return self(x)[1]


class CachedParts:
    """Value and gradient of a scalar function of x from two functions, each computed only when
    asked and once per x (a line search's trial points need no gradient)."""

    def __init__(self, value, gradient):
        self._value, self._gradient = Cached(lambda x: (value(x), None)), Cached(lambda x: (gradient(x), None))

    @property
    def calls(self) -> int:
        """Distinct points where the value was computed."""
        return self._value.calls

    @property
    def gradient_calls(self) -> int:
        """Distinct points where the gradient was computed."""
        return self._gradient.calls

    @property
    def caches(self) -> tuple:
        """The Cached objects that call the two functions (value, gradient): what a benchmark times."""
        return self._value, self._gradient

    def value(self, x):
        return self._value(x)[0]

    def gradient(self, x):
        return self._gradient(x)[0]


class _Hessian(ca.Callback):
    """The Jacobian of _Jacobian: hessian(x) (n x n), for IPOPT's exact mode (inputs x, the
    nominal output of the function, that of its gradient; outputs d grad/dx, d grad/d out = 0)."""

    def __init__(self, name, hessian, nx, opts=None):
        ca.Callback.__init__(self)
        self.hessian, self.nx = hessian, nx
        self.construct(name, opts or {})

    def get_n_in(self): return 3
    def get_n_out(self): return 2

    def get_sparsity_in(self, i):
        return [ca.Sparsity.dense(self.nx, 1), ca.Sparsity.dense(1, 1), ca.Sparsity.dense(1, self.nx)][i]

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(self.nx, self.nx) if i == 0 else ca.Sparsity.dense(self.nx, 1)

    def eval(self, arg):
        return [ca.DM(self.hessian(_vector(arg[0]))), ca.DM.zeros(self.nx, 1)]

    def has_eval_buffer(self): return True

    def eval_buffer(self, arg, res):
        _put(res[0], self.hessian(_arg(arg[0])))
        _put(res[1], 0.0)
        return 0


class _Jacobian(ca.Callback):
    def __init__(self, name, cached, nx, opts=None, hessian=None):
        ca.Callback.__init__(self)
        self.cached, self.nx, self.hessian = cached, nx, hessian
        self.construct(name, opts or {})

    def get_n_in(self): return 2
    def get_n_out(self): return 1
    def get_sparsity_in(self, i): return ca.Sparsity.dense(self.nx, 1) if i == 0 else ca.Sparsity.dense(1, 1)
    def get_sparsity_out(self, i): return ca.Sparsity.dense(1, self.nx)
    def has_jacobian(self): return self.hessian is not None

    def get_jacobian(self, name, inames, onames, opts):
        self._hess = _Hessian(name, self.hessian, self.nx, opts)      # kept: CasADi holds no reference
        return self._hess

    def eval(self, arg):
        return [ca.DM(self.cached.gradient(arg[0])).T]

    def has_eval_buffer(self): return True

    def eval_buffer(self, arg, res):
        _put(res[0], self.cached.gradient(_arg(arg[0])))
        return 0


class MetricCallback(ca.Callback):
    """A scalar function of x with its exact gradient, for IPOPT: fun(x) -> (value, gradient),
    once per x; or `parts=(value, gradient)`, two functions each called only when IPOPT asks.
    hessian: hessian(x) -> (n x n) for IPOPT's exact-Hessian mode (e.g. Gauss-Newton's J^T J)."""

    def __init__(self, name, fun, nx, opts=None, parts=None, hessian=None):
        ca.Callback.__init__(self)
        self.cached = Cached(fun) if parts is None else CachedParts(*parts)
        self.nx, self.hessian = nx, hessian
        self.construct(name, opts or {})

    def get_n_in(self): return 1
    def get_n_out(self): return 1
    def get_sparsity_in(self, i): return ca.Sparsity.dense(self.nx, 1)
    def get_sparsity_out(self, i): return ca.Sparsity.dense(1, 1)
    def has_jacobian(self): return True

    def get_jacobian(self, name, inames, onames, opts):
        self._jac = _Jacobian(name, self.cached, self.nx, opts, self.hessian)
        return self._jac

    def eval(self, arg):
        return [self.cached.value(arg[0])]

    def has_eval_buffer(self): return True

    def eval_buffer(self, arg, res):
        _put(res[0], self.cached.value(_arg(arg[0])))
        return 0


class _VectorJacobian(ca.Callback):
    def __init__(self, name, cached, nx, ny, opts=None):
        ca.Callback.__init__(self)
        self.cached, self.nx, self.ny = cached, nx, ny
        self.construct(name, opts or {})

    def get_n_in(self): return 2
    def get_n_out(self): return 1
    def get_sparsity_in(self, i): return ca.Sparsity.dense(self.nx, 1) if i == 0 else ca.Sparsity.dense(self.ny, 1)
    def get_sparsity_out(self, i): return ca.Sparsity.dense(self.ny, self.nx)

    def eval(self, arg):
        return [ca.DM(self.cached(arg[0])[1])]

    def has_eval_buffer(self): return True

    def eval_buffer(self, arg, res):
        _put(res[0], self.cached(_arg(arg[0]))[1])
        return 0


class VectorCallback(ca.Callback):
    """A vector function of x (ny values) with its exact Jacobian (ny x nx), for IPOPT:
    fun(x) -> (values, jacobian), computed once per x."""

    def __init__(self, name, fun, nx, ny, opts=None):
        ca.Callback.__init__(self)
        self.cached, self.nx, self.ny = Cached(fun), nx, ny
        self.construct(name, opts or {})

    def get_n_in(self): return 1
    def get_n_out(self): return 1
    def get_sparsity_in(self, i): return ca.Sparsity.dense(self.nx, 1)
    def get_sparsity_out(self, i): return ca.Sparsity.dense(self.ny, 1)
    def has_jacobian(self): return True

    def get_jacobian(self, name, inames, onames, opts):
        self._jac = _VectorJacobian(name, self.cached, self.nx, self.ny, opts)
        return self._jac

    def eval(self, arg):
        return [ca.DM(self.cached(arg[0])[0])]

    def has_eval_buffer(self): return True

    def eval_buffer(self, arg, res):
        _put(res[0], self.cached(_arg(arg[0]))[0])
        return 0


class IterationProgress(ca.Callback):
    """IPOPT's iteration callback (CasADi option `iteration_callback`): calls
    report(iteration, f, g) with the iterate's scaled objective f and constraints g, and
    stops IPOPT (User_Requested_Stop) when stop(iteration, f, g) is true."""

    def __init__(self, nx, ng, report, opts=None, stop=None):
        ca.Callback.__init__(self)
        self.nx, self.ng, self.report, self.iteration, self.stop = nx, ng, report, 0, stop
        self.construct("progress", opts or {})

    def reset(self):
        self.iteration = 0

    def get_n_in(self): return ca.nlpsol_n_out()
    def get_n_out(self): return 1
    def get_name_in(self, i): return ca.nlpsol_out(i)
    def get_name_out(self, i): return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        names = [ca.nlpsol_out(i) for i in range(ca.nlpsol_n_out())]
        d = dict(zip(names, arg))
        f, g = float(d["f"]), _vector(d["g"])
        if self.report is not None:
            self.report(self.iteration, f, g)
        stop = self.stop is not None and bool(self.stop(self.iteration, f, g))
        self.iteration += 1
        return [1 if stop else 0]      # CasADi: a non-zero return ends the solve
