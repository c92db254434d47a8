"""The readings chosen where the seed paper is ambiguous or contradicts itself.

Each field is one documented choice (docs/model.md, section "Readings"); the default is
the reading codesign argues for, the alternatives stay available because they change
results. Problem files override them under [parameters].
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from codesign.errors import InputError

CHOICES = {
    "hd_zeta_reading": ("thousands", "as_printed"),
    "overload_source": ("per_table", "table1", "table2"),
    "lambda_form": ("khatib", "as_printed"),
    "collision_model": ("iso_reduced_mass", "paper_eq1"),
    "torque_basis": ("indicated", "brake"),
    "contact": ("transient", "quasi_static"),
    "speed_cap": ("conventional", "all", "none"),
    "speed_envelope": ("no_load", "continuous_torque", "pose_torque"),
    "motion": ("translation", "min_norm"),
    "structure_model": ("cylinders", "published_tensors"),
    "reflected_mass": ("orientation_free", "orientation_held"),
}


@dataclass(frozen=True)
class Readings:
    # (a) HD motor torque-to-inertia printed "28.977" N m/(kg m^2): "thousands" reads it as
    # 28,977 (rotor 2.70/28977 = 9.3e-5 kg m^2, a frameless-motor value); "as_printed" keeps
    # 28.977 (rotor 0.093 kg m^2, a thousand times too large).
    hd_zeta_reading: str = "thousands"
    # (b) clutch torque-to-mass size-law exponent: Eq 31 fits 0.34 and Eq 33 is said to be
    # Eq 31 divided by itself, which keeps 0.34; Eq 33 prints 0.54.
    clutch_mass_exponent: float = 0.34
    # (c) OL_g differs between Table 1 (Gen3 2.00, HD 2.35) and Table 2 (2.3, 2.3).
    # "per_table": mass model uses Table 1, inertia model Table 2 (k was fitted with it).
    overload_source: str = "per_table"
    # (d) Eq 5/7 printed J A^-1 A J^T (= J J^T). "khatib": Lambda^-1 = J A^-1 J^T, as Eq 13.
    lambda_form: str = "khatib"
    # (e) collision model: ISO/TS 15066 reduced mass mu = (1/m_H + 1/m_R)^-1, or the paper's
    # Eq 1 effective mass m_R^2/(m_R + m_H).
    collision_model: str = "iso_reduced_mass"
    # (f) the torque T_a,ind each actuator is sized for: "indicated" takes the joint's rated
    # torque as T_a,ind; "brake" takes it as the brake torque, T_a,ind = T / efficiency (Eq 17).
    torque_basis: str = "indicated"
    mechanical_efficiency: float = 0.85
    # ISO/TS 15066 contact type for the force limit: transient (2x quasi-static) or quasi-static.
    contact: str = "transient"
    # Which joints the arm's own joint speed limit (UR5e 180 deg/s) caps, on top of the motor limit.
    speed_cap: str = "conventional"
    # Motor speed behind the joint speed limit, on the motor's torque-speed envelope
    # (codesign.model.speed_limits): "no_load" (max_speed), "continuous_torque" (the speed
    # up to which the motor still gives the continuous torque share 1/OL) or "pose_torque" (per
    # pose, the speed up to which it still gives the torque holding the arm and the task payload
    # against gravity at that pose, share min(1, |g_j(q)| / T_j)).
    speed_envelope: str = "no_load"
    # End-effector motion used for the reachable speed along the worst collision direction:
    # "translation" (pure translation, orientation held: qdot = J^-1 [u; 0] v) or
    # "min_norm" (least-squares joint rates for the translation, qdot = J_v^+ u v).
    motion: str = "translation"
    # Reach scaling: structure masses scale with (reach scale)^structure_mass_exponent.
    structure_mass_exponent: float = 1.0
    # Rotational inertia of the structure bodies: "cylinders" (the arm file's structure
    # cylinders, section 2.2) or "published_tensors" (the published link tensor minus the
    # calibration actuators' bodies, exactly; needs an arm file with link tensors).
    structure_model: str = "cylinders"
    # (g) the operational-space mass whose largest eigenvalue is m_max: "orientation_free" is
    # Eq 13's Lambda_v = (J_v A^-1 J_v^T)^-1 (the end effector may rotate in the collision);
    # "orientation_held" the translational 3x3 block of the full 6x6 Lambda(x) = J^-T A J^-1 of
    # Eq 4 (orientation held), as the paper's "eigenvector of Lambda(x)" may mean.
    reflected_mass: str = "orientation_free"
    # Share of each published link mass's residual (published mass minus the calibration
    # actuators it carries) that is structure: one number for every link or one per link, in
    # (0, 1]. 1 (default) = the published link masses are exact at the calibration design;
    # below 1 the arm is lighter than published by (1 - share) x residual.
    structure_share: float | tuple = 1.0
    # Scale on the calibration technology's actuator mass law (HD for the UR5e, at every
    # ratio), in (0, 10]: the published link masses stay exact at the calibration design, the
    # structure is what the scaled actuators leave (structure = published - scale x law).
    calibration_actuator_mass_scale: float = 1.0
    # The payload in the effective mass of the safe speed. ISO/TS 15066 Annex A (Eq A.4) takes the
    # robot's effective mass as m_R = M/2 + m_L, the payload m_L included; the paper's m_R is the
    # arm's reflected mass alone. False (default, the paper): m_R = m_max; True: m_R = m_max + m_L,
    # m_L the payload of the run ([task] payload_kg, else [constraints] payload_kg, or evaluate's
    # --payload-kg), exact for a point mass at the tool point (it adds m_L I to Lambda_v).
    payload_in_effective_mass: bool = False

    def __post_init__(self):
        for f in dataclasses.fields(self):     # frozen: the checked (and normalised) value set in place
            object.__setattr__(self, f.name, coerce(f.name, getattr(self, f.name)))

    def replace(self, **kw) -> "Readings":
        unknown = set(kw) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise InputError(f"unknown reading(s) {sorted(unknown)}; known: {sorted(self.as_dict())}")
        return dataclasses.replace(self, **kw)

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        if isinstance(d["structure_share"], tuple):
            d["structure_share"] = list(d["structure_share"])
        return d

    def structure_shares(self, n: int) -> tuple:
        """structure_share as one value per link (n links)."""
        s = self.structure_share
        if not isinstance(s, tuple):
            return (float(s),) * n
        if len(s) != n:
            raise InputError(f"reading 'structure_share': expected 1 or {n} values (one per link), got {len(s)}")
        return tuple(float(x) for x in s)


class ReadingError(InputError):
    """A reading's value that its rule refuses; `expected` says what the rule accepts."""

    def __init__(self, name, expected, value):
        super().__init__(f"reading '{name}': expected {expected}, got {value!r}")
        self.name, self.expected, self.value = name, expected, value


