"""`codesign codegen`: standalone C evaluators of one compiled model configuration.

Writes, into the output directory, CasADi-generated C (no Python needed to use it):
  pose_safety(q[n], p[n_p]) -> (m_max kg, v_safe m/s)    per pose, direct model
  pose_data(q[n]) -> y                                   design-independent pose regressors
  coef_jac(p) -> (c, dc/dp)                              design coefficients
  pose_mmax(y, c) -> m_max;  pose_mass_grad(y, c) -> (m_max, mrm, dm/dc, dmrm/dc)
plus a driver with the sample metric and its gradient:
  long long codesign_metric(const double* Q, long long n, const double* p,
                            double* median, double* grad_median, double* mean, double* grad_mean)
Q is n x 6 row-major (rad); p the design vector (layout: `design_vector` in model.json).
The driver's prototype is in codesign_driver.h.
"""
from __future__ import annotations

import json
from pathlib import Path

import casadi as ca

from codesign.codegen import build as codegen
from codesign.model.safety import safe_speed
from codesign.model.factored import FactoredModel

METRIC_DRIVER = r"""
#include <stdlib.h>
#include <string.h>
#include "{name}.h"

static int cmp_double(const void* a, const void* b) {{
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}}

typedef struct {{ const casadi_real** arg; casadi_real** res; casadi_int* iw; casadi_real* w; }} work_t;

static work_t work_alloc(int (*wf)(casadi_int*, casadi_int*, casadi_int*, casadi_int*)) {{
  casadi_int a, r, i, w; wf(&a, &r, &i, &w);
  work_t k = {{ malloc(sizeof(casadi_real*) * (a + 1)), malloc(sizeof(casadi_real*) * (r + 1)),
               malloc(sizeof(casadi_int) * (i + 1)), malloc(sizeof(casadi_real) * (w + 1)) }};
  return k;
}}
static void work_free(work_t k) {{ free(k.arg); free(k.res); free(k.iw); free(k.w); }}

/* Median and mean over the n poses of the maximal reflected mass (kg), and their gradients
   with respect to the design vector p (the median's gradient is that of its middle pose(s)). */
long long codesign_metric(const double* Q, long long n, const double* p, double* median,
                          double* grad_median, double* mean, double* grad_mean) {{
  const casadi_int ny = pose_data_sparsity_out(0)[0];
  const casadi_int nc = coef_jac_sparsity_out(0)[0];
  const casadi_int np_ = coef_jac_sparsity_in(0)[0];
  if (n < 1) return -1;
  double* c = malloc(sizeof(double) * nc);
  double* dc = malloc(sizeof(double) * nc * np_);       /* column-major nc x np */
  double* m = malloc(sizeof(double) * n);
  double* y = malloc(sizeof(double) * ny);
  double* gc_mean = calloc(nc, sizeof(double));
  double* dm = malloc(sizeof(double) * nc);
  double* dmrm = malloc(sizeof(double) * nc);
  double mv, mrmv;
  work_t kc = work_alloc(coef_jac_work), kd = work_alloc(pose_data_work), kg = work_alloc(pose_mass_grad_work);
  kc.arg[0] = p; kc.res[0] = c; kc.res[1] = dc;
  coef_jac(kc.arg, kc.res, kc.iw, kc.w, 0);
  double sum = 0.0;
  for (long long i = 0; i < n; ++i) {{
    kd.arg[0] = Q + 6 * i; kd.res[0] = y;
    pose_data(kd.arg, kd.res, kd.iw, kd.w, 0);
    kg.arg[0] = y; kg.arg[1] = c; kg.res[0] = &mv; kg.res[1] = &mrmv; kg.res[2] = dm; kg.res[3] = dmrm;
    pose_mass_grad(kg.arg, kg.res, kg.iw, kg.w, 0);
    m[i] = mv; sum += mv;
    for (casadi_int j = 0; j < nc; ++j) gc_mean[j] += dm[j] / (double)n;
  }}
  *mean = sum / (double)n;
  double* sorted = malloc(sizeof(double) * n);
  memcpy(sorted, m, sizeof(double) * n);
  qsort(sorted, n, sizeof(double), cmp_double);
  double lo = sorted[(n - 1) / 2], hi = sorted[n / 2];
  *median = 0.5 * (lo + hi);
  double* gc_med = calloc(nc, sizeof(double));
  int found_lo = 0, found_hi = 0;
  for (long long i = 0; i < n && !(found_lo && found_hi); ++i) {{
    double wgt = 0.0;
    if (!found_lo && m[i] == lo) {{ wgt += 0.5; found_lo = 1; }}
    if (!found_hi && m[i] == hi && (lo != hi || wgt == 0.0 || n % 2 == 1)) {{ wgt += 0.5; found_hi = 1; }}
    if (wgt == 0.0) continue;
    kd.arg[0] = Q + 6 * i; kd.res[0] = y;
    pose_data(kd.arg, kd.res, kd.iw, kd.w, 0);
    kg.arg[0] = y; kg.arg[1] = c; kg.res[0] = &mv; kg.res[1] = &mrmv; kg.res[2] = dm; kg.res[3] = dmrm;
    pose_mass_grad(kg.arg, kg.res, kg.iw, kg.w, 0);
    for (casadi_int j = 0; j < nc; ++j) gc_med[j] += wgt * dm[j];
  }}
  for (casadi_int k = 0; k < np_; ++k) {{
    double gm = 0.0, ga = 0.0;
    for (casadi_int j = 0; j < nc; ++j) {{ gm += gc_med[j] * dc[j + nc * k]; ga += gc_mean[j] * dc[j + nc * k]; }}
    if (grad_median) grad_median[k] = gm;
    if (grad_mean) grad_mean[k] = ga;
  }}
  free(c); free(dc); free(m); free(y); free(gc_mean); free(gc_med); free(dm); free(dmrm); free(sorted);
  work_free(kc); work_free(kd); work_free(kg);
  return n;
}}
"""


