"""Joint speed limits (rad/s) from the motors.

Joint speed limit of an MR actuator: motor speed / (pre-clutch ratio r_p x i);
of a conventional actuator: motor speed / i. A conventional (HD) joint is further
capped by the arm's own joint speed limit (UR5e: 180 deg/s), reading `speed_cap`.

The motor speed used is read on the motor's torque-speed envelope (codesign.model.motor_envelope),
reading `speed_envelope`: "no_load" (default) takes the no-load speed max_speed, where the
envelope's torque is zero; "continuous_torque" takes the speed up to which the envelope still
gives the actuator's continuous share 1/OL_j of its rated torque (OL_j = max(OL_m, OL_g), the
torque that holds a payload still), i.e. the joint keeps its continuous torque at that speed;
"pose_torque" takes, per pose, the speed up to which the envelope still gives the share of the
rated torque T_j that holds the arm (and the task payload) against gravity at that pose,
f_j(q, p) = min(1, |g_j(q, p)| / T_j) (`pose_torque_fraction`). The per-pose share comes from
the caller (the workspace evaluator's speed program), as the `fraction` argument.

pose_torque is clamped at f = 1: a pose whose gravity torque exceeds the rated torque is
counted at the base speed (the envelope cannot give more than the rated torque; that the
joint can hold the pose at all is the task's continuous-torque rows' job,
codesign.solve.task_constraints). Velocity-dependent torques (Coriolis, centrifugal) and the
acceleration torque are not included: the share is the static holding torque only.
Except under pose_torque none reads the torque a pose actually needs (it varies over poses and
with the design): that is the task's peak-torque-at-speed requirement.

The motor records come from the caller's catalogue (an ArmModel's own, `model.catalogue`):
nothing here reads the packaged records.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import InputError
from .linalg import smooth_abs
from .motor_envelope import speed_at_fraction


def pose_torque_fraction(gravity, torque):
    """Share (-) of the rated torque torque (N m, > 0) that holds a gravity torque gravity (N m;
    float or SX): min(1, sqrt(gravity^2 + delta^2) / torque), delta = linalg.SMOOTH_N_M (differentiable
    at gravity = 0). Clamped at 1 (a pose the joint cannot hold is counted at the base speed)."""
    share = smooth_abs(gravity) / torque
    return ca.fmin(1.0, share) if isinstance(share, (ca.SX, ca.MX)) else min(1.0, float(share))


def joint_speed_limit(tech, ratio, arm_cap, speed_cap="conventional", *, catalogue, speed_envelope="no_load",
                      fraction=None):
    """Largest joint speed (rad/s) of a Technology record at gearing ratio i (float or CasADi symbol).

    speed_cap: "conventional" caps conventional actuators at the arm's joint limit arm_cap
    (rad/s), "all" caps every joint, "none" caps none. catalogue: the Catalogue that holds tech's
    motor (keyword, required: the caller's records, never the packaged ones by default). speed_envelope: "no_load"
    (motor max_speed), "continuous_torque" (envelope speed at the continuous torque share) or
    "pose_torque" (envelope speed at the share `fraction`, in [0, 1], float or SX: the pose's
    pose_torque_fraction; required for pose_torque, ignored otherwise).
    """
    motor = catalogue.motor_of(tech)
    r_p = tech.pre_clutch_ratio
    if speed_envelope == "no_load":
        w_motor = motor.max_speed
    elif speed_envelope == "continuous_torque":
        w_motor = speed_at_fraction(motor, 1.0 / max(tech.mass["OL_m"], tech.mass["OL_g"]))
    elif speed_envelope == "pose_torque":
        if fraction is None:
            raise InputError("speed_envelope 'pose_torque': the joint speed limit depends on the pose; it needs the "
                             "pose's torque share (fraction): use pose_speed_limits, or 'no_load' or "
                             "'continuous_torque' here")
        w_motor = speed_at_fraction(motor, fraction)
    else:
        raise InputError(f"speed_envelope: expected 'no_load', 'continuous_torque' or 'pose_torque', "
                         f"got {speed_envelope!r}")
    w = w_motor / (r_p * ratio)
    if speed_cap == "all" or (speed_cap == "conventional" and not tech.is_mr):
        w = ca.fmin(w, arm_cap) if isinstance(w, (ca.SX, ca.MX)) else min(w, arm_cap)
    return w


def joint_speed_limits(model, speed_envelope=None, fractions=None):
    """Joint speed limits (rad/s, SX in model.p) of every joint of an ArmModel, joint_speed_limit
    with the model's technologies, ratios, arm caps, catalogue and readings; speed_envelope
    overrides the reading; fractions (one per joint) are pose_torque's torque shares."""
    ratios = model.layout.split(model.p)[0]
    env = speed_envelope or model.readings.speed_envelope
    return ca.vertcat(*[joint_speed_limit(t, ratios[j], model.arm.joints[j].max_speed, model.readings.speed_cap,
                                          catalogue=model.catalogue, speed_envelope=env,
                                          fraction=None if fractions is None else fractions[j])
                        for j, t in enumerate(model.technology_records)])


def pose_speed_limits(model, payload_kg=0.0, payload_com=None):
    """Joint speed limits (rad/s, SX in model.q and model.p) of the reading speed_envelope =
    "pose_torque": joint j's motor speed is where the envelope still gives the share
    min(1, |g_j(q, p)| / T_j) of its rated torque T_j (N m), g the gravity torques (N m) of the
    arm and a payload (kg, centre at payload_com, m, flange axes from the tool point; None: the
    tool point). Static: no velocity or acceleration torques."""
    g = model.gravity_vector(payload_kg, payload_com=payload_com)
    torques = model.layout.split(model.p)[1]
    return joint_speed_limits(model, "pose_torque", [pose_torque_fraction(g[j], torques[j]) for j in range(model.n)])


def capped_joints(model, p) -> list:
    """capped_joints_of for an ArmModel at the numeric design p."""
    ratios = np.asarray(model.layout.split(np.asarray(p, dtype=float))[0], dtype=float).ravel()
    return capped_joints_of(model.arm, model.technology_records, ratios, model.readings, model.catalogue)


def capped_joints_of(arm, techs, ratios, readings, catalogue) -> list:
    """Joints where the arm's own joint speed cap, not the motor, sets the joint speed limit
    (arm: ArmData; techs: Technology records; ratios: one per joint, -): [(joint numbered from 1,
    technology, motor's joint speed rad/s, cap rad/s)], the motor's joint speed read at the reading's
    envelope (no-load under pose_torque, its largest). There the motor's speed has no effect on the
    results; the reading speed_cap = "none" lifts the cap per run."""
    env = "no_load" if readings.speed_envelope == "pose_torque" else readings.speed_envelope
    out = []
    for j, tech in enumerate(techs):
        cap = float(arm.joints[j].max_speed)
        if not (readings.speed_cap == "all" or (readings.speed_cap == "conventional" and not tech.is_mr)):
            continue
        w = float(joint_speed_limit(tech, float(ratios[j]), cap, "none", catalogue=catalogue, speed_envelope=env))
        if w > cap:
            out.append((j + 1, tech.name, w, cap))
    return out


def cap_warning(capped) -> str | None:
    """One sentence for capped_joints' list, or None when no cap governs."""
    if not capped:
        return None
    groups = {}
    for j, t, w, c in capped:                     # joints with the same numbers said once
        groups.setdefault(f"{t}: motor {w:.3g} rad/s at this ratio, cap {c:.3g} rad/s", []).append(str(j))
    joints = "; ".join(f"{', '.join(js)} ({what})" for what, js in groups.items())
    return (f"the arm's joint speed cap, not the motor, sets the speed limit of joint(s) {joints}: the motor's "
            f"speed has no effect there; --set speed_cap=none lifts the cap for a run (reading speed_cap)")
