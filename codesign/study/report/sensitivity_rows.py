"""The rows of the sensitivity study (readings and uncertain modelling choices) and the model
signature that tells whether a row changes a technology's reflected-mass model at all."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from codesign.metric.sampling import DEG, SampleSpec
from codesign.model import actuator_laws as act
from codesign.model.arm_model import calibrate
from codesign.records.arm import load_arm
from codesign.records.catalogue import default_catalogue
from codesign.records.readings import Readings
from codesign.study.report.grids import ARM


@dataclass(frozen=True)
class SensitivityRow:
    name: str
    assumption: str
    readings: tuple = ()               # sorted (name, value) pairs
    sample: SampleSpec | None = None   # None: the report's sample
    reach: float | None = None         # m; None: the arm's own
    baseline: str = "default"


def sensitivity_rows(spec: SampleSpec, reach: float = 0.6):
    """The assumptions varied in the sensitivity table (docs/model.md section 2, workspace.md 1)."""
    replace = dataclasses.replace
    r345 = ((0.0, 90 * DEG), (-90 * DEG, 90 * DEG), (-90 * DEG, 90 * DEG), (-90 * DEG, 90 * DEG))
    return [
        SensitivityRow("default", "default readings and sample"),
        SensitivityRow("hd_zeta_as_printed", "(a) HD motor torque-to-inertia as printed (28.977)",
                       (("hd_zeta_reading", "as_printed"),)),
        SensitivityRow("clutch_exponent_0.54", "(b) clutch size-law exponent 0.54 (Eq 33 as printed)",
                       (("clutch_mass_exponent", 0.54),)),
        SensitivityRow("overload_table1", "(c) gearing overload OL_g from Table 1 in both models",
                       (("overload_source", "table1"),)),
        SensitivityRow("overload_table2", "(c) gearing overload OL_g from Table 2 in both models",
                       (("overload_source", "table2"),)),
        SensitivityRow("torque_brake", "(f) rated torque is the brake torque, T_a,ind = T/0.85 "
                       "(mass moves from structure to actuators in the calibration)",
                       (("torque_basis", "brake"),)),
        # the unknowns of the calibration (docs/calibration.md): how much of each published link mass
        # is structure, how heavy the HD 100:1 calibration actuators are, and which operational-space
        # mass the paper's "eigenvector of Lambda(x)" means
        SensitivityRow("structure_share_0.3", "structure is 30 % of each link's published mass beyond its HD "
                       "actuators (the paper preset's fitted share is about 0.3)", (("structure_share", 0.3),)),
        SensitivityRow("structure_share_0.7", "structure is 70 % of each link's published mass beyond its HD "
                       "actuators", (("structure_share", 0.7),)),
        SensitivityRow("calibration_actuator_mass_0.8", "HD 100:1 calibration actuators 0.8 x their law's mass "
                       "(more of the published mass is structure)", (("calibration_actuator_mass_scale", 0.8),)),
        SensitivityRow("calibration_actuator_mass_1.2", "HD 100:1 calibration actuators 1.2 x their law's mass",
                       (("calibration_actuator_mass_scale", 1.2),)),
        SensitivityRow("reflected_mass_orientation_held", "(g) reflected mass from the translational block of the "
                       "6x6 Lambda(x) (orientation held) instead of Eq 13's Lambda_v",
                       (("reflected_mass", "orientation_held"),)),
        SensitivityRow("collision_paper_eq1", "(e) collision model: the paper's Eq 1", (("collision_model", "paper_eq1"),)),
        SensitivityRow("contact_quasi_static", "ISO/TS 15066 quasi-static contact limits", (("contact", "quasi_static"),)),
        SensitivityRow("det_threshold_0.001", "pose filter |det J| >= 0.001 m^3", sample=replace(spec, det_threshold=0.001)),
        SensitivityRow("det_threshold_0.02", "pose filter |det J| >= 0.02 m^3", sample=replace(spec, det_threshold=0.02)),
        SensitivityRow("joints345_90deg", "joints 3-5 sampled in [-90, 90] deg instead of full turns",
                       sample=replace(spec, ranges=r345)),
        SensitivityRow(f"reach{reach:g}_exponent1", f"reach {reach:g} m, structure mass ~ s^1 (same cross-sections); "
                       f"against the default 0.85 m arm this row shows the effect of the reach itself",
                       reach=reach),
        SensitivityRow(f"reach{reach:g}_exponent3", f"reach {reach:g} m, structure mass ~ s^3 (geometric similarity)",
                       (("structure_mass_exponent", 3.0),), reach=reach, baseline=f"reach{reach:g}_exponent1"),
    ]


def model_signature(tech, readings: dict, reach=None):
    """Numbers that determine the reflected-mass model of one technology under some readings:
    the structure calibration (HD 100:1 housings), the actuator mass and output inertia laws
    at rated torques over ratios 1-400, the Lambda form, the reflected-mass reading and, off the arm's reach, the
    structure-mass exponent. Equal signatures give the same m_max at every pose."""
    R = Readings().replace(**readings)
    arm = load_arm(ARM)
    cat = default_catalogue()
    cal = calibrate(arm, R, cat)
    sig = [cal.masses, cal.coms, cal.reference_actuator_masses, R.lambda_form, R.reflected_mass,
           R.structure_mass_exponent if reach is not None else None]
    tt = cat.get(tech)
    for T in sorted(set(arm.rated_torques)):
        Ti = act.indicated_torque(T, R)
        for i in np.geomspace(1.0, 400.0, 13):
            sig.append((float(act.actuator_mass(tt, float(i), Ti, R, cat.laws)),
                        float(act.output_inertia(tt, float(i), Ti, R, cat.laws))))
    return repr(sig)
