"""Generate the C evaluators of one model and call the compiled library from Python.

Run: python examples/export_c.py [OUT_DIR]
The same library (and its header) can be linked from C: see OUT_DIR/model.json.
"""
import ctypes
import sys
import tempfile

import numpy as np

import codesign

out = sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="codesign-c-")
model = codesign.ArmModel(technologies="gen2")
design = model.design(ratio=100)
lib_path = codesign.export(model, model.catalogue.region("hands_and_fingers"), out, design)
lib = ctypes.CDLL(str(lib_path))

# Median and mean maximal reflected mass (kg) over a few poses, with gradients wrt the design.
q = np.ascontiguousarray(np.random.default_rng(0).uniform(-1.5, 1.5, (200, model.n)))
q[:, 0] = q[:, -1] = 0.0
D = ctypes.POINTER(ctypes.c_double)
med, mean = ctypes.c_double(), ctypes.c_double()
g_med, g_mean = np.zeros(model.layout.size), np.zeros(model.layout.size)
lib.codesign_metric.restype = ctypes.c_longlong
lib.codesign_metric(q.ctypes.data_as(D), ctypes.c_longlong(len(q)), design.ctypes.data_as(D), ctypes.byref(med),
                    g_med.ctypes.data_as(D), ctypes.byref(mean), g_mean.ctypes.data_as(D))
direct = np.array([float(model.f_m_max(qi, design)) for qi in q])
print(f"C median {med.value:.6f} kg (Python {np.median(direct):.6f}), mean {mean.value:.6f} kg")
assert abs(med.value - np.median(direct)) < 1e-9 * med.value
print(f"d median / d gear_ratio_2 = {g_med[1]:.3e} kg per unit ratio; library {lib_path}")
