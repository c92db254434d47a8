"""The parameter objects of the fixed-design API (codesign.records.design_point): a DesignPoint,
Setup and Payload give the same answer as the same fields given as keywords; a keyword replaces
the object's field; an unknown keyword is a TypeError naming it; the payload really enters
(its gravity torque against the UR5e's published DH lengths); grid's GridShared and its
keywords make the same points."""
import math

import pytest

import codesign
from codesign.records.design_point import DesignPoint, Payload, Setup, gather
from codesign.records.readings import DEFAULT_READINGS, Readings

SPEC = codesign.SampleSpec(n_raw=2000, seed=3)
G = 9.80665


def test_gather_sorts_keywords_into_the_objects_and_keywords_win():
    d, s, p = gather("f", DesignPoint("gen2", ratio=50.0), Setup(arm="ur10e"), Payload(1.0),
                     {"ratio": 70.0, "readings": None, "payload_com": (0, 0, 0.1), "arm": "ur5e"})
    assert d == DesignPoint("gen2", ratio=70.0)
    assert s == Setup(arm="ur5e", readings=DEFAULT_READINGS)          # readings=None: the defaults
    assert p == Payload(1.0, (0.0, 0.0, 0.1))
    d, s, p = gather("f", ("hd",) * 6, None, None, {})
    assert d.per_joint(6) == ("hd",) * 6 and s == Setup() and p == Payload()
    assert DesignPoint("hd").per_joint(3) == ("hd", "hd", "hd")


def test_gather_rejects_an_unknown_keyword_by_name():
    with pytest.raises(TypeError, match=r"evaluate\(\) got an unexpected keyword argument 'ratioo'.*ratio, ratios"):
        gather("evaluate", "hd", None, None, {"ratioo": 3})
    with pytest.raises(TypeError, match="'payload_kg'"):      # evaluate_path's payload is the path file's
        gather("evaluate_path", "hd", None, None, {"payload_kg": 1.0},
               accepted=("technologies", "ratio", "arm"))


def test_wrist_delocalisation_follows_position_or_flag():
    assert not DesignPoint().wrist_delocalised
    assert DesignPoint(wrist_position=0.0).wrist_delocalised       # at the wrist, but a delocalisable model
    assert DesignPoint(wrist_at_elbow=True).wrist_delocalised


def test_objects_and_keywords_give_the_same_evaluation():
    by_objects = codesign.evaluate(DesignPoint("gen3", ratio=120, wrist_position=0.5), spec=SPEC,
                                   setup=Setup(readings=Readings()), payload=Payload(2.0))
    by_keywords = codesign.evaluate("gen3", ratio=120, wrist_position=0.5, payload_kg=2.0, spec=SPEC)
    for key in ("M_gm_kg", "MRM_kg", "safe_speed_m_s", "holding_torques_N_m", "design", "payload_kg"):
        assert by_objects[key] == by_keywords[key], key
    assert by_objects["payload_kg"] == 2.0
    # the flag alone places the wrist actuators at the elbow, as wrist_position = 1 does
    flag = codesign.evaluate("gen3", ratio=120, wrist_at_elbow=True, spec=SPEC)
    one = codesign.evaluate(DesignPoint("gen3", ratio=120, wrist_position=1.0), spec=SPEC)
    assert flag["M_gm_kg"] == one["M_gm_kg"] and flag["design"]["wrist_position"] == 1.0
    assert flag["M_gm_kg"] != by_keywords["M_gm_kg"]         # the position is not ignored


def test_the_payload_object_enters_the_holding_torques():
    """A 2 kg payload at the tool point adds m g x (its lever arm at full horizontal reach) to each
    joint's holding torque: the UR5e's published DH lengths (Universal Robots: a2 = 0.425 m,
    a3 = 0.3922 m, d5 = 0.0997 m, d6 = 0.0996 m) give the lever arms of joints 2 to 5."""
    m = 2.0
    with_payload = codesign.evaluate(DesignPoint("gen2", ratio=60), spec=SPEC, payload=Payload(m))
    without = codesign.evaluate(DesignPoint("gen2", ratio=60), spec=SPEC)
    added = [a - b for a, b in zip(with_payload["holding_torques_N_m"], without["holding_torques_N_m"])]
    levers = [0.0, 0.425 + 0.3922 + 0.0997, 0.3922 + 0.0997, 0.0997, 0.0996, 0.0]
    for j, (dt, lever) in enumerate(zip(added, levers)):
        assert dt == pytest.approx(m * G * lever, rel=2e-3, abs=1e-9), f"joint {j + 1}"
    assert math.isclose(with_payload["M_gm_kg"], without["M_gm_kg"])     # held still: no reflected mass


def test_grid_shared_and_keywords_make_the_same_points():
    shared = codesign.GridShared("ur5e", SPEC, ())
    a = codesign.grid(["hd"], [50, 100], wrist_positions=[None, 0.5], shared=shared)
    b = codesign.grid(["hd"], [50, 100], wrists=[None, 0.5], arm="ur5e", sample=SPEC)
    assert a == b and len(a) == 4
    assert {pt.key() for pt in a} == {pt.key() for pt in b}
    assert {pt.sample for pt in a} == {SPEC}
    with pytest.raises(TypeError, match="'samples'"):
        codesign.grid(["hd"], [50], samples=SPEC)
