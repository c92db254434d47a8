"""Outputs of `codesign calibrate`: result.json, targets.csv, parameters.csv, readings.toml.

Written as one unit (codesign.infra.transaction, as `solve`): the files go to a fresh folder
beside the output folder, swapped in whole once all are written, so a signal, a crash or a
full disk leaves the earlier calibration exactly as it was, and a new result never sits
beside files of another run. A failed fit writes result.json (status "failed", every start)
and nothing else: no readings file that could be mistaken for a calibration.
"""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd

from codesign.infra.atomic import atomic_write
from codesign.infra.transaction import output_transaction
from codesign.infra.provenance import versions
from codesign.records.catalogue import default_catalogue
from codesign.records.readings import DEFAULT_READINGS
from codesign.records.readings_file import readings_toml


def target_rows(problem, fit) -> pd.DataFrame:
    rows = []
    for k, (t, (v, detail)) in enumerate(zip(problem.targets, fit.values)):
        rows.append({"target": t.name, "quantity": t.quantity, "technologies": ",".join(dict.fromkeys(t.technologies)),
                     "at": t.at, "value": t.value, "sigma": t.sigma, "model": v, "residual": v - t.value,
                     "relative_residual": (v - t.value) / t.value, "normalised_residual": float(fit.residuals[k]),
                     "model_exact_median": detail.get("model_exact_median", v),
                     "ratio_opt": detail.get("ratio_opt", np.nan), "M_gm_kg": detail.get("M_gm_kg", np.nan),
                     "ratio_opt_exact_median": detail.get("ratio_opt_exact_median", np.nan),
                     "M_gm_reference_kg": detail.get("M_gm_reference_kg", np.nan)})
    return pd.DataFrame(rows)


def parameter_rows(problem, fit) -> pd.DataFrame:
    sd = np.sqrt(np.clip(np.diag(fit.covariance), 0, None))
    rows = []
    for k, f in enumerate(problem.free):
        th = float(fit.theta[k])
        tol = 1e-3 * (f.upper - f.lower)          # IPOPT stays inside the bounds by ~mu
        rows.append({"parameter": f.name, "value": th, "std": float(sd[k]), "lower": f.lower, "upper": f.upper,
                     "at_bound": bool(th <= f.lower + tol or th >= f.upper - tol), "start": f.start,
                     "prior_mean": f.prior_mean, "prior_sd": f.prior_sd})
    return pd.DataFrame(rows)


def fitted_overrides(fit) -> dict:
    """The readings that differ from the defaults (what readings.toml holds)."""
    d, base = fit.readings.as_dict(), DEFAULT_READINGS.as_dict()
    return {k: v for k, v in d.items() if v != base[k]}


OUTPUT_FILES = ("result.json", "targets.csv", "parameters.csv", "readings.toml")


def write(problem, fit, out_dir, command: str = "", option: str = "--out") -> dict:
    """Write the calibration's files into out_dir, replacing it whole (see the module doc);
    a folder holding other files than OUTPUT_FILES is refused (OutputError naming `option`)."""
    with output_transaction(out_dir, option, owned=OUTPUT_FILES) as stage:
        return _write(problem, fit, stage, command)


def _write(problem, fit, out: Path, command: str) -> dict:
    cat = problem.catalogue if problem.catalogue is not None else default_catalogue()
    res = {"status": fit.status, "name": problem.name, "problem": problem.path, "problem_sha256": problem.sha256,
           "command": command, "catalogue": {"sources": list(cat.sources), "key": cat.key},
           "settings": {"arm": problem.arm, "sample": {"n_raw": problem.sample.n_raw, "seed": problem.sample.seed,
                                                       "det_threshold": problem.sample.det_threshold},
                        "solver": dataclasses.asdict(problem.solver),
                        "free": [dataclasses.asdict(f) for f in problem.free],
                        "fixed_readings": problem.readings.as_dict()},
           "starts": [s.record() for s in fit.starts], "n_evaluations": fit.n_evaluations,
           "seconds": fit.seconds, "versions": versions()}
    if fit.status == "converged":
        T, P = target_rows(problem, fit), parameter_rows(problem, fit)
        res.update({"parameters": P.to_dict(orient="records"), "targets": T.to_dict(orient="records"),
                    "chi2": fit.chi2, "residual_variance_s2": fit.s2,
                    "covariance": fit.covariance.tolist(),
                    "jacobian_whitened": fit.jacobian.tolist(),
                    "singular_values_range_scaled": fit.singular_values.tolist(),
                    "readings": fit.readings.as_dict()})
        atomic_write(out / "targets.csv", T.to_csv(index=False))
        atomic_write(out / "parameters.csv", P.to_csv(index=False))
        comment = (f"codesign calibrate: fitted readings of {problem.name} ({Path(problem.path).name}, sha256 "
                   f"{problem.sha256[:12]})\n" + ", ".join(f"{r.parameter} = {r.value:.6g} +- {r.std:.2g}"
                                                          for r in P.itertuples()))
        atomic_write(out / "readings.toml", readings_toml(fitted_overrides(fit), comment))
    atomic_write(out / "result.json", json.dumps(_finite(res), indent=2, default=_json_default) + "\n")
    return res


def _finite(o):
    """NaN -> null, so result.json is strict JSON."""
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    if isinstance(o, float) and o != o:
        return None
    return o


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, tuple):
        return list(o)
    raise TypeError(type(o))
