"""The symbolic model (CasADi SX): actuator laws, kinematics, bodies, the arm's mass matrix,
reflected mass, the safety law, speed limits, and the design/pose factorisation.

`ArmModel` is the entry point: `from codesign.model import ArmModel`.
"""
from codesign.model.arm_model import ArmModel  # noqa: F401
