"""The `[task]` section of a problem file: what the arm must do, instead of bounds on its design.

Fields (SI; schema in docs/problems.md): the payload (kg, and optionally its principal
inertia, kg m^2, about its centre, flange axes, and its centre's offset from the tool point,
m, flange axes), the reach the arm
must keep (m), the end-effector acceleration (m/s^2) and speed (m/s) the actuators must
deliver in every direction with the payload, and the task poses where they must (joint
angles in deg, or `n_poses` poses of their own seeded draw over the problem's sample
ranges, independent of the sample size), and the share of the task poses where each
requirement must hold. The NLP rows built from it are codesign.solve.task_constraints.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from codesign.errors import DataError
from codesign.records import quantities
from codesign.records.arm import load_arm

DEFAULT_TASK_POSES = 32
DEFAULT_SHARE = 0.95


@dataclass(frozen=True)
class Task:
    payload_kg: float
    payload_inertia_kg_m2: tuple       # principal moments (Ixx, Iyy, Izz) about the payload centre, flange axes
    payload_com_m: tuple               # payload centre from the tool point (m, flange axes)
    reach_m: float | None              # the reach variable's lower bound (a fixed reach must be at least this)
    acceleration_m_s2: float           # in every direction, at every task pose (0: gravity only)
    speed_m_s: float | None            # in every direction, at every task pose, under the joint speed limits
    poses_rad: tuple | None            # declared task poses (rad), or None: n_poses of their own draw
    n_poses: int
    share: float = DEFAULT_SHARE       # share of the task poses where each joint's requirement holds (0, 1]


def _number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def parse_task(root, path, n: int) -> Task | None:
    """The validated [task] table of a problem file (root: its Fields), or None if absent."""
    if not root.has("task"):
        root.used.add("task")
        return None
    tf = root.sub("task")
    payload = _requirement(tf, path, "payload_kg", 0.0)
    inertia = tf.raw("payload_inertia_kg_m2", [0.0, 0.0, 0.0])
    if not (isinstance(inertia, list) and len(inertia) == 3 and all(_number(x) and x >= 0 for x in inertia)):
        raise DataError(path, "task.payload_inertia_kg_m2", "3 principal moments >= 0 (kg m^2, flange axes)",
                        inertia)
    com = tf.raw("payload_com_m", [0.0, 0.0, 0.0])
    if not (isinstance(com, list) and len(com) == 3 and all(_number(x) and abs(x) <= 10 for x in com)):
        raise DataError(path, "task.payload_com_m", "3 finite numbers (m, flange axes, |x| <= 10): the payload "
                        "centre's offset from the tool point", com)
    reach = _requirement(tf, path, "reach_m", None)
    acc = _requirement(tf, path, "acceleration_m_s2", 0.0)
    speed = _requirement(tf, path, "speed_m_s", None)
    n_poses = tf.number("n_poses", DEFAULT_TASK_POSES, integer=True)
    if n_poses < 1:
        raise DataError(path, "task.n_poses", "an integer >= 1", n_poses)
    share = tf.number("share", DEFAULT_SHARE)
    if not 0 < share <= 1:
        raise DataError(path, "task.share", "a number in (0, 1] (share of the task poses)", share)
    poses = None
    if tf.has("poses_deg"):
        val = tf.raw("poses_deg")
        if not (isinstance(val, list) and val):
            raise DataError(path, "task.poses_deg", f"a non-empty list of poses, each {n} joint angles (deg)", val)
        poses = []
        for k, q in enumerate(val):
            if not (isinstance(q, list) and len(q) == n and all(_number(x) for x in q)):
                raise DataError(path, f"task.poses_deg[{k}]", f"{n} finite joint angles (deg)", q)
            poses.append(tuple(math.radians(x) for x in q))
        poses = tuple(poses)
    tf.reject_unknown()
    return Task(float(payload), tuple(float(x) for x in inertia), tuple(float(x) for x in com), reach, float(acc),
                speed, poses, int(n_poses), float(share))


REQUIREMENTS = ("payload_kg", "acceleration_m_s2", "speed_m_s", "reach_m")   # the scalar requirements


def _requirement(tf, path, name, default):
    """A scalar requirement of [task], checked by codesign.records.quantities (as on the command line)."""
    if not tf.has(name):
        return default
    return quantities.check(name, tf.raw(name), source=path, field=f"task.{name}")


def check_requirement(name, value, variables, fixed, arm, option=None, source=None) -> float:
    """One value of the [task] requirement `name`, for this problem's design: its range
    (codesign.records.quantities) and, for reach_m, at most the reach the design can have
    (variables.reach.upper, or the fixed reach of the arm). The error names `option` (a
    command line value) or the file `source` and field task.NAME. Returns the value (SI)."""
    where = dict(option=option, source=source, field=f"task.{name}")
    x = quantities.check(name, value, **where)
    if name == "reach_m":
        v = next((v for v in variables if v.name == "reach"), None)
        if v is not None and x > v.upper[0]:
            quantities.fail(f"at most variables.reach.upper = {v.upper[0]:g} m", value, **where)
        if v is None:
            reach = fixed.get("reach", None) or load_arm(arm).reach
            if reach < x:
                quantities.fail(f"at most the fixed reach {reach:g} m (or make reach a variable)", value, **where)
    return x
