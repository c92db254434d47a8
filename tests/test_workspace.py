"""The reported metric set (codesign.metric.workspace): its medians are numpy's bit for bit, and a
warm `codesign evaluate` (sample, pose data, evaluator record and reference metrics read from the
cache) prints exactly what a fresh computation of all of them prints."""
from __future__ import annotations

import json

import numpy as np
import pytest

from codesign.infra import cache
from codesign.metric.workspace import _median


@pytest.mark.parametrize("n", [1, 2, 3, 4, 1001, 115232])
def test_the_median_is_numpys_bit_for_bit(n):
    rng = np.random.default_rng(n)
    for x in (rng.lognormal(1.5, 0.4, n), np.round(rng.random(n), 2), -rng.random(n) * 1e-300):
        assert _median(x) == float(np.median(x))
    x = rng.random(n)
    x[:: 3] = np.inf
    assert _median(x) == float(np.median(x))
    x[-1] = -np.inf
    with np.errstate(invalid="ignore"):           # the mean of -inf and inf, numpy's NaN too
        got, expected = _median(x), float(np.median(x))
    assert got == expected or (np.isnan(got) and np.isnan(expected))
    x[n // 2] = np.nan
    assert np.isnan(_median(x)) and np.isnan(np.median(x))


@pytest.mark.slow
def test_a_warm_evaluate_prints_what_a_fresh_computation_prints(run_cli, monkeypatch):
    args = ("evaluate", "--tech", "gen2", "--ratio", "57", "--samples", "2500", "--seed", "4", "--json")
    rc, _, _ = run_cli(*args)                     # fills the cache (or finds it filled)
    assert rc == 0
    rc, warm, err = run_cli(*args)
    assert rc == 0 and "warning: cache entry" not in err
    # no keyed store at all: the sample drawn, the symbolic model built and its C generated (the
    # compiled library found by that source's hash), the pose data and reference metrics computed
    monkeypatch.setattr(cache, "_store", lambda kind: None)
    rc, fresh, _ = run_cli(*args)
    assert rc == 0
    assert json.loads(warm) == json.loads(fresh) and warm == fresh
