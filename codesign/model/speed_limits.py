"""Joint speed limits (rad/s) from the motors.

Joint speed limit of an MR actuator: motor maximum speed / (pre-clutch ratio r_p x i);
of a conventional actuator: motor maximum speed / i. A conventional (HD) joint is further
capped by the arm's own joint speed limit (UR5e: 180 deg/s), reading `speed_cap`.

The motor speed used is read on the motor's torque-speed envelope (codesign.model.motor_envelope),
reading `speed_envelope`: "no_load" (default) takes the no-load speed max_speed, where the
envelope's torque is zero; "continuous_torque" takes the speed up to which the envelope still
gives the actuator's continuous share 1/OL_j of its rated torque (OL_j = max(OL_m, OL_g), the
torque that holds a payload still), i.e. the joint keeps its continuous torque at that speed.
Neither reads the torque a pose actually needs (it varies over poses and with the design):
that is the task's peak-torque-at-speed requirement (codesign.solve.task_constraints).
"""
from __future__ import annotations

from ..records.catalogue import default_catalogue


def joint_speed_limit(tech, ratio, arm_cap, speed_cap="conventional", catalogue=None, speed_envelope="no_load"):
    """Largest joint speed (rad/s) at gearing ratio i (float or CasADi symbol).

    speed_cap: "conventional" caps conventional actuators at the arm's joint limit
    arm_cap (rad/s), "all" caps every joint, "none" caps none. speed_envelope: "no_load"
    (motor max_speed) or "continuous_torque" (envelope speed at the continuous torque share).
    """
    import casadi as ca
    from .motor_envelope import speed_at_fraction
    motor = (catalogue or default_catalogue()).motor_of(tech)
    r_p = tech.mass["r_p"] if tech.is_mr else 1.0
    if speed_envelope == "no_load":
        w_motor = motor.max_speed
    elif speed_envelope == "continuous_torque":
        w_motor = speed_at_fraction(motor, 1.0 / max(tech.mass["OL_m"], tech.mass["OL_g"]))
    else:
        from ..errors import InputError
        raise InputError(f"speed_envelope: expected 'no_load' or 'continuous_torque', got {speed_envelope!r}")
    w = w_motor / (r_p * ratio)
    if speed_cap == "all" or (speed_cap == "conventional" and not tech.is_mr):
        w = ca.fmin(w, arm_cap) if isinstance(w, (ca.SX, ca.MX)) else min(w, arm_cap)
    return w
