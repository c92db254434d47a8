"""Universal Robots' ROS link frames -> the DH frames of the arm files.

Universal Robots' ROS 2 description (config/<model>/physical_parameters.yaml) gives each
link's centre of mass `cog` in the ROS link frame and its inertia tensor about the centre
of mass in an inertial frame rotated by `rpy` (roll, pitch, yaw, rad) from the link frame.
Its joint origins are the DH rows written as URDF origins: joint i sits at
T_x(a_{i-1}) R_x(alpha_{i-1}) T_z(d_i) in link i-1 and turns about its z axis. Induction on
the standard DH product (R_z and T_z commute) gives, for every link i,

    DH frame i = ROS link frame i . T_x(a_i) . R_x(alpha_i),

so a point p given in DH frame i is a_i x + R_x(alpha_i) p in the ROS link frame. Lengths
in m, angles in rad, inertias in kg m^2.
"""
from __future__ import annotations

import numpy as np


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF rpy: R = R_z(yaw) R_y(pitch) R_x(roll) (fixed axes x, y, z in that order)."""
    cp, sp, cy, sy = np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return Rz @ Ry @ rot_x(roll)


def tensor_matrix(t6) -> np.ndarray:
    """[ixx, iyy, izz, ixy, ixz, iyz] (kg m^2) -> the symmetric 3x3 inertia matrix."""
    ixx, iyy, izz, ixy, ixz, iyz = map(float, t6)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def ros_to_dh(a: float, alpha: float, cog, rpy, tensor6):
    """(COM in DH frame i (m), inertia about the COM in DH-frame axes (kg m^2)) of a link whose
    ROS inertial is (cog, rpy, tensor), for the DH row (a_i, alpha_i) of that link."""
    R = rot_x(alpha)                                 # DH axes in ROS link axes
    com = R.T @ (np.asarray(cog, dtype=float) - np.array([a, 0.0, 0.0]))
    Ri = rpy_matrix(*rpy)                            # inertial axes in ROS link axes
    I_link = Ri @ tensor_matrix(tensor6) @ Ri.T
    I_dh = R.T @ I_link @ R
    return com, (I_dh + I_dh.T) / 2
