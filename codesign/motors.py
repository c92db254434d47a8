"""Motor data and joint speed limits (rad/s).

Joint speed limit of an MR actuator: motor maximum speed / (pre-clutch ratio r_p x i);
of a conventional actuator: motor maximum speed / i. A conventional (HD) joint is further
capped by the arm's own joint speed limit (UR5e: 180 deg/s), reading `speed_cap`.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from .datafiles import Fields, load_toml, package_data_path
from .errors import DataError, InputError


@dataclass(frozen=True)
class Motor:
    name: str
    description: str
    max_speed: float      # rad/s
    base_speed: float     # rad/s
    max_power: float      # W
    source: str
    assumption: bool
    note: str


def load_motors(path: str | Path | None = None) -> dict:
    path = Path(path) if path is not None else package_data_path("motors.toml")
    root = Fields(load_toml(path), path)
    out = {}
    mf = root.sub("motors")
    for name in mf.table:
        f = mf.sub(name)
        m = Motor(name, f.string("description", ""), f.number("max_speed", positive=True),
                  f.number("base_speed", positive=True), f.number("max_power", positive=True),
                  f.string("source"), f.boolean("assumption", False), f.string("note", ""))
        if m.base_speed > m.max_speed:
            raise DataError(path, f"motors.{name}.base_speed", f"<= max_speed ({m.max_speed})", m.base_speed)
        f.reject_unknown()
        out[name] = m
    root.reject_unknown()
    return out


@lru_cache(maxsize=1)
def default_motors() -> dict:
    return load_motors()


def motor_of(tech) -> Motor:
    motors = default_motors()
    if tech.motor is None or tech.motor not in motors:
        raise InputError(f"technology {tech.name!r}: motor {tech.motor!r} is not in the motor data "
                         f"(known: {', '.join(sorted(motors))})")
    return motors[tech.motor]


def joint_speed_limit(tech, ratio, arm_cap, speed_cap="conventional"):
    """Largest joint speed (rad/s) at gearing ratio i (float or CasADi symbol).

    speed_cap: "conventional" caps conventional actuators at the arm's joint limit
    arm_cap (rad/s), "all" caps every joint, "none" caps none.
    """
    import casadi as ca
    motor = motor_of(tech)
    r_p = tech.mass["r_p"] if tech.is_mr else 1.0
    w = motor.max_speed / (r_p * ratio)
    if speed_cap == "all" or (speed_cap == "conventional" and not tech.is_mr):
        w = ca.fmin(w, arm_cap) if isinstance(w, (ca.SX, ca.MX)) else min(w, arm_cap)
    return w
