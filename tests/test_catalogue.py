"""User catalogues: files merged over the packaged records, and the merged records reach
the model, the speed limits, the safety law, the problem loader and the command line."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from codesign import DataError
from codesign.records.catalogue import default_catalogue, load_catalogue

# A planetary-gearbox actuator: the worked example of docs/data-files.md.
PLANETARY = """
source = "worked example"
[technologies.planetary]
kind = "conventional"
description = "frameless motor + 2-stage planetary gearbox"
motor = "kollmorgen_kbm"
[technologies.planetary.mass]
tau_m_c_ref = 0.91
T_m_c_ref = 2.70
tau_c_ref = inf
T_c_ref = 1.0
tau_g_p_c = inf
tau_g_m_c = inf
tau_g_r_c = 60.0
tau_f_c = 365.0
OL_m = 0.93
OL_g = 2.0
r_p = 1.0
r_r = 50.0
N = 1
[technologies.planetary.inertia]
zeta_ref = 28977.0
T_ref = 2.70
k = 5e-6
tau_g = 60.0
OL_g = 2.0
r_r = 1.0
N = 1
"""


def write(tmp_path, name, text):
    f = tmp_path / name
    f.write_text(text)
    return f


def test_user_technology_is_added_and_sources_recorded(tmp_path):
    f = write(tmp_path, "p.toml", PLANETARY)
    cat = load_catalogue(f)
    assert "planetary" in cat.names and set(default_catalogue().names) < set(cat.names)
    assert cat.sources == ("packaged", str(f))
    assert cat.technology("Planetary").mass["tau_g_r_c"] == 60.0
    assert cat.key != default_catalogue().key
    # equal content, equal key (caches are keyed by content, not by path)
    g = write(tmp_path, "q.toml", PLANETARY)
    assert load_catalogue(g).key == cat.key and load_catalogue(g) == cat
    assert load_catalogue() is default_catalogue()


def test_replacement_is_whole_case_insensitive_and_noted(tmp_path):
    text = PLANETARY.replace("[technologies.planetary", "[technologies.HD")
    f = write(tmp_path, "hd.toml", text)
    notes = []
    cat = load_catalogue(f, notes=notes.append)
    assert "hd" not in cat.technologies and "HD" in cat.technologies
    assert cat.technology("hd").mass["tau_g_r_c"] == 60.0          # the user's entry, whole
    assert cat.technology("hd").mass["r_r"] == 50.0
    assert len(notes) == 1 and "technologies.HD replaces technologies.hd" in notes[0] and "packaged" in notes[0]


def test_later_file_wins(tmp_path):
    a = write(tmp_path, "a.toml", PLANETARY)
    b = write(tmp_path, "b.toml", PLANETARY.replace("tau_g_r_c = 60.0", "tau_g_r_c = 80.0"))
    notes = []
    assert load_catalogue(a, b, notes=notes.append).technology("planetary").mass["tau_g_r_c"] == 80.0
    assert load_catalogue(b, a, notes=notes.append).technology("planetary").mass["tau_g_r_c"] == 60.0
    assert any(str(a) in n and str(b) in n for n in notes)


def test_laws_keys_replace_only_those_keys(tmp_path):
    f = write(tmp_path, "l.toml", "[laws]\ngearing_diameter_exponent = 0.8\n")
    laws, base = load_catalogue(f).laws, default_catalogue().laws
    assert laws.gearing_diameter_exponent == 0.8
    assert laws.torque_to_inertia_exponent == base.torque_to_inertia_exponent
    assert laws.motor_torque_density_exponent == base.motor_torque_density_exponent


@pytest.mark.parametrize("text, field", [
    (PLANETARY.replace('motor = "kollmorgen_kbm"', 'motor = "nonesuch"'), "technologies.planetary.motor"),
    (PLANETARY.replace("tau_g_r_c = 60.0", "tau_g_r_c = -1.0"), "technologies.planetary.mass.tau_g_r_c"),
    (PLANETARY + "\n[gizmos]\nx = 1\n", "gizmos"),
    ("[motors.m]\nmax_speed = 10.0\nbase_speed = 20.0\nmax_power = 1.0\nsource = 's'\n", "motors.m.base_speed"),
    ("[regions.r]\nk = 1.0\nm_H = 1.0\n", "regions.r.F_quasi_static"),
    ("source = 'nothing else'\n", "<root>"),
])
def test_bad_user_file_names_file_and_field(tmp_path, text, field):
    f = write(tmp_path, "bad.toml", text)
    with pytest.raises(DataError) as exc:
        load_catalogue(f, notes=lambda m: None)
    assert str(f) in str(exc.value) and field in str(exc.value)


@pytest.mark.slow
def test_catalogue_reaches_model_speed_limits_and_safety(tmp_path):
    from codesign.metric.sampling import SampleSpec
    from codesign.metric.workspace import evaluate
    from codesign.model.arm_model import ArmModel
    from codesign.model.speed_limits import joint_speed_limit
    user = PLANETARY + """
