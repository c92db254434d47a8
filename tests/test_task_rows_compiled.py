"""The compiled [task] rows (C generated from the rows' SX expressions, the task's numbers as inputs)
against the SX path (CasADi's virtual machine on the same margins with the numbers substituted),
and the fallback without a C compiler.

Baselines: the SX path's margins and Jacobian in p (another evaluation route of the symbolic
statement: substitution, constant folding and CasADi's own AD versus generated C), at designs
and tasks (payload, acceleration, speed) that the library was not built for.
"""
import dataclasses

import numpy as np
import pytest

from codesign.model.arm_model import ArmModel
from codesign.solve.task_constraints import TaskRequirement, _TaskRowsCallback
from test_task import TASK, _load


def _model(prob):
    return ArmModel(prob.arm, prob.technologies, prob.readings, prob.wrist_delocalised, catalogue=prob.catalogue)


def _designs(m, k=3):
    rng = np.random.default_rng(11)
    p0 = np.asarray(m.design(), dtype=float).ravel()
    out = []
    for _ in range(k):
        p = p0 * (1 + 0.05 * rng.normal(size=p0.size))
        p[-1] = rng.uniform(0.1, 0.9)                     # the wrist position inside (0, 1)
        out.append(p)
    return out


@pytest.mark.slow
def test_compiled_rows_equal_the_sx_path_for_every_task_of_one_model(tmp_path):
    """Two tasks (other payload, inertia, centre, acceleration and speed, other share) on one model:
    one library, and rows and Jacobian equal to the SX path's to 1e-12 of their size."""
    prob = _load(tmp_path, TASK.replace("[task]", "[task]\nshare = 0.8"), "compiled")
    m = _model(prob)
    other = dataclasses.replace(prob.task, payload_kg=2.5, payload_inertia_kg_m2=(0.03, 0.02, 0.01),
                                payload_com_m=(0.01, -0.02, 0.08), acceleration_m_s2=6.0, speed_m_s=1.2, share=1.0)
    poses = np.random.default_rng(5).uniform(-2.5, 2.5, size=(9, m.n))
    libs = []
    for task in (prob.task, other):
        tr = TaskRequirement(m, task)
        p_init = _designs(m, 1)[0]
        fast, slow = (_TaskRowsCallback(tr, poses, p_init, compiled=c) for c in (True, False))
        libs.append(fast.lib.lib_path)
        for p in _designs(m):
            (Mc, Jc), (Ms, Js) = fast.margins_and_jacobian(p), slow.margins_and_jacobian(p)
            assert np.abs(Mc - Ms).max() <= 1e-12 * np.abs(Ms).max()
            assert np.abs(Jc - Js).max() <= 1e-12 * np.abs(Js).max()
            (vc, gc), (vs, gs) = fast.rows_and_jacobian(p), slow.rows_and_jacobian(p)
            assert np.abs(vc - vs).max() <= 1e-12 * np.abs(vs).max()
            assert np.abs(gc - gs).max() <= 1e-12 * np.abs(gs).max()
    assert libs[0] == libs[1]                             # the task's numbers are inputs, not constants


def test_rows_without_a_compiler_run_in_the_sx_path_with_one_warning(tmp_path, monkeypatch, capsys):
    prob = _load(tmp_path, TASK.replace("n_poses = 12", "n_poses = 3").replace("speed_m_s = 0.5\n", ""), "nocc")
    m = _model(prob)
    tr = TaskRequirement(m, prob.task)
    monkeypatch.setenv("CC", "no-such-compiler-cc")
    assert tr.compiled_rows() is None
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "warning" in err and "no-such-compiler-cc" in err
    poses = np.random.default_rng(2).uniform(-2.0, 2.0, size=(3, m.n))
    p = _designs(m, 1)[0]
    cb = _TaskRowsCallback(tr, poses, p)
    assert cb.lib is None
    vals, jac = cb.rows_and_jacobian(p)
    assert vals.shape == (tr.n_margin,) and jac.shape == (tr.n_margin, m.n_design) and np.all(np.isfinite(jac))
