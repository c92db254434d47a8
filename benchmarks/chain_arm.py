"""A synthetic serial arm of N revolute joints (default 10), written as a URDF and a placement file,
for benchmarks that need more design variables than the UR e-series' 14 (10 ratios, 10 torques
and the reach: 21).

The chain: joint 1 turns about the vertical at height H; then pitch and roll joints alternate
(modified DH: a pitch joint is twisted -90 deg with no offset, a roll joint +90 deg and L along
its own axis), so each pitch link is a tube of length L (2 kg) and each roll link a short hub
(0.6 kg); the flange sits TOOL beyond the last (pitch) joint. At q = 0 the arm stands straight
up; its reach is 4 L + TOOL. Rated torques: 150 N m on joints 1-4, 60 on 5-7, 28 on 8-10; speed
limits 3.14 rad/s. The gravity-torque reference poses stretch the arm out horizontally, then
turn each roll joint and bend the next pitch joint by 90 deg, so every joint but the first holds a
torque. Housings: on each joint axis at the joint origin, in the parent link (UR-like sizes by
torque). The inertials are the structure and the actuators come on top (`structure =
"add_actuators"`, docs/data-files.md section 7).

    python benchmarks/chain_arm.py DIR       # writes DIR/chain10.urdf and DIR/chain10.toml
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

N, L, H, TOOL = 10, 0.2, 0.2, 0.1        # joints; m: pitch link, base height, flange offset
HALF = round(math.pi / 2, 12)


def _origin(k: int):
    """(xyz (m), roll angle (rad)) of joint k's origin in its parent link's frame."""
    if k == 1:
        return (0.0, 0.0, H), 0.0
    if k % 2 == 0:                       # pitch: Rx(-90 deg)
        return (0.0, 0.0, 0.0), -math.pi / 2
    return (0.0, -L, 0.0), math.pi / 2   # roll: Rx(+90 deg) Tz(L) = translation (0, -L, 0)


def _rated(k: int) -> float:
    return 150.0 if k <= 4 else (60.0 if k <= 7 else 28.0)


def urdf(n: int = N) -> str:
    out = ['<?xml version="1.0"?>', f'<robot name="chain{n}">', '  <link name="base"/>']
    for k in range(1, n + 1):
        pitch = k % 2 == 0
        length = (L if k < n else TOOL) if pitch else 0.06
        m, r = ((2.0 if k < n else 0.6) if pitch else 0.6), 0.04
        across, along = m * (3 * r * r + length * length) / 12, m * r * r / 2      # a solid cylinder
        if pitch:                        # the tube runs along -y of the pitch link's frame
            com, inertia = f"0 {-length / 2:.4f} 0", f'ixx="{across:.6f}" iyy="{along:.6f}" izz="{across:.6f}"'
        else:
            com, inertia = "0 0 0", f'ixx="{across:.6f}" iyy="{across:.6f}" izz="{along:.6f}"'
        out.append(f'  <link name="l{k}"><inertial><origin xyz="{com}" rpy="0 0 0"/><mass value="{m}"/>'
                   f'<inertia {inertia} ixy="0" ixz="0" iyz="0"/></inertial></link>')
        (x, y, z), roll = _origin(k)
        out.append(f'  <joint name="j{k}" type="revolute"><parent link="{"base" if k == 1 else f"l{k - 1}"}"/>'
                   f'<child link="l{k}"/><origin xyz="{x} {y} {z}" rpy="{roll} 0 0"/><axis xyz="0 0 1"/>'
                   f'<limit lower="-3.1" upper="3.1" effort="{_rated(k)}" velocity="3.14"/></joint>')
    out.append('  <link name="tool"/>')
    out.append(f'  <joint name="flange" type="fixed"><parent link="l{n}"/><child link="tool"/>'
               f'<origin xyz="0 {-TOOL} 0" rpy="0 0 0"/></joint>')
    return "\n".join(out + ["</robot>"]) + "\n"


def torque_poses(n: int = N) -> list:
    """Stretched out (joint 2 at 90 deg); then roll joint k and pitch joint k + 1 at 90 deg each."""
    poses = [[0.0, HALF] + [0.0] * (n - 2)]
    for k in range(3, n, 2):
        q = list(poses[0])
        q[k - 1] = q[k] = HALF
        poses.append(q)
    return poses


def placement(n: int = N) -> str:
    out = [f'name = "chain{n}"', f'urdf = "chain{n}.urdf"', f'reach = {4 * L + TOOL:.3f}',
           'source = "synthetic benchmark arm (benchmarks/chain_arm.py)"',
           'base_link = "base"', 'tool_link = "tool"', 'structure = "add_actuators"',
           f"torque_poses = {torque_poses(n)}", "", "[calibration]", 'technology = "hd"', "ratio = 100.0"]
    for k in range(1, n + 1):
        (x, y, z), _ = _origin(k)
        radius, length = (0.05, 0.1) if k <= 4 else ((0.045, 0.09) if k <= 7 else (0.0375, 0.08))
        out += ["", "[[actuators]]", f'joint = "j{k}"', f'link = "{"base" if k == 1 else f"l{k - 1}"}"',
                f"position = [{x}, {y}, {z}]", f'axis = "{"z" if k == 1 else "y"}"',
                f"radius = {radius}", f"length = {length}"]
    return "\n".join(out) + "\n"


PROBLEM = """[problem]
name = "chain{n}_codesign_gen2"
description = "Scaling benchmark (benchmarks/chain_arm.py): {nv} design variables ({n} gearing ratios, {n} rated torques, the reach) of a synthetic {n}-joint arm with Gen2 actuators that holds 3 kg in its torque reference poses, minimising M_gm."
arm = "chain{n}.toml"
technology = "gen2"
wrist_delocalised = false

[variables.gear_ratios]
lower = 5.0
upper = 200.0
initial = 50.0
unit = "-"

[variables.torques]
lower = 2.0
upper = {upper}
initial = {initial}
unit = "N m"

[variables.reach]
lower = 0.8
upper = 1.0
initial = {reach:.3f}
unit = "m"

[objective]
kind = "M_gm_smooth"
region = "chest"
smoothing = 0.02

[constraints]
payload_kg = 3.0

[solver]
multistart = 4
seed = 0
"""


def write(folder, n: int = N) -> Path:
    """Write chain<n>.urdf, chain<n>.toml (placement) and chain<n>_codesign_gen2.toml (a problem)
    into folder; the problem file's path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"chain{n}.urdf").write_text(urdf(n))
    (folder / f"chain{n}.toml").write_text(placement(n))
    rated = [_rated(k) for k in range(1, n + 1)]
    problem = folder / f"chain{n}_codesign_gen2.toml"
    problem.write_text(PROBLEM.format(n=n, nv=2 * n + 1, upper=[round(8 * t / 3) for t in rated], initial=rated,
                                      reach=4 * L + TOOL))
    return problem


if __name__ == "__main__":
    print(write(sys.argv[1] if len(sys.argv) > 1 else "."))
