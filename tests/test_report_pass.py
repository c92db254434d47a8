"""The evaluator's report program: every per-pose value of design_metrics in one pass, equal to
the bit to the separate programs (the masked coefficient vectors are inputs of their own; the
actuator-only column has the structure coefficients as the constant 0, the same numbers)."""
from __future__ import annotations

import numpy as np
import pytest

from codesign.metric.evaluator import SPEED_REPORT, WorkspaceEvaluator
from codesign.model import ArmModel
from codesign.records.catalogue import default_catalogue


@pytest.mark.parametrize("tech, region", [("gen2", "chest"), ("hd", None)])
def test_the_report_pass_equals_the_separate_programs(tech, region, small_sample):
    model = ArmModel(technologies=tech)
    ev = WorkspaceEvaluator(model, small_sample, None if region is None else default_catalogue().region(region))
    for p in (model.design(), model.design(ratio=57.0)):
        r = ev.report(p)
        m, mrm = ev.masses_and_mrm(p)
        assert np.array_equal(r["m_max"], m) and np.array_equal(r["mrm"], mrm)
        assert np.array_equal(r["m_max_structure"], ev.masses(p, "structure"))
        assert np.array_equal(r["m_max_actuator"], ev.masses(p, "actuator"))
        if region is None:
            assert not set(SPEED_REPORT) & set(r)
            continue
        sp = ev.speeds(p)
        for k in SPEED_REPORT:
            assert np.array_equal(r[k], sp[k]), k