[motors.kollmorgen_kbm]
max_speed = 200.0
base_speed = 100.0
max_power = 400.0
source = "test"
[regions.hands_and_fingers]
k = 50e3
m_H = 1.5
F_quasi_static = 100.0
F_transient = 200.0
"""
    cat = load_catalogue(write(tmp_path, "u.toml", user), notes=lambda m: None)
    model = ArmModel("ur5e", "planetary", catalogue=cat)
    p = model.design(ratio=50.0)
    # Eq 29 by hand for a conventional actuator: motor + gearing + frame masses
    T = 150.0
    tech = cat.technology("planetary").mass
    laws = cat.laws
    tau_m = tech["tau_m_c_ref"] * (T / (tech["OL_m"] * 50.0) / tech["T_m_c_ref"]) ** laws.motor_torque_density_exponent
    m_hand = T / (tech["OL_m"] * 50.0 * tau_m) + T / (tech["OL_g"] * tech["tau_g_r_c"]) + T / (tech["OL_g"] * tech["tau_f_c"])
    assert model.actuator_masses(p)[0] == pytest.approx(m_hand, rel=1e-12)
    w = joint_speed_limit(cat.technology("hd"), 100.0, math.pi, speed_cap="none", catalogue=cat)
    assert w == pytest.approx(200.0 / 100.0)
    res = evaluate("hd", ratio=100.0, spec=SampleSpec(n_raw=2000, seed=3), catalogue=cat)
    mu = 1 / (1 / res["M_gm_kg"] + 1 / 1.5)
    assert res["safe_speed_m_s"] == pytest.approx(200.0 / math.sqrt(50e3 * mu), rel=1e-12)
    assert res["catalogue"]["sources"][-1].endswith("u.toml")
    ref = evaluate("hd", ratio=100.0, spec=SampleSpec(n_raw=2000, seed=3))
    assert res["M_gm_kg"] == pytest.approx(ref["M_gm_kg"], rel=1e-12)     # same arm, same actuators
    assert res["safe_speed_m_s"] != pytest.approx(ref["safe_speed_m_s"], rel=1e-3)


def test_problem_file_catalogue(tmp_path):
    from codesign.problem.loader import load_problem
    (tmp_path / "cat").mkdir()
    write(tmp_path / "cat", "p.toml", PLANETARY)
    body = """
[variables.gear_ratio]
lower = 20.0
upper = 150.0
unit = "-"
[objective]
kind = "M_gm_smooth"
"""
    f = write(tmp_path, "prob.toml", '[problem]\nname = "t"\ntechnology = "planetary"\ncatalogue = ["cat/p.toml"]\n' + body)
    prob = load_problem(f)
    assert prob.catalogue.technology("planetary").mass["tau_g_r_c"] == 60.0
    bad = write(tmp_path, "bad.toml", '[problem]\nname = "t"\ntechnology = "planetary"\n' + body)
    with pytest.raises(DataError, match="problem.technology"):
        load_problem(bad)
    missing = write(tmp_path, "miss.toml", '[problem]\nname = "t"\ncatalogue = ["nope.toml"]\n' + body)
    with pytest.raises(DataError, match="problem.catalogue"):
        load_problem(missing)
    # a --catalogue file given on the command line comes after the problem's own
    later = write(tmp_path, "later.toml", PLANETARY.replace("tau_g_r_c = 60.0", "tau_g_r_c = 70.0"))
    assert load_problem(f, extra_catalogues=[later]).catalogue.technology("planetary").mass["tau_g_r_c"] == 70.0


def test_cli_actuator_with_catalogue(tmp_path, capsys):
    from codesign.cli import main
    f = write(tmp_path, "p.toml", PLANETARY)
    assert main(["actuator", "planetary", "--ratio", "50", "--torque", "100", "--json", "--catalogue", str(f)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["technology"] == "planetary" and np.isfinite(out["mass_kg"]) and out["mass_kg"] > 0
    assert main(["actuator", "planetary", "--ratio", "50", "--torque", "100"]) == 2     # not packaged
