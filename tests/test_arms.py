"""Packaged UR e-series arms, the ROS -> DH frame mapping of the published link inertials,
and the structure bodies taken from published tensors (structure_model = published_tensors)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from codesign import DataError
from codesign.errors import InputError
from codesign.model.arm_model import ArmModel
from codesign.model.published_bodies import cylinder_inertia_np, scaled_inertia, structure_bodies
from codesign.records.arm import load_arm
from codesign.records.fields import load_toml, package_data_path
from codesign.records.readings import Readings
from codesign.records.ros_frames import ros_to_dh, rpy_matrix, tensor_matrix

UR = ("ur3e", "ur5e", "ur10e", "ur16e")
PUBLISHED = Readings(structure_model="published_tensors")


def ros_inertials(name):
    doc = load_toml(package_data_path("arms", f"{name}.toml"))
    return [l["ros_inertial"] for l in doc["links"]]


@pytest.mark.parametrize("name", UR)
def test_mapped_ros_coms_equal_the_dh_article_coms(name):
    arm = load_arm(name)
    for joint, link, ros in zip(arm.joints, arm.links, ros_inertials(name)):
        com, I = ros_to_dh(joint.a, joint.alpha, ros["cog"], ros["rpy"], ros["tensor"])
        np.testing.assert_allclose(com, link.com, atol=1e-9)
        assert np.allclose(I, I.T) and np.all(np.linalg.eigvalsh(I) > 0)


@pytest.mark.pinocchio
@pytest.mark.parametrize("name", UR)
def test_ros_chain_and_dh_chain_place_the_same_bodies(name):
    """Independent of ros_frames' derivation: the URDF chain (joint i at T_x(a_{i-1})
    R_x(alpha_{i-1}) T_z(d_i), turning about z), assembled in Pinocchio with the ROS inertials
    as published, puts each link's COM and inertia where the DH model puts the mapped ones."""
    pin = pytest.importorskip("pinocchio")
    arm = load_arm(name)
    model = ArmModel(name)
    pm = pin.Model()
    parent, prev = 0, None
    for i, (joint, ros) in enumerate(zip(arm.joints, ros_inertials(name))):
        if prev is None:
            place = pin.SE3(np.eye(3), np.array([0.0, 0.0, joint.d]))
        else:
            ap, alp = prev.a, prev.alpha
            place = pin.SE3(rpy_matrix(alp, 0.0, 0.0), np.array([ap, -np.sin(alp) * joint.d, np.cos(alp) * joint.d]))
        parent = pm.addJoint(parent, pin.JointModelRZ(), place, f"j{i}")
        Ri = rpy_matrix(*ros["rpy"])
        pm.appendBodyToJoint(parent, pin.Inertia(arm.links[i].mass, np.array(ros["cog"]),
                                                 Ri @ tensor_matrix(ros["tensor"]) @ Ri.T), pin.SE3.Identity())
        prev = joint
    data = pm.createData()
    import casadi as ca
    T = ca.Function("T", [model.q, model.p], model.frames[1:])
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 6)
        pin.forwardKinematics(pm, data, q)
        frames = [np.array(t) for t in T(q, model.design())]
        for i, link in enumerate(arm.links):
            M = data.oMi[i + 1]
            c_ros = M.act(pm.inertias[i + 1].lever)
            I_ros = M.rotation @ pm.inertias[i + 1].inertia @ M.rotation.T
            R, o = frames[i][:3, :3], frames[i][:3, 3]
            np.testing.assert_allclose(c_ros, o + R @ np.array(link.com), atol=1e-9)
            np.testing.assert_allclose(I_ros, R @ np.array(link.inertia) @ R.T, atol=1e-12)


def test_wrong_ros_cog_names_the_field(tmp_path):
    text = package_data_path("arms", "ur10e.toml").read_text()
    bad = text.replace("cog = [-0.2327, 0.0, 0.158]", "cog = [0.2327, 0.0, 0.158]", 1)
    assert bad != text
    f = tmp_path / "arm.toml"
    f.write_text(bad)
    with pytest.raises(DataError, match=r"links\[1\]\.ros_inertial\.cog"):
        load_arm(f)