def _flag(v):
    """A yes/no reading from TOML (true/false) or the command line (--set NAME=true): bool or None."""
    if isinstance(v, bool):
        return v
    if isinstance(v, str) and v.lower() in ("true", "yes", "on", "false", "no", "off"):
        return v.lower() in ("true", "yes", "on")
    if isinstance(v, (int, float)) and v in (0, 1):
        return bool(v)
    return None


def _number(name, v, lo, hi, lo_open, words):
    """v as a float within (lo or [lo) .. hi], or ReadingError: finite, not a bool."""
    ok = (not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)
          and (v > lo if lo_open else v >= lo) and v <= hi)
    if not ok:
        raise ReadingError(name, words, v)
    return float(v)


# The numeric readings' admissible ranges: (low, high, low excluded, in words). Beyond them the
# model is not finite (a mass law's exponent beyond 10 overflows: torque ratios to the power 1e308).
NUMBER_RULES = {
    "clutch_mass_exponent": (0.0, 10.0, False, "a number in [0, 10]"),
    "structure_mass_exponent": (0.0, 10.0, False, "a number in [0, 10]"),
    "calibration_actuator_mass_scale": (0.0, 10.0, True, "a number in (0, 10]"),
    "mechanical_efficiency": (0.0, 1.0, True, "a number in (0, 1]"),
}
SHARE_WORDS = "a number in (0, 1] or a non-empty list of them (one per link)"


def coerce(name, value):
    """The value of reading `name` as Readings holds it (a choice's string, a bool, a float, the
    structure share's float or tuple), or ReadingError saying what the reading accepts. The one
    statement of every reading's rule: Readings, readings files, presets, problem files and
    --set all go through it."""
    if name in CHOICES:
        if not isinstance(value, str) or value not in CHOICES[name]:
            raise ReadingError(name, f"one of {list(CHOICES[name])}", value)
        return value
    if name == "payload_in_effective_mass":
        flag = _flag(value)
        if flag is None:
            raise ReadingError(name, "true or false", value)
        return flag
    if name in NUMBER_RULES:
        return _number(name, value, *NUMBER_RULES[name])
    if name == "structure_share":
        share = tuple(value) if isinstance(value, (list, tuple)) else value
        if isinstance(share, tuple):
            if not share:
                raise ReadingError(name, SHARE_WORDS, value)
            return tuple(_number(name, v, 0.0, 1.0, True, SHARE_WORDS) for v in share)
        return _number(name, share, 0.0, 1.0, True, SHARE_WORDS)
    raise ReadingError(name, "a known reading", value)


DEFAULT_READINGS = Readings()
