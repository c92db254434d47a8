"""Workspace metrics of a design on a pose sample, fast enough to sit inside an optimiser.

Per pose, the kinematic regressors (FactoredModel) are computed once; a new design
costs the coefficient vector c(p) and one compiled pass over the poses. The metric
M_gm is the median over the sample of the maximal reflected mass (section 2.7).
"""
from __future__ import annotations

import copy
import ctypes
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from . import codegen
from .collision import region as get_region, safe_speed
from .errors import InputError
from .factored import FactoredModel
from .sampling import PoseSample, SampleSpec, det_function
from .smoothing import median_with_gradient, smooth_median

_D = ctypes.POINTER(ctypes.c_double)
_L = ctypes.POINTER(ctypes.c_longlong)


def _ptr(a):
    return a.ctypes.data_as(_D)


DRIVER = r"""
#include <stdlib.h>
#include <string.h>
#include "{name}.h"

long long cs_mass_batch(const double* Y, long long n, const double* c, double* m) {{
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  pose_mmax_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_int ny = pose_mmax_sparsity_in(0)[0];
  #pragma omp parallel
  {{
    const casadi_real** arg = malloc(sizeof(casadi_real*) * sz_arg);
    casadi_real** res = malloc(sizeof(casadi_real*) * sz_res);
    casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw + 1));
    casadi_real* w = malloc(sizeof(casadi_real) * (sz_w + 1));
    arg[1] = c;
    #pragma omp for schedule(static)
    for (long long i = 0; i < n; ++i) {{
      arg[0] = Y + i * ny;
      res[0] = m + i;
      pose_mmax(arg, res, iw, w, 0);
    }}
    free(arg); free(res); free(iw); free(w);
  }}
  return n;
}}

long long cs_mrm_batch(const double* Y, long long n, const double* c, double* m, double* mrm) {{
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  pose_mass_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_int ny = pose_mass_sparsity_in(0)[0];
  #pragma omp parallel
  {{
    const casadi_real** arg = malloc(sizeof(casadi_real*) * sz_arg);
    casadi_real** res = malloc(sizeof(casadi_real*) * sz_res);
    casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw + 1));
    casadi_real* w = malloc(sizeof(casadi_real) * (sz_w + 1));
    arg[1] = c;
    #pragma omp for schedule(static)
    for (long long i = 0; i < n; ++i) {{
      arg[0] = Y + i * ny;
      res[0] = m + i;
      res[1] = mrm + i;
      pose_mass(arg, res, iw, w, 0);
    }}
    free(arg); free(res); free(iw); free(w);
  }}
  return n;
}}

/* g = sum over selected poses k of wm[k] dm_max/dc + wmrm[k] dmrm/dc (idx NULL: all poses). */
long long cs_grad_sum(const double* Y, long long nsel, const long long* idx, const double* wm,
                      const double* wmrm, const double* c, double* g) {{
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  pose_mass_grad_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_int ny = pose_mass_grad_sparsity_in(0)[0];
  const casadi_int nc = pose_mass_grad_sparsity_in(1)[0];
  memset(g, 0, sizeof(double) * nc);
  #pragma omp parallel
  {{
    const casadi_real** arg = malloc(sizeof(casadi_real*) * sz_arg);
    casadi_real** res = malloc(sizeof(casadi_real*) * sz_res);
    casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw + 1));
    casadi_real* w = malloc(sizeof(casadi_real) * (sz_w + 1));
    double* acc = calloc(nc, sizeof(double));
    double* dm = malloc(sizeof(double) * nc);
    double* dmrm = malloc(sizeof(double) * nc);
    double mv, mrmv;
    arg[1] = c;
    res[0] = &mv; res[1] = &mrmv; res[2] = dm; res[3] = dmrm;
    #pragma omp for schedule(static)
    for (long long k = 0; k < nsel; ++k) {{
      long long i = idx ? idx[k] : k;
      arg[0] = Y + i * ny;
      pose_mass_grad(arg, res, iw, w, 0);
      double a = wm ? wm[k] : 0.0, b = wmrm ? wmrm[k] : 0.0;
      for (casadi_int j = 0; j < nc; ++j) acc[j] += a * dm[j] + b * dmrm[j];
    }}
    #pragma omp critical
    for (casadi_int j = 0; j < nc; ++j) g[j] += acc[j];
    free(arg); free(res); free(iw); free(w); free(acc); free(dm); free(dmrm);
  }}
  return nsel;
}}
"""


@dataclass
class Metrics:
    """Workspace metrics of one design (kg, m/s, -)."""
    M_gm_kg: float              # median of the maximal reflected mass
    MRM_kg: float               # mean over poses of the direction-averaged reflected mass
    mean_max_kg: float          # mean of the maximal reflected mass
    n_poses: int


