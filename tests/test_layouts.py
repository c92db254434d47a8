"""Named layouts: the coefficient vector c (CoefficientLayout) against the direct model, and every
compiled program's outputs against their one declaration (registry.PROGRAMS), read by name
and checked against numpy computations from the direct symbolic model (ArmModel)."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from codesign.codegen import build as codegen
from codesign.errors import InputError
from codesign.metric import registry
from codesign.metric.evaluator import WorkspaceEvaluator
from codesign.model import ArmModel
from codesign.model.factored import PARTS, CoefficientLayout, FactoredModel
from codesign.model.safety import safe_speed
from codesign.model.speed_limits import joint_speed_limits
from codesign.records.catalogue import default_catalogue

# P = 1/SMOOTHING = 20: the smooth minima differ visibly from the exact ones; the configuration of
# test_speed's gradient tests (the same compiled library)
SMOOTHING = 0.05


@pytest.fixture(scope="module")
def speed_evaluator(small_sample):
    model = ArmModel(technologies="gen2", wrist_delocalised=True)
    return WorkspaceEvaluator(model, small_sample, region=default_catalogue().region("hands_and_fingers"),
                              smoothing=SMOOTHING)


def test_the_coefficient_layout_partitions_c():
    lay = CoefficientLayout(n_terms=11, n=6)
    idx = np.arange(lay.size)
    parts = [idx[lay.structure], idx[lay.actuator], [lay.s2_index]]
    assert sorted(np.concatenate(parts).tolist()) == idx.tolist()           # every entry once
    c = np.arange(1.0, lay.size + 1.0)
    s = lay.mask(c, "structure")
    a = lay.mask(c, "actuator")
    assert np.all(s[lay.actuator] == 0) and np.array_equal(s[lay.structure], c[lay.structure])
    assert np.all(a[lay.structure] == 0) and np.array_equal(a[lay.actuator], c[lay.actuator])
    assert s[lay.s2_index] == a[lay.s2_index] == c[lay.s2_index]           # the reach stays
    assert np.array_equal(lay.mask(c, "total"), c) and lay.mask(c, "total") is not c
    base, extra = lay.split(lay.join(c, np.array([7.0, 8.0])))
    assert np.array_equal(base, c) and extra.tolist() == [7.0, 8.0]
    with pytest.raises(InputError, match="part: expected one of 'total', 'structure', 'actuator', got 'arm'"):
        lay.mask(c, "arm")
    assert PARTS == ("total", "structure", "actuator")


@pytest.mark.parametrize("case", [dict(technologies="gen2", wrist_delocalised=True), dict(technologies="hd")],
                         ids=["gen2-wrist", "hd"])
def test_the_named_parts_of_c_are_the_direct_models_parts(case):
    """Each part of c, through the pose regressors, is the direct model's part: the structure
    part gives A_s, the actuator part diag(I_a), s2 the square of the reach scale."""
    model = ArmModel(**case)
    F = FactoredModel(model)
    lay = F.coef_layout
    p = model.design(ratios=[40, 60, 80, 50, 70, 30], reach_scale=0.8,
                     wrist_position=0.3 if model.wrist_delocalised else None)
    c = np.asarray(F.f_coef(p), dtype=float).ravel()
    assert c.size == lay.size == F.n_c
    assert lay.s2(c) == pytest.approx(0.8 ** 2, rel=1e-15)
    ia = np.array([float(x) for x in model.actuator_inertias(p)])
    np.testing.assert_allclose(c[lay.actuator], ia, rtol=1e-15)
    y = ca.SX.sym("y", F.n_y)
    cs = ca.SX.sym("c", lay.size)
    A, _ = F.assemble(y, cs)
    f_A = ca.Function("A", [y, cs], [A])
    direct = ca.Function("parts", [model.q, model.p], [model.A_s, model.A_a])
    q = np.array([0.3, -1.1, 1.4, -0.7, 1.2, 0.4])
    yq = np.asarray(F.f_pose_data(q), dtype=float).ravel()
    A_s, A_a = (np.array(x) for x in direct(q, p))
    np.testing.assert_allclose(np.array(f_A(yq, lay.mask(c, "structure"))), A_s, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(np.array(f_A(yq, lay.mask(c, "actuator"))), A_a, rtol=1e-10, atol=1e-14)


def test_the_model_gives_exactly_the_declared_outputs():
    model = ArmModel(technologies="gen2")
    F = FactoredModel(model)
    G, w = ca.SX.sym("G", 6, 3), ca.SX.sym("w", 6)
    _, _, speed = F.speed_expressions(default_catalogue().region("chest"), G, w, SMOOTHING)
    assert tuple(speed) == registry.PROGRAMS["speed"].names            # nothing undeclared, in order
    assert set(F.pose_outputs) == set(registry.PROGRAMS["mrm"].names) >= set(registry.PROGRAMS["mass"].names)
    with pytest.raises(KeyError, match="speed program: no expression for output"):
        registry.PROGRAMS["speed"].ordered(F.pose_outputs)


def test_every_metric_reads_a_declared_output_of_its_unit():
    for m in registry.METRICS.values():
        out = registry.PROGRAMS[m.program]
        assert out.names[m.column] == m.output
        assert out.units[m.output] == m.unit, m.name
    assert registry.PROGRAM_OUTPUTS == {k: p.names for k, p in registry.PROGRAMS.items()}
    with pytest.raises(InputError, match="mass program's outputs"):
        registry.PROGRAMS["mass"].column("v_safe")


def test_compiled_programs_write_the_declared_number_of_outputs(speed_evaluator):
    ev = speed_evaluator
    for prog in ev.programs:
        assert codegen.output_rows(ev.lib, f"p_{prog}") == len(registry.PROGRAMS[prog]), prog
    assert codegen.output_rows(ev.lib, "p_report") == len(registry.report_outputs(True))


def _numpy_speeds(model, q, p, w, reg, smoothing):
    """Every speed-program output of one pose from the direct model, in numpy."""
    W = np.array(ca.Function("W", [model.q, model.p], [model.W])(q, p))
    lam, V = np.linalg.eigh(np.linalg.inv(W))
    m, u = lam[-1], V[:, -1]
    J = np.array(model.f_J(q, p))
    rates = np.linalg.solve(J, np.concatenate([u, np.zeros(3)]))      # motion = translation, 6 joints
    ratio = np.abs(rates) / w
    P = 1.0 / smoothing
    v_safe = float(safe_speed(m, reg, model.readings))
    v_reach_s = 1.0 / np.sum(ratio ** P) ** (1 / P)
    return {"m_max": m, "v_safe": v_safe, "v_reach": 1.0 / ratio.max(), "v_reach_smooth": v_reach_s,
            "achievable": min(v_safe, 1.0 / ratio.max()),
            "achievable_smooth": 1.0 / np.sum(np.concatenate([[1.0 / v_safe], ratio]) ** P) ** (1 / P),
            "log_margin": np.log(v_reach_s / v_safe)}


def test_every_speed_output_read_by_name_is_its_quantity(speed_evaluator, small_sample):
    """A compiled column order that differed from the declaration would put one quantity under
    another's name: each named column against its own numpy computation."""
    ev = speed_evaluator
    model = ev.model
    p = model.design(ratios=[30, 50, 70, 90, 110, 130], reach_scale=1.1, wrist_position=0.6)
    w = np.asarray(ca.Function("w", [model.p], [joint_speed_limits(model)])(p), dtype=float).ravel()
    out = ev.speeds(p)
    assert tuple(out) == registry.PROGRAMS["speed"].names
    rng = np.random.default_rng(5)
    idx = rng.choice(small_sample.n, 8, replace=False)
    for i in idx:
        ref = _numpy_speeds(model, small_sample.q[i], p, w, ev.region, SMOOTHING)
        for k, v in ref.items():
            assert out[k][i] == pytest.approx(v, rel=1e-9, abs=1e-12), k
    # the check has teeth: outputs that a swap could confuse differ by far more than its tolerance
    gap = np.abs(out["v_reach_smooth"][idx] / out["v_reach"][idx] - 1)
    assert gap.max() > 1e-6 and not np.allclose(out["achievable"][idx], out["v_safe"][idx], rtol=1e-6)
    mass = ev.masses(p)
    m, mrm = ev.masses_and_mrm(p)
    assert np.array_equal(mass, out["m_max"]) and np.array_equal(m, out["m_max"])
    assert np.all(mrm < m)                # the average over directions is below the maximum
