"""Motor torque-speed envelope: the share of the rated torque a motor gives at a speed.

From the motor records (codesign/data/motors.toml): full torque up to `base_speed` (the
end of the constant-torque region), then the voltage-limited line falling to zero torque
at `max_speed`: f(w) = min(1, (w_max - w) / (w_max - w_base)). Smooth in the NLP: the
minimum is a soft minimum, -s log(exp(-1/s) + exp(-line/s)), s = SOFTNESS (never above
the exact minimum, by at most s log 2). The motor speed of joint j at joint rate w_j is
r_p i_j w_j (MR: the clutch input turns with the motor over the pre-clutch ratio r_p;
conventional: r_p = 1), as in codesign.model.speed_limits.
"""
from __future__ import annotations

import casadi as ca

SOFTNESS = 0.01


def torque_fraction(motor, w_motor, softness=SOFTNESS):
    """Share (-) of the rated torque available at motor speed w_motor (rad/s; float or SX)."""
    line = (motor.max_speed - w_motor) / (motor.max_speed - motor.base_speed)
    if softness == 0:
        return ca.fmin(1.0, line) if isinstance(line, (ca.SX, ca.MX)) else min(1.0, line)
    s = softness
    # -s log(exp(-1/s) + exp(-line/s)), written so that no exponential overflows far past max_speed
    return ca.fmin(1.0, line) - s * ca.log1p(ca.exp(-ca.fabs(1.0 - line) / s))


def motor_speed(tech, ratio, joint_rate):
    """Motor speed (rad/s) of a joint of technology tech at gearing ratio i and joint rate (rad/s)."""
    return tech.pre_clutch_ratio * ratio * joint_rate


def speed_at_fraction(motor, fraction):
    """Motor speed (rad/s) up to which the envelope still gives `fraction` (in [0, 1], float or
    SX) of the rated torque: the exact inverse of the voltage-limited line, w_max - f (w_max - w_base).
    fraction 0 gives the no-load speed max_speed; 1 the base speed."""
    return motor.max_speed - fraction * (motor.max_speed - motor.base_speed)
