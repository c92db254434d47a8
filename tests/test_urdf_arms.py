"""URDF arms (records/urdf.py): the Franka Emika Panda (7 joints) and the UR5 (CB series)
from the example-robot-data package, against Pinocchio loading the same URDF files.

Pinocchio builds its kinematic tree from the URDF itself (pin.buildModelFromUrdf); only the
body list (ArmModel.numeric_bodies: the link inertials and the actuator housings) and the
actuator output inertias (armature) are taken from codesign.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pytestmark = pytest.mark.pinocchio
pytest.importorskip("yourdfpy")

from codesign.errors import DataError, InputError  # noqa: E402
from codesign.model import ArmModel  # noqa: E402
from codesign.records.arm import Joint, load_arm  # noqa: E402
from codesign.records.urdf import arm_id, locate_distribution_file  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PANDA = str(ROOT / "examples" / "panda.placement.toml")
RTOL = 1e-9

try:
    PANDA_URDF = locate_distribution_file("example-robot-data", "panda_description/urdf/panda.urdf")
    UR5_URDF = locate_distribution_file("example-robot-data", "ur_description/urdf/ur5_robot.urdf")
except InputError:                                   # pragma: no cover - test extra not installed
    pytest.skip("example-robot-data is not installed", allow_module_level=True)

UR5_PLACEMENT = """
name = "UR5 (URDF)"
reach = 0.85
base_link = "base_link"
tool_link = "tool0"
structure = "add_actuators"
[calibration]
technology = "hd"
ratio = 100.0
""" + "".join(f"""
[[actuators]]
joint = "{j}"
link = "{l}"
position = {pos}
axis = "{ax}"
radius = {r}
length = {L}
""" for j, l, pos, ax, r, L in [
    ("shoulder_pan_joint", "base_link", [0.0, 0.0, 0.0892], "z", 0.05, 0.1),
    ("shoulder_lift_joint", "shoulder_link", [0.0, 0.1358, 0.0], "y", 0.05, 0.1),
    ("elbow_joint", "upper_arm_link", [0.0, -0.1197, 0.425], "y", 0.05, 0.1),
    ("wrist_1_joint", "forearm_link", [0.0, 0.0, 0.3922], "y", 0.0375, 0.08),
    ("wrist_2_joint", "wrist_1_link", [0.0, 0.093, 0.0], "z", 0.0375, 0.08),
    ("wrist_3_joint", "wrist_2_link", [0.0, 0.0, 0.0946], "y", 0.0375, 0.08)])


@pytest.fixture(scope="module")
def ur5_arm(tmp_path_factory):
    pl = tmp_path_factory.mktemp("ur5") / "ur5.placement.toml"
    pl.write_text(UR5_PLACEMENT)
    return arm_id(UR5_URDF, pl)


def urdf_model(urdf: Path, joints):
    """Pinocchio's model of the URDF, with the joints off the arm's chain (grippers) locked."""
    pm = pin.buildModelFromUrdf(str(urdf))
    extra = [i for i in range(1, pm.njoints) if pm.names[i] not in joints]
    if extra:
        pm = pin.buildReducedModel(pm, extra, pin.neutral(pm))
    assert list(pm.names)[1:] == list(joints)
    return pm


def pinocchio_of(model: ArmModel, urdf: Path, tool_frame: str, p):
    """Pinocchio model from the URDF, with codesign's bodies and armature, lengths scaled."""
    pm = urdf_model(urdf, [j.name for j in model.arm.joints])
    assert pm.nq == model.n
    s = float(p[model.layout.reach_index])
    for i in range(1, pm.njoints):
        pm.jointPlacements[i].translation = s * pm.jointPlacements[i].translation
    fid = pm.getFrameId(tool_frame)
    fr = pm.frames[fid]
    fr.placement.translation = s * fr.placement.translation
    pm.frames[fid] = fr
    bodies = {l: pin.Inertia.Zero() for l in range(1, model.n + 1)}
    for label, link, mass, com, inertia in model.numeric_bodies(p):
        bodies[link] += pin.Inertia(mass, np.asarray(com, dtype=float), np.asarray(inertia, dtype=float))
    for l in range(1, model.n + 1):
        pm.inertias[l] = bodies[l]
    pm.armature = np.array([float(x) for x in model.actuator_inertias(p)])
    return pm, fid


