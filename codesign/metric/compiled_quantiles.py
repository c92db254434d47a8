"""smooth_quantile_rows in compiled C (codegen/c/quantile.c): the same root search as the numpy
reference (codesign.metric.smoothing.smooth_quantile_rows), for the task rows of an NLP, which ask
for it at every design IPOPT evaluates.

In numpy the search costs some ten rounds of a dozen array operations, each a few microseconds
on a matrix of 24 rows of 32 task poses: about 1 ms a design, more than the compiled margins it
reduces. The C loop is the same algorithm (the sorted row's flat steps, then Newton steps in a
shrinking bracket, the same start, tolerances and step cap), so the two agree to the root
search's tolerance (tests/test_compiled_quantiles.py), not bit for bit: numpy sums pairwise.
The library is content-keyed in the compile cache like the others; without a C compiler the
numpy reference runs instead (the rows' SX path is then taken anyway).
"""
from __future__ import annotations

import ctypes
import os

import numpy as np

from codesign.codegen import build, drivers
from codesign.metric import smoothing

NAME = "cs_quantile"
# the user's flags if given, else an optimised loop without fused multiply-adds (the same sums on
# every x86-64, with or without FMA units)
FLAGS = build.DEFAULT_FLAGS if "CODESIGN_CFLAGS" in os.environ else \
    ("-O2", "-fPIC", "-shared", "-fno-math-errno", "-ffp-contract=off")

_LIB = {}            # "fn": the loaded function, or None: no usable compiler (one try per process)


def _function():
    """cs_smooth_quantile_rows of the cached library (build_library: compiled on first use, keyed
    and verified as every library), or None without a usable C compiler."""
    if "fn" not in _LIB:
        try:
            lib, _ = build.build_library([], NAME, drivers.standalone("quantile.c"), FLAGS)
        except build.CompilerError:
            _LIB["fn"] = None
            return None
        fn = build.load(lib).cs_smooth_quantile_rows
        fn.restype = ctypes.c_longlong
        fn.argtypes = [ctypes.c_void_p, ctypes.c_longlong, ctypes.c_longlong, ctypes.c_double, ctypes.c_double,
                       ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        _LIB["fn"] = fn
    return _LIB["fn"]


def available() -> bool:
    """Whether the compiled search can run here (a C compiler, or its library in the cache)."""
    return _function() is not None


def smooth_quantile_rows(Y, share, h, compiled=None):
    """(t (R,), dt/dY (R, K)) of smoothing.smooth_quantile_rows (R rows of K values, share in
    (0, 1), bandwidth h > 0 in the values' unit), by the compiled search where a C compiler is
    there, else by the numpy reference. compiled: None (as available), True (the compiled search,
    or build.CompilerError), False (the numpy reference)."""
    fn = None if compiled is False else _function()
    if fn is None:
        if compiled:
            raise build.CompilerError("the compiled smooth quantiles need a C compiler")
        return smoothing.smooth_quantile_rows(Y, share, h)
    Y = np.ascontiguousarray(smoothing.quantile_rows_input(Y, share, h))     # rows in C order, as the loop reads them
    R, K = Y.shape
    t, G = np.empty(R), np.empty((R, K))
    flat = np.empty(R, dtype=np.int64)
    nflat = fn(Y.ctypes.data, R, K, float(share), float(h), t.ctypes.data, G.ctypes.data, flat.ctypes.data)
    if nflat < 0:
        raise MemoryError("smooth quantile rows: a work buffer of the compiled search could not be allocated")
    for r in flat[:nflat]:        # rare: the root an interval (values h apart on both sides)
        t[r], G[r] = smoothing.smooth_quantile(Y[r], share, h)
    return t, G
