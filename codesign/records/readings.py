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
        flag = _flag(self.payload_in_effective_mass)
        if flag is None:
            raise InputError(f"reading 'payload_in_effective_mass': expected true or false, "
                             f"got {self.payload_in_effective_mass!r}")
        object.__setattr__(self, "payload_in_effective_mass", flag)
        for name, choices in CHOICES.items():
            if getattr(self, name) not in choices:
                raise InputError(f"reading '{name}': expected one of {list(choices)}, got {getattr(self, name)!r}")
        for name in ("clutch_mass_exponent", "structure_mass_exponent"):
            v = getattr(self, name)
            # a mass law's exponent beyond 10 overflows (torque ratios to the power 1e308)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 or v > 10:
                raise InputError(f"reading '{name}': expected a number in [0, 10], got {v!r}")
        share = self.structure_share
        if isinstance(share, list):
            share = tuple(share)
            object.__setattr__(self, "structure_share", share)   # frozen: tuples stay hashable
        for v in (share if isinstance(share, tuple) else (share,)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0 < v <= 1):
                raise InputError(f"reading 'structure_share': expected a number in (0, 1] or a list of them "
                                 f"(one per link), got {self.structure_share!r}")
        if isinstance(share, tuple) and not share:
            raise InputError("reading 'structure_share': expected a number in (0, 1] or a non-empty list")
        k = self.calibration_actuator_mass_scale
        if isinstance(k, bool) or not isinstance(k, (int, float)) or not (0 < k <= 10):
            raise InputError(f"reading 'calibration_actuator_mass_scale': expected a number in (0, 10], got {k!r}")
        e = self.mechanical_efficiency
        if not isinstance(e, (int, float)) or not 0 < e <= 1:
            raise InputError(f"reading 'mechanical_efficiency': expected a number in (0, 1], got {e!r}")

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


def _flag(v):
    """A yes/no reading from TOML (true/false) or the command line (--set NAME=true): bool or None."""
    if isinstance(v, bool):
        return v
    if isinstance(v, str) and v.lower() in ("true", "yes", "on", "false", "no", "off"):
        return v.lower() in ("true", "yes", "on")
    if isinstance(v, (int, float)) and v in (0, 1):
        return bool(v)
    return None


DEFAULT_READINGS = Readings()
