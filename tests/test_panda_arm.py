"""The packaged Franka Emika Panda (codesign/data/arms/panda.toml + panda.urdf) against an
independent Pinocchio model built here from the published data themselves: Franka's modified
(Craig) DH table and the link inertials identified by Gaz et al. (IEEE RA-L 2019, supplementary
Tables VIII-IX), typed into this file from those sources, not read from the packaged files.

Only the actuator housings (ArmModel.numeric_bodies, labels actuator_*) and the actuator output
inertias (armature) are taken from codesign: they are the design, not the arm's data.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pytestmark = pytest.mark.pinocchio
pytest.importorskip("yourdfpy")

from codesign.model import ArmModel  # noqa: E402
from codesign.records.arm import load_arm  # noqa: E402

RTOL = 1e-9
# a_{i-1} (m), d_i (m), alpha_{i-1} (rad): Franka FCI documentation, modified DH; flange d = 0.107 m
DH = [(0.0, 0.333, 0.0), (0.0, 0.0, -math.pi / 2), (0.0, 0.316, math.pi / 2), (0.0825, 0.0, math.pi / 2),
      (-0.0825, 0.384, -math.pi / 2), (0.0, 0.0, math.pi / 2), (0.088, 0.0, math.pi / 2)]
FLANGE = 0.107
Q_MIN = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
Q_MAX = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
TAU_MAX = [87.0] * 4 + [12.0] * 3
DQ_MAX = [2.1750] * 4 + [2.6100] * 3
# Gaz et al. 2019: mass (kg), COM (m, link frame), inertia about the COM (xx, xy, xz, yy, yz, zz; kg m^2)
MASS = [4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 0.735522]
COM = [(3.875e-3, 2.081e-3, 0.0), (-3.141e-3, -2.872e-2, 3.495e-3), (2.7518e-2, 3.9252e-2, -6.6502e-2),
       (-5.317e-2, 1.04419e-1, 2.7454e-2), (-1.1953e-2, 4.1065e-2, -3.8437e-2),
       (6.0149e-2, -1.4117e-2, -1.0517e-2), (1.0517e-2, -4.252e-3, 6.1597e-2)]
INERTIA = [(7.0337e-1, -1.39e-4, 6.772e-3, 7.0661e-1, 1.9169e-2, 9.117e-3),
           (7.962e-3, -3.925e-3, 1.0254e-2, 2.811e-2, 7.04e-4, 2.5995e-2),
           (3.7242e-2, -4.761e-3, -1.1396e-2, 3.6155e-2, -1.2805e-2, 1.083e-2),
           (2.5853e-2, 7.796e-3, -1.332e-3, 1.9552e-2, 8.641e-3, 2.8323e-2),
           (3.5549e-2, -2.117e-3, -4.037e-3, 2.9474e-2, 2.29e-4, 8.627e-3),
           (1.964e-3, 1.09e-4, -1.158e-3, 4.354e-3, 3.41e-4, 5.433e-3),
           (1.2516e-2, -4.28e-4, -1.196e-3, 1.0027e-2, -7.41e-4, 4.815e-3)]


def tensor(xx, xy, xz, yy, yz, zz):
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def craig(a, d, alpha):
    """Rx(alpha) Tx(a) Tz(d) of one modified-DH row (the q-independent part), as a pin.SE3."""
    c, s = math.cos(alpha), math.sin(alpha)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    return pin.SE3(Rx, Rx @ np.array([0.0, 0.0, d]) + np.array([a, 0.0, 0.0]))


def published_panda(model: ArmModel, p):
    """Pinocchio model of the published Panda plus codesign's actuator housings and armature at
    design p (reach scale 1), and its flange frame id."""
    pm = pin.Model()
    parent = 0
    for i, row in enumerate(DH):
        parent = pm.addJoint(parent, pin.JointModelRZ(), craig(*row), f"joint_{i + 1}")
        pm.appendBodyToJoint(parent, pin.Inertia(MASS[i], np.array(COM[i]), tensor(*INERTIA[i])), pin.SE3.Identity())
    for label, link, mass, com, inertia in model.numeric_bodies(p):
        if label.startswith("actuator"):
            pm.appendBodyToJoint(link, pin.Inertia(mass, np.asarray(com, dtype=float), np.asarray(inertia, dtype=float)),
                                 pin.SE3.Identity())
    pm.armature = np.array([float(x) for x in model.actuator_inertias(p)])
    fid = pm.addFrame(pin.Frame("flange", 7, 0, pin.SE3(np.eye(3), np.array([0.0, 0.0, FLANGE])),
                                pin.FrameType.OP_FRAME))
    return pm, fid


def test_packaged_panda_limits_and_reach_are_franka_s():
    arm = load_arm("panda")
    assert arm.n == 7 and arm.reach == 0.855 and arm.tool == (0.0, 0.0, FLANGE)
    assert [j.lower for j in arm.joints] == Q_MIN and [j.upper for j in arm.joints] == Q_MAX
    assert [j.rated_torque for j in arm.joints] == TAU_MAX and [j.max_speed for j in arm.joints] == DQ_MAX
    # joint 1 turns about the vertical: the sampler fixes it; every other joint is sampled in its limits
    assert arm.sampling.fixed == (0,) and arm.sampling.joints == (1, 2, 3, 4, 5, 6)
    assert arm.sampling.ranges == tuple(zip(Q_MIN[1:], Q_MAX[1:]))


def test_identified_inertials_are_physical():
    """Gaz et al.'s point was physically feasible parameters: positive definite tensors that obey
    the triangle inequality (a check of the typed-in numbers, independent of codesign)."""
    for t in INERTIA:
        ev = np.linalg.eigvalsh(tensor(*t))
        assert ev.min() > 0 and ev[0] + ev[1] >= ev[2]
    assert sum(MASS) == pytest.approx(16.0, abs=0.1)       # identified moving mass, kg (datasheet: ~18 kg with base)


@pytest.mark.parametrize("tech", ["hd", "gen2"])
def test_packaged_panda_against_published_data(tech):
    """Mass matrix (CRBA) and flange Jacobian of the packaged arm equal those of the published
    DH table and identified inertials, at random poses inside Franka's joint limits."""
    model = ArmModel("panda", tech)
    rng = np.random.default_rng(7)
    designs = [model.design(ratio=100.0),
               model.design(ratios=rng.uniform(5.0, 200.0, 7), torques=np.array(TAU_MAX) * rng.uniform(0.5, 2.0, 7))]
    qs = rng.uniform(Q_MIN, Q_MAX, size=(15, 7))
    for p in designs:
        pm, fid = published_panda(model, p)
        data = pm.createData()
        # Pinocchio fills the upper triangle of the CRBA matrix: mirror it
        ref_A = np.array([np.triu(M) + np.triu(M, 1).T for M in (pin.crba(pm, data, q).copy() for q in qs)])
        ref_J = np.array([pin.computeFrameJacobian(pm, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
                          for q in qs])
        ours_A = np.array([np.array(model.f_A(q, p)) for q in qs])
        ours_J = np.array([np.array(model.f_J(q, p)) for q in qs])
        np.testing.assert_allclose(ours_A, ref_A, rtol=RTOL, atol=RTOL * np.abs(ref_A).max())
        np.testing.assert_allclose(ours_J, ref_J, rtol=RTOL, atol=RTOL * np.abs(ref_J).max())


def test_baseline_sees_a_wrong_inertial():
    """Sanity of the baseline: one identified mass off by 1 % shows in the mass matrix."""
    model = ArmModel("panda", "hd")
    p = model.design(ratio=100.0)
    pm, _ = published_panda(model, p)
    q = np.array([0.3, -0.5, 0.4, -1.8, 0.2, 1.5, 0.1])
    M0 = pin.crba(pm, pm.createData(), q).copy()
    pm.inertias[3] = pin.Inertia(pm.inertias[3].mass + 0.01 * MASS[2], pm.inertias[3].lever, pm.inertias[3].inertia)
    M1 = pin.crba(pm, pm.createData(), q)
    A = np.array(model.f_A(q, p))
    assert np.abs(np.triu(M1) + np.triu(M1, 1).T - A).max() > 1e3 * RTOL * np.abs(A).max()
    np.testing.assert_allclose(A, np.triu(M0) + np.triu(M0, 1).T, rtol=RTOL, atol=RTOL * np.abs(A).max())


def test_packaged_panda_ships_in_a_wheel():
    """Both files of the packaged arm are covered by pyproject.toml's package-data globs."""
    import fnmatch
    import tomllib
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    if not (root / "pyproject.toml").is_file():
        pytest.skip("not a source tree")
    globs = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["codesign"]
    for rel in ("data/arms/panda.toml", "data/arms/panda.urdf"):
        assert any(fnmatch.fnmatch(rel, g) for g in globs), rel