def test_packaged_arm_data():
    for name, reach, torques in (("ur3e", 0.5, (56, 56, 28, 12, 12, 12)), ("ur10e", 1.3, (330, 330, 150, 56, 56, 56)),
                                 ("ur16e", 0.9, (330, 330, 150, 54, 54, 54))):
        arm = load_arm(name)
        assert arm.reach == reach and arm.rated_torques == torques and arm.n == 6
        # the DH chain's stretched length is the published reach's order (reach counts from the base axis)
        a = sum(abs(j.a) for j in arm.joints)
        assert 0.7 * reach < a < reach


def test_scaled_inertia_is_the_cylinder_rule():
    """For a cylinder body, the tensor scaling reproduces cylinder_inertia at scaled r, L."""
    import casadi as ca
    from codesign.model.published_bodies import StructureBody
    m, r, L = 2.0, 0.04, 0.4
    for axis in "xyz":
        body = StructureBody(m, (0.0, 0.0, 0.0), cylinder_inertia_np(m, r, L, axis))
        for s, e in ((1.0, 1.0), (1.5, 1.0), (0.6, 2.0), (1.3, 3.0)):
            got = np.array(ca.DM(scaled_inertia(body, axis, s, e)))
            want = cylinder_inertia_np(m * s ** e, r * s ** ((e - 1) / 2), L * s, axis)
            np.testing.assert_allclose(got, want, rtol=1e-12)


def synthetic_arm(rng):
    """UR5e with link tensors built from known structure bodies plus the calibration
    actuators (so the exact subtraction must give those structure bodies back)."""
    arm = load_arm("ur5e")
    ref = ArmModel(arm).calibration.reference_actuator_masses
    truth, links = [], []
    for l, link in enumerate(arm.links, start=1):
        ms = rng.uniform(0.5, 3.0)
        cs = rng.uniform(-0.1, 0.1, 3)
        B = rng.normal(size=(3, 3)) * 0.05
        S = ms * (B @ B.T + 1e-4 * np.eye(3))            # second moment of a physical body
        Is = np.trace(S) * np.eye(3) - S
        parts = [(ms, cs, Is)] + [(ref[j], np.array(a.position),
                                   cylinder_inertia_np(ref[j], a.shape.radius, a.shape.length, a.shape.axis))
                                  for j, a in enumerate(arm.actuators) if a.link == l]
        m = sum(p[0] for p in parts)
        c = sum(p[0] * p[1] for p in parts) / m
        I = sum(p[2] + p[0] * ((p[1] - c) @ (p[1] - c) * np.eye(3) - np.outer(p[1] - c, p[1] - c)) for p in parts)
        truth.append((ms, cs, Is))
        links.append(dataclasses.replace(link, mass=m, com=tuple(c), inertia=tuple(map(tuple, I))))
    return dataclasses.replace(arm, links=tuple(links)), truth, ref


def test_exact_subtraction_recovers_the_structure():
    arm, truth, ref = synthetic_arm(np.random.default_rng(11))
    for sb, (ms, cs, Is) in zip(structure_bodies(arm, ref), truth):
        assert sb.mass == pytest.approx(ms, rel=1e-12)
        np.testing.assert_allclose(sb.com, cs, atol=1e-12)
        np.testing.assert_allclose(sb.inertia, Is, atol=1e-12)
    model = ArmModel(arm, "hd", PUBLISHED)
    # at the calibration design every link reproduces the published mass and COM
    for (m, c), link in zip(model.link_totals(model.design()), arm.links):
        assert m == pytest.approx(link.mass, rel=1e-12)
        np.testing.assert_allclose(c, link.com, atol=1e-12)
    cyl = ArmModel(arm, "hd")
    q = np.random.default_rng(2).uniform(-np.pi, np.pi, 6)
    A_pub, A_cyl = np.array(model.f_A(q, model.design())), np.array(cyl.f_A(q, cyl.design()))
    assert np.linalg.norm(A_pub - A_cyl) > 1e-4 * np.linalg.norm(A_cyl)     # the option does something


@pytest.mark.pinocchio
def test_published_tensors_match_pinocchio():
    pytest.importorskip("pinocchio")
    from test_pinocchio_baseline import compare, random_design
    arm, _, _ = synthetic_arm(np.random.default_rng(12))
    rng = np.random.default_rng(13)
    for tech in ("hd", "gen2"):
        model = ArmModel(arm, tech, PUBLISHED)
        compare(model, random_design(model, rng), rng)
        compare(model, random_design(model, rng, reach_scale=1.3), rng)


