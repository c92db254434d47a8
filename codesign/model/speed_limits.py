"""Joint speed limits (rad/s) from the motors.

Joint speed limit of an MR actuator: motor maximum speed / (pre-clutch ratio r_p x i);
of a conventional actuator: motor maximum speed / i. A conventional (HD) joint is further
capped by the arm's own joint speed limit (UR5e: 180 deg/s), reading `speed_cap`.
"""
from __future__ import annotations

from ..records.catalogue import default_catalogue


def joint_speed_limit(tech, ratio, arm_cap, speed_cap="conventional", catalogue=None):
    """Largest joint speed (rad/s) at gearing ratio i (float or CasADi symbol).

    speed_cap: "conventional" caps conventional actuators at the arm's joint limit
    arm_cap (rad/s), "all" caps every joint, "none" caps none.
    """
    import casadi as ca
    motor = (catalogue or default_catalogue()).motor_of(tech)
    r_p = tech.mass["r_p"] if tech.is_mr else 1.0
    w = motor.max_speed / (r_p * ratio)
    if speed_cap == "all" or (speed_cap == "conventional" and not tech.is_mr):
        w = ca.fmin(w, arm_cap) if isinstance(w, (ca.SX, ca.MX)) else min(w, arm_cap)
    return w
