"""The arm record: frozen dataclasses of kinematics, published link data, body geometry and
wrist geometry, and the one parser of a cylinder's fields (links and actuator housings of DH
and URDF arms alike). Read by records.arm (DH arm files) and records.urdf (URDF arms).
Lengths in m, angles in rad, masses in kg, torques in N m, speeds in rad/s.
"""
from __future__ import annotations

from dataclasses import dataclass

from codesign.records.fields import Fields

AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Cylinder:
    """Solid cylinder geometry: axis in its link frame ('x'|'y'|'z'), radius and length (m)."""
    axis: str
    radius: float
    length: float


@dataclass(frozen=True)
class Joint:
    a: float          # m
    d: float          # m
    alpha: float      # rad
    rated_torque: float   # N m
    max_speed: float      # rad/s


@dataclass(frozen=True)
class ChainJoint:
    """A revolute joint given by its URDF origin and axis (records.urdf): the joint frame is
    origin(xyz, rotation) in the previous joint's frame (fixed joints between folded in) and
    turns about `axis` (unit, joint frame)."""
    name: str
    xyz: tuple            # m
    rotation: tuple       # 3x3 rows, joint frame axes in the previous joint frame (URDF rpy)
    axis: tuple           # unit vector, joint frame
    rated_torque: float   # N m
    max_speed: float      # rad/s
    lower: float          # rad, joint limit
    upper: float          # rad, joint limit


@dataclass(frozen=True)
class ArmSampling:
    """Pose-sampler data of an arm that is not UR-shaped: sampled joints (0-based) with their
    ranges (rad) and the fixed joints (0-based) with their values (rad)."""
    joints: tuple
    ranges: tuple
    fixed: tuple
    fixed_values: tuple


@dataclass(frozen=True)
class Link:
    mass: float | None            # published mass, kg (None: structure given explicitly)
    com: tuple | None             # published COM in the link's DH frame, m
    structure: Cylinder
    structure_mass: float | None  # explicit structure mass (no calibration), kg
    structure_com: tuple | None   # explicit structure COM, m
    inertia: tuple | None = None  # published inertia about the COM, DH-frame axes, kg m^2 (3x3 rows)


@dataclass(frozen=True)
class ActuatorMount:
    link: int                     # carrying link (0 = base)
    position: tuple               # housing centre in that link's frame, m
    shape: Cylinder


@dataclass(frozen=True)
class Wrist:
    joints: tuple                 # joints whose actuators can move (1-based)
    host_link: int
    wrist_point: tuple            # m, host-link frame, wrist_position = 0
    elbow_point: tuple            # m, host-link frame, wrist_position = 1
    axis: str


@dataclass(frozen=True)
class ArmData:
    name: str
    source: str
    reach: float
    joints: tuple
    links: tuple
    actuators: tuple
    wrist: Wrist | None
    calibration_technology: str
    calibration_ratio: float
    path: str
    # URDF arms (records.urdf); the DH arm files keep the defaults.
    tool: tuple | None = None          # tool point (m, last joint's frame); None = frame n's origin
    sampling: ArmSampling | None = None
    torque_poses: tuple | None = None  # gravity-torque reference poses (rad); None = the UR ones
    files: tuple = ()                  # every file the arm is read from (cache keys)
    structure_tensors: bool = False    # the structure always from the link tensors (URDF arms)

    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def rated_torques(self) -> tuple:
        return tuple(j.rated_torque for j in self.joints)


def parse_cylinder(f: Fields) -> Cylinder:
    """The axis ('x'|'y'|'z'), radius and length (m) of a cylinder table (other keys left to the caller)."""
    return Cylinder(f.string("axis", choices=set(AXES)), f.number("radius", positive=True),
                    f.number("length", positive=True))
