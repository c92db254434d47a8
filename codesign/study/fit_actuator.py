"""Fit the scaling-law parameters of an actuator technology to datasheet points.

A fit file names a base technology (its kind, motor and every parameter not fitted are
kept), the parameters to fit, and a few datasheet points of a real actuator family: gearing
ratio i (-), indicated torque T (N m), and any of mass (kg), output inertia (kg m^2) or rotor
inertia (kg m^2, motor side: the Eq 52/53 motor-or-clutch term divided by i^2). The model's
own laws (codesign.model.actuator_laws) are evaluated; the fit minimises the squared
relative residuals (model/datasheet - 1) by least squares over the logarithms of the
parameters (all are positive). Schema: docs/data-files.md, section "An actuator from a datasheet".
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codesign.errors import DataError
from codesign.model import actuator_laws as act
from codesign.records.fields import Fields, load_toml
from codesign.records.readings import DEFAULT_READINGS
from codesign.records.technologies import INERTIA_KEYS, MASS_KEYS, Technology

QUANTITIES = {"mass": "kg", "output_inertia": "kg m^2", "rotor_inertia": "kg m^2"}
# Parameters that are one quantity under two names, by kind: for a conventional actuator the gearbox's
# torque-to-mass is mass.tau_g_r_c in Eq 27 and inertia.tau_g in Eq 49 (docs/data-files.md section 3);
# fitting one sets the other.
TIED = {"conventional": (("mass.tau_g_r_c", "inertia.tau_g"),)}
FITTABLE = tuple(f"mass.{k}" for k in MASS_KEYS if k != "N") + tuple(f"inertia.{k}" for k in INERTIA_KEYS if k != "N")


@dataclass(frozen=True)
class Point:
    ratio: float
    torque: float
    values: dict          # quantity -> datasheet value


@dataclass(frozen=True)
class FitSpec:
    name: str
    description: str
    base: Technology
    fit: tuple
    points: tuple
    path: str
    motor: object = None      # the base technology's Motor record (written into the catalogue)


def load_fit_file(path, catalogue) -> FitSpec:
    path = Path(path)
    root = Fields(load_toml(path), path)
    af = root.sub("actuator")
    name = af.string("name")
    desc = af.string("description", "")
    base_name = af.string("base")
    try:
        base = catalogue.technology(base_name)
    except Exception as exc:
        raise DataError(path, "actuator.base", f"a technology of the catalogue [{exc}]", base_name) from None
    fit = af.raw("fit")
    if not (isinstance(fit, list) and fit and all(isinstance(k, str) for k in fit)):
        raise DataError(path, "actuator.fit", f"a non-empty list of parameter names ({', '.join(FITTABLE)})", fit)
    for k in fit:
        if k not in FITTABLE:
            raise DataError(path, "actuator.fit", f"parameter names among {', '.join(FITTABLE)}", k)
        sec, key = k.split(".")
        v = getattr(base, sec)[key]
        if not math.isfinite(v):
            raise DataError(path, "actuator.fit", f"parameters that are finite in the base technology "
                            f"({base.name}.{k} = inf: that stage is absent)", k)
    if len(set(fit)) != len(fit):
        raise DataError(path, "actuator.fit", "each parameter once", fit)
    for a, b in TIED.get(base.kind, ()):
        if a in fit and b in fit:
            raise DataError(path, "actuator.fit", f"one of {a} and {b}: for a {base.kind} actuator they are the "
                            f"same quantity (fitting one sets the other)", fit)
    af.reject_unknown()
    points = []
    for pf in root.table_list("points"):
        vals = {q: pf.number(q, positive=True) for q in QUANTITIES if pf.has(q)}
        if not vals:
            raise DataError(path, pf.prefix, f"at least one of {', '.join(QUANTITIES)}")
        points.append(Point(pf.number("ratio", positive=True), pf.number("torque", positive=True), vals))
        pf.reject_unknown()
    n_data = sum(len(p.values) for p in points)
    if n_data < len(fit):
        raise DataError(path, "points", f"at least as many datasheet values as fitted parameters ({len(fit)})",
                        f"{n_data} values")
    root.reject_unknown()
    motor = catalogue.motor_of(base) if base.motor is not None else None
    return FitSpec(name, desc, base, tuple(fit), tuple(points), str(path), motor)


def with_parameters(tech: Technology, names, values, name=None, description=None) -> Technology:
    """`tech` with the named parameters ('mass.KEY', 'inertia.KEY') set, and their tied twins (TIED) too."""
    mass, inertia = dict(tech.mass), dict(tech.inertia)
    tied = {**{a: b for a, b in TIED.get(tech.kind, ())}, **{b: a for a, b in TIED.get(tech.kind, ())}}
    for k, v in zip(names, values):
        for name_ in (k, tied.get(k)):
            if name_ is not None:
                sec, key = name_.split(".")
                (mass if sec == "mass" else inertia)[key] = float(v)
    return dataclasses.replace(tech, mass=mass, inertia=inertia, name=name or tech.name,
                               description=tech.description if description is None else description)


def predict(tech: Technology, point: Point, quantity: str, laws, readings=DEFAULT_READINGS) -> float:
    """Model value of one datasheet quantity (kg or kg m^2) at the point's ratio and torque."""
    if quantity == "mass":
        return float(act.actuator_mass(tech, point.ratio, point.torque, readings, laws))
    if quantity == "output_inertia":
        return float(act.output_inertia(tech, point.ratio, point.torque, readings, laws))
    no_gearing = dataclasses.replace(tech, inertia={**tech.inertia, "k": 0.0})
    return float(act.output_inertia(no_gearing, point.ratio, point.torque, readings, laws)) / point.ratio ** 2


