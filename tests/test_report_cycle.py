"""The report's cycle section without a report: its problem ships as package data, a design record
becomes the design vector the problem file means, and the limiting shares count grid points."""
import numpy as np
import pandas as pd
import pytest

from codesign.model import ArmModel
from codesign.problem.loader import load_problem
from codesign.records.fields import package_data_path
from codesign.study.report.cycle import (
    FAMILIES,
    design_vector,
    limiting_shares,
    problem_path,
)


def test_cycle_problem_is_packaged_data_with_a_path():
    path = problem_path()
    assert path == package_data_path("problems", "ur5e_cycle_gen2.toml") and path.is_file()
    prob = load_problem(path)
    assert prob.objective.kind == "cycle_time" and prob.task_path is not None
    assert len(prob.task_path.segments) >= 2


def test_design_vector_is_the_files_design():
    prob = load_problem(problem_path())
    model = ArmModel(prob.arm, prob.technologies)
    # the file's initial values (gearing 40, the UR5e's rated torques), written out here
    start = model.design(ratios=[40.0] * 6, torques=[150.0, 150.0, 150.0, 28.0, 28.0, 28.0])
    assert np.array_equal(design_vector(model, prob, {}), start)
    values = {"gear_ratios": [5.0, 50.0, 90.0, 45.0, 200.0, 200.0], "torques": [90.0, 330.0, 170.0, 14.0, 15.0, 12.0]}
    assert np.array_equal(design_vector(model, prob, values),
                          model.design(ratios=values["gear_ratios"], torques=values["torques"]))


def test_limiting_shares_count_points_by_family_without_segment_ends():
    labels = ["rest", "safety", "safety", "torque 2", "torque_speed 3", "rms 1", "motor_speed 4", "rest",
              "rest", "safety", "rest"]
    shares = limiting_shares(pd.DataFrame({"limiting": labels}))
    assert list(shares) == list(FAMILIES)
    assert shares == pytest.approx({"safety": 3 / 7, "torque": 2 / 7, "motor_envelope": 1 / 7, "motor_speed": 1 / 7})


def test_the_sections_profiles_solve_the_ik_once_per_grid_and_reach(monkeypatch):
    """_Cycles solves the straight segments' IK once per grid and reach, for every technology: the
    IK is the arm's (its kinematics and reach), so another model's grids are those it would solve itself."""
    import dataclasses

    import codesign.path.cycle as path_cycle
    from codesign.path.geometry import segment_grids
    from codesign.study.report.cycle import _Cycles
    prob = load_problem(problem_path())
    prob = dataclasses.replace(prob, task_path=dataclasses.replace(prob.task_path, grid_points=4))
    calls = []
    monkeypatch.setattr(path_cycle, "segment_grids", lambda *a: calls.append(a[3]) or segment_grids(*a))
    cycles = _Cycles(prob)
    models = [cycles.model("hd"), cycles.model("gen2")]
    for m, r in zip(models, (100.0, 150.0)):
        row, _ = cycles.evaluate(m, m.design(ratio=r))
        assert row["status"] == "converged"
    assert sorted(calls) == [4, 8]                        # N and 2N, once each
    for N in (4, 8):
        shared = {id(c.grids) for (_, n, _), c in cycles.cycles.items() if n == N}
        assert len(shared) == 1
        own = segment_grids(prob.task_path, models[1], models[1].design(ratio=150.0), N)
        for a, b in zip(cycles.grids[(False, N, models[1].layout.reach_of(models[1].design()))], own):
            for f in ("q", "dq", "ddq"):
                assert np.allclose(getattr(a, f), getattr(b, f), rtol=0, atol=1e-12)