def worst_errors(model, urdf, tool_frame, p, rng, n_poses=20):
    pm, fid = pinocchio_of(model, urdf, tool_frame, p)
    data = pm.createData()
    worst = np.zeros(3)                       # relative errors of A, J_v, J
    for _ in range(n_poses):
        q = rng.uniform(pm.lowerPositionLimit, pm.upperPositionLimit)
        M = pin.crba(pm, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        Jp = pin.computeFrameJacobian(pm, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        A, J = np.array(model.f_A(q, p)), np.array(model.f_J(q, p))
        np.testing.assert_allclose(A, M, rtol=RTOL, atol=RTOL * np.abs(M).max())
        np.testing.assert_allclose(J, Jp, rtol=RTOL, atol=RTOL * np.abs(Jp).max())
        worst = np.maximum(worst, [np.linalg.norm(A - M) / np.linalg.norm(M),
                                   np.linalg.norm(J[:3] - Jp[:3]) / np.linalg.norm(Jp[:3]),
                                   np.linalg.norm(J - Jp) / np.linalg.norm(Jp)])
    assert worst.max() < RTOL
    return worst


def random_design(model, rng, reach_scale=1.0):
    return model.design(ratios=rng.uniform(5.0, 200.0, model.n),
                        torques=np.array(model.arm.rated_torques) * rng.uniform(0.5, 2.0, model.n),
                        reach_scale=reach_scale)


@pytest.mark.parametrize("tech", ["hd", "gen2"])
@pytest.mark.parametrize("scale", [1.0, 1.3])
def test_panda_against_pinocchio(tech, scale):
    model = ArmModel(PANDA, tech)
    assert model.n == 7
    rng = np.random.default_rng(11 + int(10 * scale))
    worst_errors(model, PANDA_URDF, "panda_link8", model.design(ratio=100.0, reach_scale=scale), rng)
    worst_errors(model, PANDA_URDF, "panda_link8", random_design(model, rng, scale), rng)


@pytest.mark.parametrize("v", [0.0, 1.0])
def test_panda_task_torque_against_pinocchio(v):
    """A 7-DOF task torque (minimum-norm motion, payload off the flange) against Pinocchio's RNEA
    on the URDF's own kinematic tree, at its worst pair of directions."""
    from codesign.model.dynamics import Dynamics
    from test_dynamics import _with_payload, check_task_torque
    model = ArmModel(PANDA, "gen2")
    rng = np.random.default_rng(23)
    p = random_design(model, rng, 1.1)
    L = rng.normal(size=(3, 3))
    payload = (2.0, 0.01 * (L @ L.T + np.eye(3)), np.array([0.03, -0.02, 0.07]))
    pm, fid = pinocchio_of(model, PANDA_URDF, "panda_link8", p)
    frame = pm.frames[fid]
    assert np.allclose(frame.placement.rotation, np.eye(3))       # flange axes = the last joint's axes
    pm = _with_payload(pm, fid, *payload)
    data = pm.createData()
    dyn = Dynamics(model)
    checked = 0
    while checked < 4:
        q = rng.uniform(pm.lowerPositionLimit, pm.upperPositionLimit)
        J = pin.computeFrameJacobian(pm, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        if np.linalg.svd(J, compute_uv=False).min() < 0.05:
            continue
        checked += 1
        check_task_torque(dyn, pm, data, fid, q, J, p, 3.0, v, payload, rng)


def test_ur5_urdf_against_pinocchio(ur5_arm):
    model = ArmModel(ur5_arm, "hd")
    rng = np.random.default_rng(5)
    worst_errors(model, UR5_URDF, "tool0", random_design(model, rng), rng)


def test_panda_inertials_are_the_urdf_ones():
    """Links 1-6 of the Panda have nothing fixed to them: their structure (add_actuators) must be
    Pinocchio's own URDF inertia (mass, lever, rotational inertia about the joint frame)."""
    model = ArmModel(PANDA, "hd")
    pm = urdf_model(PANDA_URDF, [j.name for j in model.arm.joints])
    structure = {link: (m, c, I) for label, link, m, c, I in model.numeric_bodies(model.design())
                 if label.startswith("structure")}
    for l in range(1, 7):
        m, c, I = structure[l]
        ref = pm.inertias[l]
        assert m == pytest.approx(ref.mass, rel=1e-12)
        np.testing.assert_allclose(c, ref.lever, atol=1e-12)
        np.testing.assert_allclose(I, ref.inertia, atol=1e-12)


def test_ur5_urdf_kinematics_equal_dh(ur5_arm):
    """The UR5 URDF's joint origins give the published UR5 (CB) DH arm: the same tool point and
    translational Jacobian, up to the URDF base frame being turned by pi about z."""
    from codesign.model.kinematics import frames, link_jacobian, tool_point
    arm = load_arm(ur5_arm)
    dh = [Joint(a, d, al, 1.0, 1.0) for a, d, al in [(0.0, 0.089159, math.pi / 2), (-0.425, 0.0, 0.0),
                                                      (-0.39225, 0.0, 0.0), (0.0, 0.10915, math.pi / 2),
                                                      (0.0, 0.09465, -math.pi / 2), (0.0, 0.0823, 0.0)]]
    q = ca.SX.sym("q", 6)
    Tc, Td = frames(arm.joints, q), frames(dh, q)
    pc = tool_point(Tc, arm.tool)
    f = ca.Function("f", [q], [pc, link_jacobian(Tc, 6, arm.joints, pc)[:3, :], Td[-1][:3, 3],
                               link_jacobian(Td, 6)[:3, :]])
    Rz = np.diag([-1.0, -1.0, 1.0])
    rng = np.random.default_rng(2)
    for _ in range(20):
        a, Ja, b, Jb = (np.array(x) for x in f(rng.uniform(-np.pi, np.pi, 6)))
        np.testing.assert_allclose(a.ravel(), Rz @ b.ravel(), atol=1e-12)
        np.testing.assert_allclose(Ja, Rz @ Jb, atol=1e-12)


def test_sampler_data_from_the_urdf():
    arm = load_arm(PANDA)
    # joint 1 turns about the base vertical: fixed; joint 7 turns about the tool axis, but link 7's
    # COM is off that axis, so it changes the reflected mass and is sampled
    assert arm.sampling.fixed == (0,)
    assert arm.sampling.joints == (1, 2, 3, 4, 5, 6)
    assert arm.sampling.ranges[2] == (-3.0718, -0.0698)          # panda_joint4's URDF limits
    assert arm.tool == pytest.approx((0.0, 0.0, 0.107))
    assert arm.rated_torques == (87.0,) * 4 + (12.0,) * 3        # URDF <limit effort>


def test_subtracting_calibration_actuators_from_panda_is_unphysical(tmp_path):
    """The reason the Panda placement reads the URDF inertials as the structure."""
    text = Path(PANDA).read_text().replace('structure = "add_actuators"', 'structure = "subtract_actuators"')
    text = text.replace('urdf = "pkg:', 'urdf = "pkg:')
    pl = tmp_path / "p.toml"
    pl.write_text(text)
    with pytest.raises(InputError, match="links"):
        ArmModel(str(pl), "hd")


def test_bad_placement_names_the_field(tmp_path):
    text = Path(PANDA).read_text().replace('joint = "panda_joint3"', 'joint = "panda_joint33"')
    pl = tmp_path / "p.toml"
    pl.write_text(text)
    with pytest.raises(DataError, match="actuators.joint"):
        load_arm(str(pl))
    with pytest.raises(InputError, match="placement"):
        load_arm(str(PANDA_URDF))
    pl.write_text(Path(PANDA).read_text().replace("pkg:example-robot-data/", "pkg:no-such-distribution-xyz/"))
    with pytest.raises(InputError, match="not installed"):
        load_arm(str(pl))


@pytest.mark.slow
def test_panda_evaluate_json(capsys):
    from codesign.cli import main
    rc = main(["evaluate", "--arm", str(PANDA_URDF), "--placement", PANDA, "--tech", "hd", "--ratio", "100",
               "--samples", "3000", "--json"])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    assert len(res["design"]["gear_ratios"]) == 7
    for k in ("M_gm_kg", "MRM_kg", "safe_speed_m_s", "median_achievable_safe_speed_m_s", "reachable_fraction"):
        assert math.isfinite(res[k]), k
    assert res["M_gm_kg"] > 0 and 0 < res["filtered_fraction"] < 1
    assert res["R_100_HD"] == pytest.approx(1.0, abs=1e-12)   # its own reference: Eq 54 factor 1


def test_redundant_speed_uses_minimum_norm_rates():
    """v_reach of the 7-joint arm from the compiled speed program against numpy: Khatib's
    Lambda_v^-1 = J_v A^-1 J_v^T from the model's A and J, its principal direction u, and the
    minimum-norm joint rates J^+ [u; 0] (orientation held)."""
    from codesign.metric.evaluator import WorkspaceEvaluator, translation_rates
    from codesign.metric.sampling import SampleSpec, draw
    model = ArmModel(PANDA, "gen2")
    sample = draw(model, SampleSpec(n_raw=300, seed=3))
    ev = WorkspaceEvaluator(model, sample, model.catalogue.region("hands_and_fingers"))
    p = model.design(ratios=np.linspace(20.0, 150.0, 7))
    sp = ev.speeds(p)
    w = np.asarray(ev._speed_limits(p)[0]).ravel()
    for i in range(0, sample.n, 37):
        q = sample.q[i]
        A, J = np.array(model.f_A(q, p)), np.array(model.f_J(q, p))
        Lam = np.linalg.inv(J[:3] @ np.linalg.solve(A, J[:3].T))
        lam, vec = np.linalg.eigh(Lam)
        assert sp["m_max"][i] == pytest.approx(lam[-1], rel=1e-8)
        rates = np.linalg.pinv(J) @ np.concatenate([vec[:, -1], np.zeros(3)])
        assert sp["v_reach"][i] == pytest.approx(1.0 / np.max(np.abs(rates) / w), rel=1e-6)
    G = translation_rates(np.array(model.f_J(sample.q[0], p))[None])[0]
    np.testing.assert_allclose(np.array(model.f_J(sample.q[0], p)) @ G, np.eye(6)[:, :3], atol=1e-10)


@pytest.mark.slow
def test_panda_solve(tmp_path):
    from codesign.cli import main
    rc = main(["solve", str(ROOT / "examples" / "panda_per_joint_gen2.toml"), "--samples", "2000",
               "--multistart", "1", "--quiet", "--out", str(tmp_path)])
    assert rc == 0
    res = json.loads((tmp_path / "result.json").read_text())
    assert res["problem"] == "panda_per_joint_gen2" and res["success"]
    assert math.isfinite(res["metrics"]["M_gm_kg"])
    ratios = res["design"]["gear_ratios"]
    assert len(ratios) == 7 and all(5.0 * (1 - 1e-6) <= r <= 200.0 * (1 + 1e-6) for r in ratios)   # IPOPT relaxes bounds by ~1e-8


def test_placement_skeleton_puts_housings_on_the_joint_axes(tmp_path):
    """codesign urdf-placement: every housing at its joint's origin in the parent link frame and
    coaxial with the joint axis, as Pinocchio's URDF joint placements say; the skeleton loads."""
    from codesign.records.urdf import placement_skeleton
    text = placement_skeleton(PANDA_URDF, "panda_link0", "panda_link8").replace("reach = 1.0", "reach = 0.855")
    pl = tmp_path / "panda.toml"
    pl.write_text(text.replace('structure = "subtract_actuators"', 'structure = "add_actuators"'))
    arm = load_arm(str(pl))
    pm = urdf_model(PANDA_URDF, [j.name for j in arm.joints])
    for j, mount in enumerate(arm.actuators, start=1):
        placement = pm.jointPlacements[j]
        np.testing.assert_allclose(mount.position, placement.translation, atol=1e-9)
        axis = placement.rotation @ np.array([0.0, 0.0, 1.0])            # Panda joints turn about z
        assert abs(axis["xyz".index(mount.shape.axis)]) == pytest.approx(1.0, abs=1e-9)
        assert mount.link == j - 1
    assert ArmModel(str(pl), "hd").n == 7


def test_problem_file_with_urdf_and_placement(tmp_path):
    from codesign.problem.loader import load_problem
    pf = tmp_path / "p.toml"
    pf.write_text(f'''[problem]
name = "panda_urdf"
arm = "{PANDA_URDF}"
placement = "{PANDA}"
technology = "gen2"
[variables.gear_ratio]
lower = 5.0
upper = 200.0
initial = 50.0
unit = "-"
[objective]
kind = "M_gm_smooth"
region = "hands_and_fingers"
''')
    prob = load_problem(pf)
    assert len(prob.technologies) == 7
    assert load_arm(prob.arm).name == "Panda"
    bad = tmp_path / "bad.toml"
    bad.write_text(pf.read_text().replace(f'placement = "{PANDA}"\n', ""))
    with pytest.raises(DataError, match="problem.arm"):
        load_problem(bad)


def _m_max_spread(model, q, joint, values):
    p = model.design(ratio=100.0)
    m = [float(model.f_m_max(np.r_[q[:joint], v, q[joint + 1:]], p)) for v in values]
    return (max(m) - min(m)) / min(m)


def test_fixed_joints_cannot_change_the_reflected_mass(tmp_path, ur5_arm):
    """The sampler fixes a joint only where m_max does not depend on it; where the data break the
    symmetry (Panda link 7, the UR5 URDF's wrist-3 tensor symmetric about z, not its y axis) the
    joint is sampled, and a URDF with a symmetric last link gets it fixed."""
    rng = np.random.default_rng(4)
    urdf = UR5_URDF.read_text().replace(
        'ixx="0.0171364731454" ixy="0.0" ixz="0.0" iyy="0.0171364731454" iyz="0.0" izz="0.033822"',
        'ixx="0.0171364731454" ixy="0.0" ixz="0.0" iyy="0.033822" iyz="0.0" izz="0.0171364731454"')
    assert urdf != UR5_URDF.read_text()
    sym = tmp_path / "ur5_sym.urdf"
    sym.write_text(urdf)
    sym_arm = arm_id(sym, ur5_arm.split("::")[1])
    assert load_arm(ur5_arm).sampling.fixed == (0,)
    assert load_arm(sym_arm).sampling.fixed == (0, 5)
    turns = np.linspace(-2.8, 2.8, 5)
    for arm, free in ((PANDA, 6), (ur5_arm, 5), (sym_arm, None)):
        model = ArmModel(arm, "hd")
        sm = model.arm.sampling
        moved = 0.0
        for _ in range(20):
            q = np.zeros(model.n)
            q[list(sm.joints)] = [rng.uniform(lo, hi) for lo, hi in sm.ranges]
            for j in sm.fixed:
                assert _m_max_spread(model, q, j, turns) < 1e-12, (arm, j)
            if free is not None:
                moved = max(moved, _m_max_spread(model, q, free, turns))
        if free is not None:
            assert moved > 1e-4, arm


def test_placement_names_its_urdf_relative_to_itself(tmp_path):
    (tmp_path / "robot.urdf").write_text(UR5_URDF.read_text())
    pl = tmp_path / "ur5.placement.toml"
    pl.write_text('urdf = "robot.urdf"\n' + UR5_PLACEMENT)
    arm = load_arm(str(pl))
    assert arm.n == 6 and Path(arm.files[0]) == (tmp_path / "robot.urdf").resolve()
    pl.write_text('urdf = "missing.urdf"\n' + UR5_PLACEMENT)
    with pytest.raises(InputError, match="missing.urdf"):
        load_arm(str(pl))


def test_benchmark_chain_arm_against_pinocchio(tmp_path):
    """benchmarks/chain_arm.py's 10-joint arm (bench_scaling's 21-variable problem): its mass matrix
    and Jacobian are Pinocchio's on the same URDF, its problem declares 21 variables, and every
    joint but the first (about the vertical) holds a gravity torque in some reference pose."""
    import sys
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    import chain_arm
    from codesign.problem import load_problem
    problem_file = chain_arm.write(tmp_path)
    arm = arm_id(tmp_path / "chain10.urdf", tmp_path / "chain10.toml")
    model = ArmModel(arm, "gen2")
    assert model.n == 10
    rng = np.random.default_rng(3)
    worst_errors(model, tmp_path / "chain10.urdf", "tool", random_design(model, rng, 1.1), rng)
    problem = load_problem(problem_file)
    assert sum(v.size for v in problem.variables) == 21
    p = model.design(ratio=50.0)
    tau = ca.Function("tau", [model.p], [ca.horzcat(*[model.gravity_torque(q, 3.0) for q in model.torque_poses])])
    holding = np.abs(np.array(tau(p))).max(axis=1)           # N m, worst reference pose per joint
    assert holding[0] < 1e-9 and np.all(holding[1:] > 0.5), holding