class WorkspaceEvaluator:
    """Metrics of designs of one ArmModel on one PoseSample, through compiled C."""

    def __init__(self, model, sample: PoseSample, flags=codegen.DEFAULT_FLAGS):
        self.model = model
        self.sample = sample
        self.factored = FactoredModel(model)
        F = self.factored
        y, c, m_max, _ = F.pose_expressions
        pose_mmax = ca.Function("pose_mmax", [y, c], [m_max], ["y", "c"], ["m_max"])
        funcs = [F.f_pose_data, pose_mmax, F.f_pose_mass, F.f_pose_mass_grad]
        name = "cs_eval"
        driver = DRIVER.format(name=name) + codegen.map_driver(name, "pose_data", includes=False)
        self.lib_path, _ = codegen.build_library(funcs, name, driver, flags)
        lib = codegen.load(self.lib_path)
        for fn in ("cs_mass_batch", "cs_mrm_batch", "cs_grad_sum", "cs_pose_data_map"):
            getattr(lib, fn).restype = ctypes.c_longlong
        self.lib = lib
        self._coef_jac = F.f_coef_jac
        self._set_sample(sample)

    def _set_sample(self, sample: PoseSample):
        """Compute the design-independent pose regressors Y (n_poses x n_y) once."""
        self.sample = sample
        q = np.ascontiguousarray(sample.q, dtype=float)
        self.Y = np.empty((sample.n, self.factored.n_y))
        self.lib.cs_pose_data_map(_ptr(q), ctypes.c_longlong(sample.n), _ptr(self.Y))

    def for_sample(self, sample: PoseSample) -> "WorkspaceEvaluator":
        """An evaluator of the same compiled model on another sample (no recompilation)."""
        other = copy.copy(self)
        other._set_sample(sample)
        return other

    @property
    def n(self):
        return self.sample.n

    def coefficients(self, p):
        c, dc = self._coef_jac(np.asarray(p, dtype=float))
        return np.asarray(c, dtype=float).ravel(), np.asarray(dc, dtype=float)

    def masses(self, p, part="total"):
        """Maximal reflected mass (kg) of every pose. part: 'total', 'structure' (A_s alone)
        or 'actuator' (A_a alone), as in the paper's Figures 8a-8c."""
        c, _ = self.coefficients(p)
        c = self._mask(c, part)
        m = np.empty(self.n)
        self.lib.cs_mass_batch(_ptr(self.Y), ctypes.c_longlong(self.n), _ptr(c), _ptr(m))
        return m

    def masses_and_mrm(self, p):
        c, _ = self.coefficients(p)
        m, mrm = np.empty(self.n), np.empty(self.n)
        self.lib.cs_mrm_batch(_ptr(self.Y), ctypes.c_longlong(self.n), _ptr(c), _ptr(m), _ptr(mrm))
        return m, mrm

    def _mask(self, c, part):
        c = c.copy()
        nt = self.factored.n_terms
        if part == "structure":
            c[nt:nt + self.model.n] = 0.0
        elif part == "actuator":
            c[:nt] = 0.0
        elif part != "total":
            raise InputError(f"part: expected 'total', 'structure' or 'actuator', got {part!r}")
        return c

    def _grad(self, c, dc, idx, wm=None, wmrm=None):
        g = np.zeros(self.factored.n_c)
        idx = np.ascontiguousarray(idx, dtype=np.int64)
        wm_arr = np.ascontiguousarray(wm, dtype=float) if wm is not None else None
        wmrm_arr = np.ascontiguousarray(wmrm, dtype=float) if wmrm is not None else None
        self.lib.cs_grad_sum(_ptr(self.Y), ctypes.c_longlong(idx.size), idx.ctypes.data_as(_L),
                             _ptr(wm_arr) if wm_arr is not None else None,
                             _ptr(wmrm_arr) if wmrm_arr is not None else None, _ptr(c), _ptr(g))
        return g @ dc

    def objective(self, p, metric="median_smooth", eps=0.02):
        """(value, gradient wrt p) of a workspace metric in kg.

        metric: 'median' (exact sample median, subgradient), 'median_smooth' (the
        surrogate of codesign.smoothing with relative bandwidth eps), 'mrm' (mean of the
        direction-averaged reflected mass) or 'mean' (mean of the maximal reflected mass).
        """
        c, dc = self.coefficients(p)
        if metric == "mrm":
            _, mrm = self.masses_and_mrm(p)
            idx = np.arange(self.n)
            return float(mrm.mean()), self._grad(c, dc, idx, None, np.full(self.n, 1.0 / self.n))
        m = np.empty(self.n)
        self.lib.cs_mass_batch(_ptr(self.Y), ctypes.c_longlong(self.n), _ptr(c), _ptr(m))
        if metric == "median":
            val, w = median_with_gradient(m)
        elif metric == "median_smooth":
            val, w = smooth_median(m, eps)
        elif metric == "mean":
            val, w = float(m.mean()), np.full(self.n, 1.0 / self.n)
        else:
            raise InputError(f"metric: expected 'median', 'median_smooth', 'mrm' or 'mean', got {metric!r}")
        idx = np.flatnonzero(w)
        return float(val), self._grad(c, dc, idx, w[idx])

    def metrics(self, p) -> Metrics:
        m, mrm = self.masses_and_mrm(p)
        return Metrics(float(np.median(m)), float(mrm.mean()), float(m.mean()), self.n)
