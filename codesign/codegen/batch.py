"""One per-pose CasADi function f(y, c) -> o, compiled with an OpenMP driver, found again from its
inputs.

`BatchFunction.find(name, inputs_key, make)` returns the compiled function of the record
`batch/<key>.json` (the library entry's name and key), keyed by what decides the generated C
(the caller's `inputs_key`, plus the driver source, CasADi's version, the compiler and the
flags), so a warm run neither builds the symbolic function (`make()`, seconds for a Jacobian)
nor generates its C. The library is verified on every load (build.cached_library); a damaged
or deleted one is compiled again. Raises build.CompilerError without a usable compiler.
"""
from __future__ import annotations

import ctypes

import casadi as ca
import numpy as np

from codesign.codegen import build, drivers
from codesign.infra.cache import digest

_ptr = build.ptr


def input_rows(lib: ctypes.CDLL, f: str, i: int) -> int:
    """Rows of input i of the generated function f in a loaded library (its own sparsity query)."""
    fn = getattr(lib, f"{f}_sparsity_in")
    fn.restype, fn.argtypes = ctypes.POINTER(ctypes.c_longlong), [ctypes.c_longlong]
    return int(fn(i)[0])


class BatchFunction:
    """o_k = f(y_k, c) for the rows y_k of Y, through cs_<f>_batch (codegen/c/batch.c.in: the rows
    shared among OpenMP threads; for a few rows of much work each, such as the task rows' 32 task
    poses of 50 to 70 microseconds each)."""

    def __init__(self, lib_path, f: str):
        self.lib_path = lib_path
        lib = build.load(lib_path)
        self._batch = getattr(lib, f"cs_{f}_batch")
        self._batch.restype = ctypes.c_longlong
        self.n_y, self.n_c, self.n_out = input_rows(lib, f, 0), input_rows(lib, f, 1), build.output_rows(lib, f)
        self._lib = lib                                  # kept loaded with the function

    @classmethod
    def find(cls, name: str, inputs_key: str, make, flags=build.DEFAULT_FLAGS) -> "BatchFunction":
        """The library `name` of the function make() -> ca.Function (dense inputs y, c; one dense
        output), keyed by inputs_key (a digest of everything make() depends on); -fopenmp is
        added to the flags if they lack it."""
        driver = drivers.driver(name, batches=(name,))
        flags = tuple(flags) + (() if "-fopenmp" in flags else ("-fopenmp",))
        cc = build.find_compiler()
        key = digest("batch", name, inputs_key, driver, ca.__version__, build.compiler_identity(cc), tuple(flags))

        def functions():
            f = make()
            if f.name() != name:
                raise ValueError(f"BatchFunction {name}: make() returned the function {f.name()!r}")
            return [f]
        return cls(build.recorded_library("batch", key, name, functions, flags, driver), name)

    def __call__(self, Y, c) -> np.ndarray:
        """(rows of Y) x n_out: f at every row of Y (float64, rows of n_y) with the one c (n_c)."""
        Y = np.ascontiguousarray(Y, dtype=float)
        c = np.ascontiguousarray(c, dtype=float).ravel()
        if Y.ndim != 2 or Y.shape[1] != self.n_y or c.size != self.n_c:
            raise ValueError(f"{self.lib_path}: expected rows of {self.n_y} and c of {self.n_c}, "
                             f"got {Y.shape} and {c.size}")
        out = np.empty((Y.shape[0], self.n_out))
        self._batch(_ptr(Y), ctypes.c_longlong(self.n_y), ctypes.c_longlong(Y.shape[0]), _ptr(c), _ptr(out))
        return out