def test_unphysical_remainder_names_link_and_amount():
    """With the paper's HD mass law and the estimated housing positions, the UR5e shoulder's
    published tensor cannot hold the calibration actuator: the error says which link and by how much."""
    with pytest.raises(InputError, match=r"ur5e\.toml: links\[0\].*smallest principal moment of inertia -0\.00\d+ kg m\^2"):
        ArmModel("ur5e", "hd", PUBLISHED)
    arm = load_arm("ur5e")
    no_tensor = dataclasses.replace(arm, links=(dataclasses.replace(arm.links[0], inertia=None),) + arm.links[1:])
    with pytest.raises(InputError, match=r"links\[0\].*no published inertia"):
        ArmModel(no_tensor, "hd", PUBLISHED)
    good, _, ref = synthetic_arm(np.random.default_rng(3))
    heavy = dataclasses.replace(good, links=good.links[:1] + (dataclasses.replace(good.links[1], mass=1.0),) + good.links[2:])
    with pytest.raises(InputError, match=r"links\[1\].*mass -\d.* kg after removing"):
        structure_bodies(heavy, ref)


def test_filter_is_size_independent():
    """A UR5e with every length halved (and its reach) keeps exactly the UR5e's poses."""
    from codesign.metric.sampling import SampleSpec, applied_threshold, draw
    arm = load_arm("ur5e")
    k = 0.5
    small = dataclasses.replace(arm, reach=arm.reach * k,
                                joints=tuple(dataclasses.replace(j, a=j.a * k, d=j.d * k) for j in arm.joints))
    spec = SampleSpec(n_raw=3000, seed=4)
    big_s, small_s = draw(ArmModel(arm), spec), draw(ArmModel(small), spec)
    assert applied_threshold(spec, small.reach) == pytest.approx(spec.det_threshold * k ** 3)
    assert 0.1 < big_s.filtered_fraction < 0.5
    np.testing.assert_array_equal(big_s.q, small_s.q)
    np.testing.assert_allclose(small_s.det, big_s.det * k ** 3, rtol=1e-9)


def test_cli_arms_lists_packaged_arms(capsys):
    import json
    from codesign.cli import main
    assert main(["arms", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert set(UR) <= set(rows)
    for name in UR:
        arm = load_arm(name)
        assert rows[name]["reach_m"] == arm.reach and rows[name]["dof"] == 6 and rows[name]["published_tensors"]
        assert "Universal Robots" in rows[name]["source"]
    assert main(["arms"]) == 0
    assert "ur10e" in capsys.readouterr().out


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ur3e", "ur10e", "ur16e"])
def test_evaluate_other_arms_is_finite(name, capsys):
    import json
    from codesign.cli import main
    assert main(["evaluate", "--arm", name, "--tech", "hd", "--ratio", "100", "--json", "--samples", "3000"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["arm"] == load_arm(name).name
    for k in ("M_gm_kg", "MRM_kg", "safe_speed_m_s", "R_100_HD", "median_achievable_safe_speed_m_s"):
        assert math.isfinite(res[k]), k
    assert res["M_gm_kg"] > 0 and res["R_100_HD"] == pytest.approx(1.0, abs=1e-12)   # HD 100:1 is the reference (Eq 54 factor)
    assert 0.2 < res["filtered_fraction"] < 0.45


def test_factored_evaluator_with_published_tensors(small_sample):
    """The compiled per-pose programs (factored model) reproduce the direct model's m_max
    when structure bodies carry full tensors."""
    from codesign.metric.evaluator import WorkspaceEvaluator
    arm, _, _ = synthetic_arm(np.random.default_rng(21))
    model = ArmModel(arm, "gen2", PUBLISHED)
    ev = WorkspaceEvaluator(model, small_sample)
    rng = np.random.default_rng(22)
    p = model.design(ratios=rng.uniform(10, 150, 6), reach_scale=1.2)
    m = ev.masses(p)
    idx = rng.choice(small_sample.n, 25, replace=False)
    direct = np.array([float(model.f_m_max(small_sample.q[i], p)) for i in idx])
    np.testing.assert_allclose(m[idx], direct, rtol=1e-9)
    cyl = ArmModel(arm, "gen2")
    assert abs(np.median(m) - np.median(WorkspaceEvaluator(cyl, small_sample).masses(cyl.design(
        ratios=p[:6], reach_scale=1.2)))) > 1e-4