def export(model, region, out_dir, design=None, flags=codegen.DEFAULT_FLAGS):
    """Generate, compile and copy the evaluators of `model` into out_dir. Returns the library path."""
    F = FactoredModel(model)
    v = safe_speed(model.m_max, region, model.readings)
    pose_safety = ca.Function("pose_safety", [model.q, model.p], [model.m_max, v], ["q", "p"], ["m_max", "v_safe"])
    y, c, m_max, _ = F.pose_expressions
    pose_mmax = ca.Function("pose_mmax", [y, c], [m_max], ["y", "c"], ["m_max"])
    funcs = [pose_safety, F.f_pose_data, F.f_coef_jac, pose_mmax, F.f_pose_mass_grad]
    name = "codesign_model"
    lib, _ = codegen.build_library(funcs, name, METRIC_DRIVER.format(name=name), flags, out_dir)
    out = Path(out_dir)
    info = {"library": f"lib{name}.so", "header": f"{name}.h", "functions": [f.name() for f in funcs],
            "driver": "codesign_metric", "design_vector": model.layout.names,
            "design": [float(x) for x in (design if design is not None else model.design())], "technologies": list(model.technologies),
            "wrist_delocalised": model.wrist_delocalised, "region": region.name, "readings": model.readings.as_dict(),
            "units": {"q": "rad", "m_max": "kg", "v_safe": "m/s", "p": "SI, see design_vector"}}
    (out / "model.json").write_text(json.dumps(info, indent=2, allow_nan=False))
    (out / "codesign_driver.h").write_text(
        "/* Sample metric of the generated model (see model.json for the design vector). */\n"
        "#ifndef CODESIGN_DRIVER_H\n#define CODESIGN_DRIVER_H\n"
        "long long codesign_metric(const double* Q, long long n, const double* p, double* median,\n"
        "                          double* grad_median, double* mean, double* grad_mean);\n#endif\n")
    return out / f"lib{name}.so"