def fit(spec: FitSpec, laws, readings=DEFAULT_READINGS) -> dict:
    """Least-squares fit; returns the fitted Technology, parameters, residuals and diagnostics."""
    # lazy: scipy.optimize ~0.5 s
    from scipy.optimize import least_squares
    rows = [(p, q, v) for p in spec.points for q, v in p.values.items()]
    x0 = np.log([getattr(spec.base, k.split(".")[0])[k.split(".")[1]] for k in spec.fit])

    def residuals(x):
        tech = with_parameters(spec.base, spec.fit, np.exp(x))
        return np.array([predict(tech, p, q, laws, readings) / v - 1.0 for p, q, v in rows])

    res = least_squares(residuals, x0, method="lm" if len(rows) > len(x0) else "trf", xtol=1e-15, ftol=1e-15,
                        gtol=1e-15, max_nfev=10000)
    values = np.exp(res.x)
    tech = with_parameters(spec.base, spec.fit, values, spec.name, spec.description or f"fitted from {spec.path}")
    J = res.jac
    sv = np.linalg.svd(J, compute_uv=False) if J.size else np.array([])
    rank = int(np.sum(sv > sv.max() * 1e-8)) if sv.size else 0
    r = residuals(res.x)
    tied = dict(TIED.get(spec.base.kind, ()))
    tied.update({b: a for a, b in TIED.get(spec.base.kind, ())})
    return {
        "technology": tech,
        "motor": spec.motor,
        "parameters": dict(zip(spec.fit, map(float, values))),
        "tied_parameters": {tied[k]: float(v) for k, v in zip(spec.fit, values) if k in tied},
        "points": [{"ratio": p.ratio, "torque_N_m": p.torque, "quantity": q, "unit": QUANTITIES[q],
                    "datasheet": v, "model": predict(tech, p, q, laws, readings), "relative_residual": float(e)}
                   for (p, q, v), e in zip(rows, r)],
        "rms_relative_residual": float(np.sqrt(np.mean(r ** 2))),
        "max_abs_relative_residual": float(np.max(np.abs(r))),
        "identifiable": rank == len(spec.fit),
        "jacobian_rank": rank,
        "status": res.message,
    }


def _toml_number(v) -> str:
    if isinstance(v, int):
        return str(v)
    return "inf" if math.isinf(v) else repr(float(v))


def technology_toml(tech: Technology, source: str = "", motor=None) -> str:
    """A user catalogue (schema of codesign/data/actuators.toml and motors.toml): the [technologies.NAME]
    table and, when `motor` (a Motor record) is given, that motor as [motors.<NAME>_motor], which the
    technology names: the file is self-contained (it loads alone over the packaged catalogue without
    replacing any packaged entry)."""
    out = []
    if source:
        out.append(f'source = "{source}"\n')
    motor_name = f"{tech.name}_motor" if motor is not None else tech.motor
    out += [f"[technologies.{tech.name}]", f'kind = "{tech.kind}"', f'description = "{tech.description}"']
    if motor_name is not None:
        out.append(f'motor = "{motor_name}"')
    out.append(f"[technologies.{tech.name}.mass]")
    out += [f"{k} = {_toml_number(tech.mass[k])}" for k in MASS_KEYS]
    out.append(f"[technologies.{tech.name}.inertia]")
    out += [f"{k} = {_toml_number(tech.inertia[k])}" for k in INERTIA_KEYS]
    if tech.zeta_thousands_ambiguous:
        out.append("zeta_ref_thousands_ambiguous = true")
    if motor is not None:
        out += ["", f"[motors.{motor_name}]                # a copy of {motor.name}, the base technology's motor",
                f'description = "{motor.description}"', f"max_speed = {_toml_number(motor.max_speed)}",
                f"base_speed = {_toml_number(motor.base_speed)}", f"max_power = {_toml_number(motor.max_power)}",
                f'source = "{motor.source}"', f"assumption = {'true' if motor.assumption else 'false'}"]
        if motor.note:
            out.append(f'note = "{motor.note}"')
    return "\n".join(out) + "\n"
