"""`codesign codegen`: standalone C evaluators of one compiled model configuration.

Writes, into the output directory, CasADi-generated C (no Python needed to use it):
  pose_safety(q[n], p[n_p]) -> (m_max kg, v_safe m/s)    per pose, direct model
  pose_data(q[n]) -> y                                   design-independent pose regressors
  coef_jac(p) -> (c, dc/dp)                              design coefficients
  pose_mmax(y, c) -> m_max;  pose_mass_grad(y, c) -> (m_max, mrm, dm/dc, dmrm/dc)
plus a driver with the sample metric and its gradient:
  long long codesign_metric(const double* Q, long long n, const double* p,
                            double* median, double* grad_median, double* mean, double* grad_mean)
Q is n x (joints) row-major (rad); p the design vector (layout: `design_vector` in model.json).
The driver's prototype is in codesign_driver.h.
"""
from __future__ import annotations

import json
from pathlib import Path

import casadi as ca

from codesign.codegen import build as codegen
from codesign.codegen import drivers
from codesign.model.safety import safe_speed
from codesign.model.factored import FactoredModel

def export(model, region, out_dir, design=None, flags=codegen.DEFAULT_FLAGS, path_payload=None):
    """Generate, compile and copy the evaluators of `model` into out_dir. Returns the library path.
    path_payload: (m kg, I 3x3 kg m^2, c m) to also export the path's per-point functions
    (codesign.path.pointwise: path_point, path_point_jac, path_design, path_design_jac) with that
    payload, as a second library libcodesign_path.so."""
    F = FactoredModel(model)
    v = safe_speed(model.m_max, region, model.readings)
    pose_safety = ca.Function("pose_safety", [model.q, model.p], [model.m_max, v], ["q", "p"], ["m_max", "v_safe"])
    y, c, _, _ = F.pose_expressions
    pose_mmax = ca.Function("pose_mmax", [y, c], [F.pose_outputs["m_max"]], ["y", "c"], ["m_max"])
    funcs = [pose_safety, F.f_pose_data, F.f_coef_jac, pose_mmax, F.f_pose_mass_grad]
    name = "codesign_model"
    lib, _ = codegen.build_library(funcs, name, drivers.driver(name, metric=True), flags, out_dir)
    out = Path(out_dir)
    if path_payload is not None:
        # lazy: the path programs (+32 codesign modules), only for a [path] export
        from codesign.path.pointwise import PathFunctions
        codegen.build_library(PathFunctions(model, path_payload).functions, "codesign_path", "", flags, out_dir)
    info = {"library": f"lib{name}.so", "header": f"{name}.h", "functions": [f.name() for f in funcs],
            "driver": "codesign_metric", "design_vector": model.layout.names,
            "design": [float(x) for x in (design if design is not None else model.design())], "technologies": list(model.technologies),
            "wrist_delocalised": model.wrist_delocalised, "region": region.name, "readings": model.readings.as_dict(),
            "units": {"q": "rad", "m_max": "kg", "v_safe": "m/s", "p": "SI, see design_vector"}}
    if path_payload is not None:
        info["path_library"] = {"library": "libcodesign_path.so", "header": "codesign_path.h",
                                "functions": ["path_point", "path_point_jac", "path_design", "path_design_jac"],
                                "doc": "codesign.path.pointwise (docs/path.md)"}
    (out / "model.json").write_text(json.dumps(info, indent=2, allow_nan=False))
    (out / "codesign_driver.h").write_text(
        "/* Sample metric of the generated model (see model.json for the design vector). */\n"
        "#ifndef CODESIGN_DRIVER_H\n#define CODESIGN_DRIVER_H\n"
        "long long codesign_metric(const double* Q, long long n, const double* p, double* median,\n"
        "                          double* grad_median, double* mean, double* grad_mean);\n#endif\n")
    return out / f"lib{name}.so"
