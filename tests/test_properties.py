"""Property tests (hypothesis, derandomised): invariances, monotonicity, calibration."""
from __future__ import annotations

import tomllib

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from codesign.model import actuator_laws as act
from codesign.records.catalogue import default_catalogue
from codesign.records.fields import package_data_path
from codesign.records.readings import DEFAULT_READINGS

TECHS = ("hd", "gen1", "gen2", "gen3")


def mass(tech, i, t):
    """Actuator mass (kg) of a packaged technology by name (actuator_laws takes the records)."""
    cat = default_catalogue()
    return act.actuator_mass(cat.technology(tech), i, t, DEFAULT_READINGS, cat.laws)


def inertia(tech, i, t):
    """Output inertia (kg m^2) of a packaged technology by name."""
    cat = default_catalogue()
    return act.output_inertia(cat.technology(tech), i, t, DEFAULT_READINGS, cat.laws)

PROFILE = settings(derandomize=True, database=None, max_examples=40, deadline=None,
                   suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

from models import get_model  # noqa: E402


angle = st.floats(-np.pi, np.pi, allow_nan=False)
ratio = st.floats(5.0, 200.0, allow_nan=False)
torque = st.floats(5.0, 300.0, allow_nan=False)


@st.composite
def designs(draw, n=6):
    return dict(ratios=draw(st.lists(ratio, min_size=n, max_size=n)),
                torque_factors=draw(st.lists(st.floats(0.5, 2.0), min_size=n, max_size=n)),
                reach_scale=draw(st.floats(0.6, 1.5)))


def make_p(model, d):
    return model.design(ratios=d["ratios"], torques=np.array(model.arm.rated_torques) * d["torque_factors"],
                        reach_scale=d["reach_scale"])


# ---- m_max does not depend on q1 (rotation about the base axis) or q6 (flange on its axis)

@pytest.mark.parametrize("tech", TECHS)
@PROFILE
@given(q=st.lists(angle, min_size=6, max_size=6), q1=angle, q6=angle, d=designs())
def test_m_max_independent_of_q1_and_q6(tech, q, q1, q6, d):
    model = get_model(tech)
    p = make_p(model, d)
    q = np.array(q)
    Jv = np.array(model.f_Jv(q, p))
    assume(np.linalg.svd(Jv, compute_uv=False)[-1] > 1e-2)     # away from singular poses
    q_moved = q.copy()
    q_moved[0], q_moved[5] = q1, q6
    m0 = float(model.f_m_max(q, p))
    m1 = float(model.f_m_max(q_moved, p))
    assert np.isfinite(m0) and m0 > 0
    assert abs(m1 - m0) <= 1e-9 * m0
    # ...while the other joints do matter (the property is not trivially true)
    q_other = q.copy()
    q_other[2] += 0.5
    assume(np.linalg.svd(np.array(model.f_Jv(q_other, p)), compute_uv=False)[-1] > 1e-2)
    assert abs(float(model.f_m_max(q_other, p)) - m0) > 1e-9 * m0


# ---- actuator mass falls and output inertia rises with the gearing ratio ----------------

@pytest.mark.parametrize("tech", TECHS)
@PROFILE
@given(i1=ratio, i2=ratio, t=torque)
def test_mass_decreases_inertia_increases_with_ratio(tech, i1, i2, t):
    lo, hi = sorted((i1, i2))
    assume(hi - lo > 1e-6 * hi)
    m_lo, m_hi = mass(tech, lo, t), mass(tech, hi, t)
    I_lo, I_hi = inertia(tech, lo, t), inertia(tech, hi, t)
    assert 0 < m_hi < m_lo
    assert 0 < I_lo < I_hi


@pytest.mark.parametrize("tech", TECHS)
@PROFILE
@given(i=ratio, t1=torque, t2=torque)
def test_mass_and_inertia_increase_with_torque(tech, i, t1, t2):
    lo, hi = sorted((t1, t2))
    assume(hi - lo > 1e-6 * hi)
    assert mass(tech, i, lo) < mass(tech, i, hi)
    assert inertia(tech, i, lo) < inertia(tech, i, hi)


# ---- calibration: HD at 100:1 and rated torques reproduces the published links ---------

def published_arm():
    with open(package_data_path("arms", "ur5e.toml"), "rb") as fh:
        return tomllib.load(fh)


def test_hd_link_totals_reproduce_published_links():
    data = published_arm()
    assert data["calibration"] == {"technology": "hd", "ratio": 100.0}
    model = get_model("hd")
    rated = [j["rated_torque"] for j in data["joints"]]
    p = model.design(ratio=100.0, torques=rated)
    totals = model.link_totals(p)
    assert len(totals) == len(data["links"]) == 6
    for (m, c), link in zip(totals, data["links"]):
        assert abs(m - link["mass"]) <= 1e-12 * link["mass"]
        np.testing.assert_allclose(c, link["com"], rtol=0, atol=1e-12)


def expected_link_totals(data, tech, ratios, torques):
    """Link totals from the published data: structure = published link minus the HD 100:1
    actuators it carries; then the new actuators are put back at their mounts."""
    out = []
    for l, link in enumerate(data["links"], start=1):
        M, c = link["mass"], np.array(link["com"])
        m_tot, h = M, M * c
        for j, a in enumerate(data["actuators"]):
            if a["link"] != l:
                continue
            pos = np.array(a["position"])
            m_hd = mass("hd", 100.0, data["joints"][j]["rated_torque"])
            m_new = mass(tech, ratios[j], torques[j])
            m_tot += m_new - m_hd
            h = h + (m_new - m_hd) * pos
        out.append((m_tot, h / m_tot))
    return out


@pytest.mark.parametrize("tech", ("gen1", "gen2", "gen3"))
def test_other_technology_moves_link_coms(tech):
    data = published_arm()
    model = get_model(tech)
    rated = [j["rated_torque"] for j in data["joints"]]
    p = model.design(ratio=100.0, torques=rated)
    totals = model.link_totals(p)
    expected = expected_link_totals(data, tech, [100.0] * 6, rated)
    carrying = {a["link"] for a in data["actuators"]} - {0}
    for l, ((m, c), (m_e, c_e), link) in enumerate(zip(totals, expected, data["links"]), start=1):
        assert abs(m - m_e) <= 1e-12 * m_e
        np.testing.assert_allclose(c, c_e, rtol=0, atol=1e-12)
        if l in carrying:
            assert np.linalg.norm(c - np.array(link["com"])) > 1e-4, f"link {l} COM did not move"
            assert abs(m - link["mass"]) > 1e-3
        else:
            np.testing.assert_allclose(c, link["com"], rtol=0, atol=1e-12)


@pytest.mark.parametrize("tech", ("gen1", "gen2", "gen3"))
@PROFILE
@given(ratios=st.lists(ratio, min_size=6, max_size=6), factors=st.lists(st.floats(0.5, 2.0), min_size=6, max_size=6))
def test_link_totals_follow_actuator_masses(tech, ratios, factors):
    data = published_arm()
    model = get_model(tech)
    torques = [j["rated_torque"] * f for j, f in zip(data["joints"], factors)]
    totals = model.link_totals(model.design(ratios=ratios, torques=torques))
    for (m, c), (m_e, c_e), link in zip(totals, expected_link_totals(data, tech, ratios, torques), data["links"]):
        assert abs(m - m_e) <= 1e-12 * m_e
        np.testing.assert_allclose(c, c_e, rtol=0, atol=1e-12)
        if abs(m_e - link["mass"]) > 1e-6:
            assert np.linalg.norm(c - np.array(link["com"])) > 0
