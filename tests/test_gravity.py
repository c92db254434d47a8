"""Holding torques against Pinocchio's generalized gravity on the same bodies."""
import casadi as ca
import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pytestmark = pytest.mark.pinocchio

from codesign.model import ArmModel  # noqa: E402
from codesign.model.arm_model import TORQUE_POSES  # noqa: E402
from test_pinocchio_baseline import build_pinocchio  # noqa: E402


@pytest.mark.parametrize("case", [dict(technologies="hd"), dict(technologies="gen2", reach=1.3),
                                  dict(technologies="gen3", wrist_delocalised=True, wrist=0.6)])
@pytest.mark.parametrize("payload", [0.0, 5.0])
def test_gravity_torque_matches_pinocchio(case, payload):
    case = dict(case)
    reach = case.pop("reach", 0.85)
    wrist = case.pop("wrist", None)
    model = ArmModel(**case)
    p = model.design(ratio=80, reach_scale=reach / 0.85, wrist_position=wrist)
    pm, fid = build_pinocchio(model, p)
    # the payload as a point mass at the flange
    pm.appendBodyToJoint(pm.frames[fid].parentJoint, pin.Inertia(payload, np.zeros(3), np.zeros((3, 3))),
                         pm.frames[fid].placement) if payload else None
    pm.gravity = pin.Motion(np.array([0, 0, -9.81, 0, 0, 0]))
    data = pm.createData()
    rng = np.random.default_rng(1)
    for q in list(TORQUE_POSES) + [rng.uniform(-np.pi, np.pi, 6) for _ in range(5)]:
        tau = np.array(ca.Function("t", [model.p], [model.gravity_torque(q, payload)])(p)).ravel()
        ref = pin.computeGeneralizedGravity(pm, data, q)
        np.testing.assert_allclose(tau, ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max())
    hold = model.holding_torques(p, payload)
    ref = np.max([np.abs(pin.computeGeneralizedGravity(pm, data, q)) for q in TORQUE_POSES], axis=0)
    np.testing.assert_allclose(hold, ref, rtol=1e-10, atol=1e-9)
