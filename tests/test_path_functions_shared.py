"""The path's per-point functions shared by models of the same content (codesign.path.pointwise.
path_functions): the points of a front and the report's fixed-design profiles build an ArmModel
each. Baseline: PathFunctions built anew for the second model (no sharing), evaluated numerically."""
from collections import OrderedDict

import dataclasses

import numpy as np
import pytest

from codesign.model.arm_model import ArmModel
from codesign.path import pointwise
from codesign.path.pointwise import PathFunctions, PathProgram, functions_key, path_functions

PAYLOAD = (1.5, np.diag([0.01, 0.02, 0.03]), np.array([0.0, 0.01, 0.05]))


@pytest.fixture
def fresh(monkeypatch):
    monkeypatch.setattr(pointwise, "_FUNCTIONS", OrderedDict())


def test_models_of_the_same_content_share_one_set_of_functions(fresh):
    a, b = ArmModel(technologies="gen2"), ArmModel(technologies="gen2")
    assert a is not b and functions_key(a, PAYLOAD) == functions_key(b, PAYLOAD)
    fa, fb = path_functions(a, PAYLOAD), path_functions(b, PAYLOAD)
    assert fa is fb
    # the shared functions give, at b's own numbers, what functions built from b give
    own = PathFunctions(b, PAYLOAD)
    rng = np.random.default_rng(0)
    p = b.design(ratio=40.0)
    for _ in range(3):
        q, dq, ddq = (rng.uniform(-1, 1, b.n) for _ in range(3))
        args = (q, dq, ddq, np.array([75.0, 40.0, 140.0]), p)
        assert np.array_equal(np.array(fa.f_point(*args)), np.array(own.f_point(*args)))
        assert np.array_equal(np.array(fa.f_point_jac(*args)[1]), np.array(own.f_point_jac(*args)[1]))
    assert np.array_equal(np.array(fa.f_design(p)), np.array(own.f_design(p)))


def test_another_technology_reading_or_payload_is_another_set(fresh):
    base = ArmModel(technologies="gen2")
    others = [ArmModel(technologies="gen3"), ArmModel(technologies="gen2", wrist_delocalised=True),
              ArmModel(technologies="gen2", readings=base.readings.replace(collision_model="paper_eq1"))]
    keys = {functions_key(base, PAYLOAD)}
    for m in others:
        keys.add(functions_key(m, PAYLOAD))
    keys.add(functions_key(base, (2.0,) + PAYLOAD[1:]))
    keys.add(functions_key(base, PAYLOAD[:2] + (np.array([0.0, 0.0, 0.06]),)))
    assert len(keys) == 6
    # a changed arm record (one link's mass) is another arm
    arm = base.arm
    links = list(arm.links)
    links[2] = dataclasses.replace(links[2], mass=links[2].mass + 0.5)
    heavier = ArmModel(dataclasses.replace(arm, links=tuple(links)), technologies="gen2")
    assert functions_key(heavier, PAYLOAD) != functions_key(base, PAYLOAD)


def test_a_few_sets_are_kept(fresh):
    models = [ArmModel(technologies=t) for t in ("gen2", "gen3", "hd")]
    payloads = [(float(k),) + PAYLOAD[1:] for k in range(pointwise.FUNCTIONS_KEPT + 1)]
    first = path_functions(models[0], payloads[0])
    for pl in payloads[1:]:
        path_functions(models[0], pl)
    assert len(pointwise._FUNCTIONS) == pointwise.FUNCTIONS_KEPT
    assert path_functions(models[0], payloads[0]) is not first          # the oldest went first


def test_a_program_keeps_each_library_key_once(fresh, monkeypatch):
    """The second program of a same-content model finds its compiled functions' keys without
    serialising their graphs again."""
    from codesign.path.geometry import segment_grids
    from codesign.path.spec import load_path_file
    model = ArmModel(technologies="gen2")
    spec = load_path_file("problems/ur5e_cycle_gen2.toml", model.n, model.catalogue)
    grids = segment_grids(spec, model, model.design(), 4)
    regions = [model.catalogue.region(s.region) for s in spec.segments]
    first = PathProgram(model, spec.payload, grids, regions, compiled=True)
    first.point_function("path_point")
    calls = []
    real = pointwise.digest
    monkeypatch.setattr(pointwise, "digest", lambda *a: calls.append(a[0]) or real(*a))
    again = PathProgram(ArmModel(technologies="gen2"), spec.payload, grids, regions, compiled=True)
    p = model.design(ratio=30.0)
    assert np.array_equal(again.values(p)[0], first.values(p)[0])
    assert "path_point_library" not in calls
