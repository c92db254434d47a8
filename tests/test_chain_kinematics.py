"""Joint-origin/axis kinematics (model/kinematics.py, URDF arms) against DH and Pinocchio.

The same UR5e chain written as URDF joint origins (each DH row's T_x(a_{i-1}) R_x(alpha_{i-1})
T_z(d_i), axis z: the UR ROS convention) must give the DH frames up to each link's constant
T_x(a_i) R_x(alpha_i), and the same flange Jacobian. A chain with arbitrary origins and
tilted axes must match Pinocchio's forward kinematics and frame Jacobians.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from codesign.model.kinematics import frames, link_jacobian, tool_point
from codesign.records.arm import ChainJoint, load_arm


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _num(f_expr, q_sym, q):
    return np.array(ca.Function("f", [q_sym], [f_expr])(q))


def ur5e_as_origins():
    arm = load_arm("ur5e")
    joints, prev = [], (0.0, 0.0)
    for j in arm.joints:
        a_prev, al_prev = prev
        R = _rx(al_prev)
        xyz = np.array([a_prev, 0.0, 0.0]) + R @ np.array([0.0, 0.0, j.d])
        joints.append(ChainJoint("j", tuple(xyz), tuple(map(tuple, R)), (0.0, 0.0, 1.0), 1.0, 1.0, -3.0, 3.0))
        prev = (j.a, j.alpha)
    last = arm.joints[-1]
    return arm, joints, (last.a, 0.0, 0.0), last.alpha


def test_origin_chain_equals_dh():
    arm, chain, tool, alpha_n = ur5e_as_origins()
    q = ca.SX.sym("q", 6)
    Td, Tc = frames(arm.joints, q), frames(chain, q)
    rng = np.random.default_rng(3)
    for _ in range(10):
        qv = rng.uniform(-np.pi, np.pi, 6)
        for i, j in enumerate(arm.joints, start=1):
            off = np.eye(4)
            off[:3, :3] = _rx(j.alpha)
            off[0, 3] = j.a
            np.testing.assert_allclose(_num(Tc[i], q, qv) @ off, _num(Td[i], q, qv), atol=1e-12)
        Jd = _num(link_jacobian(Td, 6), q, qv)
        Jc = _num(link_jacobian(Tc, 6, chain, tool_point(Tc, tool)), q, qv)
        np.testing.assert_allclose(Jc, Jd, atol=1e-12)
        # intermediate links too (the mass matrix uses every link's Jacobian at its origin)
        for l in range(1, 6):
            Jl = _num(link_jacobian(Tc, l, chain), q, qv)
            Jd_l = _num(link_jacobian(Td, l), q, qv)
            np.testing.assert_allclose(Jl[3:], Jd_l[3:], atol=1e-12)   # rotation part: same axes


@pytest.mark.pinocchio
def test_origin_chain_against_pinocchio():
    pin = pytest.importorskip("pinocchio")
    rng = np.random.default_rng(7)
    from codesign.records.ros_frames import rpy_matrix
    chain = []
    for _ in range(7):
        ax = rng.normal(size=3)
        chain.append(ChainJoint("j", tuple(rng.uniform(-0.3, 0.3, 3)), tuple(map(tuple, rpy_matrix(*rng.uniform(-3, 3, 3)))),
                                tuple(ax / np.linalg.norm(ax)), 1.0, 1.0, -3.0, 3.0))
    tool = tuple(rng.uniform(-0.1, 0.1, 3))
    pm = pin.Model()
    parent = 0
    for k, j in enumerate(chain):
        parent = pm.addJoint(parent, pin.JointModelRevoluteUnaligned(np.array(j.axis)),
                             pin.SE3(np.array(j.rotation), np.array(j.xyz)), f"j{k}")
    fid = pm.addFrame(pin.Frame("tool", parent, 0, pin.SE3(np.eye(3), np.array(tool)), pin.FrameType.OP_FRAME))
    data = pm.createData()
    q = ca.SX.sym("q", 7)
    T = frames(chain, q)
    f = ca.Function("f", [q], [T[-1], link_jacobian(T, 7, chain, tool_point(T, tool)), tool_point(T, tool)])
    for _ in range(10):
        qv = rng.uniform(-np.pi, np.pi, 7)
        Tn, J, pt = (np.array(x) for x in f(qv))
        pin.forwardKinematics(pm, data, qv)
        pin.updateFramePlacements(pm, data)
        np.testing.assert_allclose(Tn, data.oMi[7].homogeneous, atol=1e-12)
        np.testing.assert_allclose(pt.ravel(), data.oMf[fid].translation, atol=1e-12)
        Jp = pin.computeFrameJacobian(pm, data, qv, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(J, Jp, atol=1e-12)
