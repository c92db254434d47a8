import numpy as np
import pytest

from codesign.errors import InputError
from codesign.model import ArmModel
from codesign.metric.sampling import SampleSpec, det_function, draw


def test_sample_is_seeded_filtered_and_in_range():
    model = ArmModel()
    spec = SampleSpec(n_raw=4000, seed=5)
    a, b = draw(model, spec), draw(model, spec)
    np.testing.assert_array_equal(a.q, b.q)
    c = draw(model, SampleSpec(n_raw=4000, seed=6))
    assert not np.array_equal(a.q[:10], c.q[:10])
    assert a.n == a.q.shape[0] and 0 < a.filtered_fraction < 1
    assert a.n_raw == 4000 and a.n == round(4000 * (1 - a.filtered_fraction))
    assert np.all(a.q[:, 0] == 0) and np.all(a.q[:, 5] == 0)
    for j, (lo, hi) in enumerate(spec.ranges, start=1):
        assert a.q[:, j].min() >= lo and a.q[:, j].max() <= hi
    # the filter: every kept pose passes it, checked against numpy's determinant
    J = det_function(model)
    model_J = __import__("casadi").Function("J", [model.q], [__import__("casadi").substitute(model.J, model.p, model.design())])
    for q in a.q[:50]:
        d = abs(np.linalg.det(np.array(model_J(q))))
        assert d >= spec.det_threshold
        assert d == pytest.approx(float(J(q)), rel=1e-10)


def test_empty_sample_is_an_error():
    with pytest.raises(InputError, match="empty after the filter"):
        draw(ArmModel(), SampleSpec(n_raw=200, det_threshold=10.0))


@pytest.mark.parametrize("kw", [dict(n_raw=0), dict(seed=-1), dict(ranges=((0, 1),) * 3),
                                dict(ranges=((1, 0),) * 4), dict(det_threshold=-1.0),
                                dict(ranges=((0, 7.0),) * 4)])
def test_bad_sample_settings(kw):
    with pytest.raises(InputError):
        SampleSpec(**kw)
