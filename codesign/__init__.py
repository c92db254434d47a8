"""codesign: symbolic co-design of collaborative robot actuation for ISO/TS 15066 safety.

All quantities are SI (m, kg, s, rad, N, N m, kg m^2) unless a name says otherwise.
The public API (docs/api.md) is importable from here; heavy modules load on first use.
"""
import importlib

from codesign.errors import CodesignError, DataError, InputError  # noqa: F401

__version__ = "0.2.0"

# name -> module that defines it (PEP 562 lazy attributes: `import codesign` stays cheap)
_API = {
    "evaluate": "codesign.metric.workspace",
    "ArmModel": "codesign.model.arm_model",
    "SampleSpec": "codesign.metric.sampling",
    "Readings": "codesign.records.readings",
    "default_catalogue": "codesign.records.catalogue",
    "load_problem": "codesign.problem.loader",
    "solve": "codesign.solve.multistart",
    "write_result": "codesign.solve.outputs",
    "SolveResult": "codesign.solve.result",
    "grid": "codesign.study.sweep",
    "run_sweep": "codesign.study.sweep",
    "export": "codesign.codegen.export",
    "METRICS": "codesign.metric.registry",
    "evaluate_path": "codesign.path.cycle",
    "DesignPoint": "codesign.records.design_point",
    "Setup": "codesign.records.design_point",
    "Payload": "codesign.records.design_point",
    "GridShared": "codesign.study.sweep",
}

__all__ = ["CodesignError", "DataError", "InputError", "__version__", *_API]


def __getattr__(name):
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'codesign' has no attribute {name!r}")
