"""Bad input: unknown names, out-of-domain numbers (API and CLI), malformed data files."""
from __future__ import annotations

import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest

from codesign import CodesignError, DataError, InputError
from codesign.model import actuator_laws as act
from codesign.records import technologies as tech_records
from codesign.records.catalogue import default_catalogue
from codesign.records.arm import load_arm
from codesign.cli import main
from codesign.records.fields import package_data_path
from codesign.model import ArmModel
from codesign.records.readings import DEFAULT_READINGS

KNOWN = ("gen1", "gen2", "gen3", "hd")
BAD_NUMBERS = [0.0, -0.0, -1.0, -150.0, math.nan, math.inf, -math.inf, np.float64(math.nan), np.float32(-2.0),
               np.int64(0), -3]


# ---- unknown technology ---------------------------------------------------------------

def _laws(name, ratio, torque):
    """(mass kg, output inertia kg m^2) of a packaged technology from the actuator laws."""
    cat = default_catalogue()
    tech = cat.technology(name)
    return (float(act.actuator_mass(tech, ratio, torque, DEFAULT_READINGS, cat.laws)),
            float(act.output_inertia(tech, ratio, torque, DEFAULT_READINGS, cat.laws)))


def test_technology_names_are_case_insensitive():
    # The paper writes Gen2 and HD; both spellings name the same record, output uses the file's.
    assert default_catalogue().technology("HD") is default_catalogue().technology("hd")
    assert _laws("HD", 10.0, 10.0) == _laws("hd", 10.0, 10.0)
    assert default_catalogue().technology("Gen2").name == "gen2"
    assert default_catalogue().region("Hands_And_Fingers").name == "hands_and_fingers"


@pytest.mark.parametrize("call", [lambda: _laws("gen4", 10.0, 10.0),
                                  lambda: _laws("HD2", 10.0, 10.0),
                                  lambda: default_catalogue().get(""),
                                  lambda: ArmModel(technologies="mr"),
                                  lambda: ArmModel(technologies=("hd",) * 5 + ("gen9",))])
def test_unknown_technology_lists_known_ones(call):
    with pytest.raises(InputError) as exc:
        call()
    msg = str(exc.value)
    assert "unknown technology" in msg
    for name in KNOWN:
        assert name in msg


def test_wrong_number_of_technologies():
    with pytest.raises(InputError, match="technologies"):
        ArmModel(technologies=("hd", "gen2"))


# ---- out-of-domain ratio / torque (API) ------------------------------------------------

@pytest.mark.parametrize("func", [act.actuator_mass, act.output_inertia])
@pytest.mark.parametrize("bad", BAD_NUMBERS, ids=repr)
@pytest.mark.parametrize("tech", KNOWN)
def test_api_rejects_bad_ratio_and_torque(func, bad, tech):
    cat = default_catalogue()
    t = cat.technology(tech)
    with pytest.raises(InputError, match=r"^ratio: expected a finite number > 0"):
        func(t, bad, 100.0, DEFAULT_READINGS, cat.laws)
    with pytest.raises(InputError, match=r"^torque: expected a finite number > 0"):
        func(t, 50.0, bad, DEFAULT_READINGS, cat.laws)
    # a good call with the same arguments otherwise works
    assert func(t, 50.0, 100.0, DEFAULT_READINGS, cat.laws) > 0


@pytest.mark.parametrize("func", [act.actuator_mass, act.output_inertia])
def test_api_rejects_bool_ratio(func):
    cat = default_catalogue()
    with pytest.raises(InputError, match="ratio"):
        func(cat.technology("gen2"), False, 100.0, DEFAULT_READINGS, cat.laws)


@pytest.mark.parametrize("kw, field", [(dict(ratios=[50.0] * 5 + [0.0]), "ratios"),
                                       (dict(torques=[100.0] * 5 + [math.nan]), "torques"),
                                       (dict(ratios=[50.0] * 5), "ratios"),
                                       (dict(reach_scale=-1.0), "reach_scale"),
                                       (dict(reach_scale=math.inf), "reach_scale"),
                                       (dict(wrist_position=1.5), "wrist_position"),
                                       (dict(wrist_position=math.nan), "wrist_position")])
def test_design_vector_rejects_bad_values(kw, field):
    model = ArmModel(technologies="gen2")
    with pytest.raises(InputError, match=field):
        model.design(**kw)


# ---- CLI ---------------------------------------------------------------------------------

def run_cli(args, capsys):
    """codesign.cli.main in-process: (exit code, stdout, stderr)."""
    try:
        rc = main(args)
    except SystemExit as exc:       # argparse errors
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


BAD_TEXT = ["0", "-1", "-0.5", "nan", "NaN", "inf", "1e400", "abc", ""]


@pytest.mark.parametrize("text", BAD_TEXT)
@pytest.mark.parametrize("option", ["--ratio", "--torque"])
def test_cli_rejects_bad_number(option, text, capsys):
    values = {"--ratio": "50", "--torque": "100"}
    values[option] = text
    args = ["actuator", "gen2", "--ratio=" + values["--ratio"], "--torque=" + values["--torque"]]
    rc, out, err = run_cli(args, capsys)
    assert rc not in (0, None)
    assert option in err
    assert out == ""


@pytest.mark.parametrize("text", ["-1", "-inf"])
def test_cli_rejects_negative_as_separate_word(text, capsys):
    rc, out, err = run_cli(["actuator", "hd", "--ratio", "100", "--torque", text], capsys)
    assert rc not in (0, None) and "--torque" in err


def test_cli_unknown_technology(capsys):
    rc, out, err = run_cli(["actuator", "gen7", "--ratio", "50", "--torque", "100"], capsys)
    assert rc not in (0, None)
    assert "gen7" in err and all(n in err for n in KNOWN)
    assert out == ""


def test_cli_missing_option(capsys):
    rc, _, err = run_cli(["actuator", "gen2", "--torque", "100"], capsys)
    assert rc not in (0, None) and "--ratio" in err


@pytest.mark.parametrize("tech", KNOWN)
def test_cli_json_matches_api(tech, capsys):
    rng = np.random.default_rng(3)
    for _ in range(3):
        ratio, torque = float(rng.uniform(5, 200)), float(rng.uniform(5, 300))
        rc, out, err = run_cli(["actuator", tech, "--ratio", repr(ratio), "--torque", repr(torque), "--json"], capsys)
        assert rc == 0, err
        data = json.loads(out)
        assert {"mass_kg", "output_inertia_kg_m2"} <= set(data)
        mass, inertia = _laws(tech, ratio, torque)
        assert data["mass_kg"] == pytest.approx(mass, rel=1e-15)
        assert data["output_inertia_kg_m2"] == pytest.approx(inertia, rel=1e-15)
        assert data["ratio"] == ratio and data["torque_N_m"] == torque


@pytest.mark.subprocess
def test_cli_subprocess():
    """The installed entry point behaves the same from a real process."""
    base = [sys.executable, "-m", "codesign.cli", "actuator"]
    ok = subprocess.run(base + ["gen3", "--ratio", "114", "--torque", "28", "--json"],
                        capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0, ok.stderr
    data = json.loads(ok.stdout)
    assert data["mass_kg"] == pytest.approx(_laws("gen3", 114.0, 28.0)[0], rel=1e-15)
    bad = subprocess.run(base + ["gen3", "--ratio=nan", "--torque", "28"], capture_output=True, text=True, timeout=60)
    assert bad.returncode != 0 and "--ratio" in bad.stderr and bad.stdout == ""
    unknown = subprocess.run(base + ["zz", "--ratio", "5", "--torque", "28"], capture_output=True, text=True,
                             timeout=60)
    assert unknown.returncode != 0 and all(n in unknown.stderr for n in KNOWN)


# ---- malformed data files -------------------------------------------------------------------

ACT_TEXT = package_data_path("actuators.toml").read_text()
ARM_TEXT = package_data_path("arms", "ur5e.toml").read_text()


def _header_index(lines, header, occurrence):
    hits = [k for k, line in enumerate(lines) if line.split("#")[0].strip() == header]
    assert len(hits) > occurrence, f"{header} #{occurrence} not in file"
    return hits[occurrence]


def _section_range(lines, header, occurrence=0):
    """(start, end) line indices of the body of a table; header None = root table."""
    start = 0 if header is None else _header_index(lines, header, occurrence) + 1
    end = start
    while end < len(lines) and not lines[end].lstrip().startswith("["):
        end += 1
    return start, end


def set_key(text, header, key, value, occurrence=0):
    """Replace (value str) or delete (value None) `key = ...` in one table of a TOML text."""
    lines = text.splitlines(keepends=True)
    start, end = _section_range(lines, header, occurrence)
    for k in range(start, end):
        if re.match(rf"\s*{re.escape(key)}\s*=", lines[k]):
            if value is None:
                del lines[k]
            else:
                lines[k] = f"{key} = {value}\n"
            return "".join(lines)
    raise AssertionError(f"{key} not found under {header}")


def add_line(text, header, line, occurrence=0):
    lines = text.splitlines(keepends=True)
    start, _ = _section_range(lines, header, occurrence)
    lines.insert(start, line + "\n")
    return "".join(lines)


def drop_table(text, header, occurrence):
    lines = text.splitlines(keepends=True)
    k = _header_index(lines, header, occurrence)
    _, end = _section_range(lines, header, occurrence)
    del lines[k:end]
    return "".join(lines)


def check_data_error(loader, tmp_path, name, text, field):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(DataError) as exc:
        loader(path)
    msg = str(exc.value)
    assert str(path) in msg, msg
    assert f"'{field}'" in msg, msg
    assert exc.value.field == field
    return exc.value


def test_unmodified_copies_load(tmp_path):
    """Control for the harness: verbatim copies load and equal the packaged data."""
    (tmp_path / "a.toml").write_text(ACT_TEXT)
    (tmp_path / "arm.toml").write_text(ARM_TEXT)
    assert tech_records.load_technologies(tmp_path / "a.toml") == tech_records.load_technologies()
    copy, packaged = load_arm(tmp_path / "arm.toml"), load_arm()
    assert copy.joints == packaged.joints and copy.links == packaged.links and copy.wrist == packaged.wrist


G1M, G2M, G3M, HDM = ("[technologies.gen1.mass]", "[technologies.gen2.mass]", "[technologies.gen3.mass]",
                      "[technologies.hd.mass]")
ACT_CASES = {
    "missing_mass_field": (lambda t: set_key(t, G1M, "tau_f_c", None), "technologies.gen1.mass.tau_f_c"),
    "missing_inertia_field": (lambda t: set_key(t, "[technologies.gen2.inertia]", "k", None),
                              "technologies.gen2.inertia.k"),
    "missing_law": (lambda t: set_key(t, "[laws]", "gearing_diameter_exponent", None),
                    "laws.gearing_diameter_exponent"),
    "missing_kind": (lambda t: set_key(t, "[technologies.gen3]", "kind", None), "technologies.gen3.kind"),
    "string_for_number": (lambda t: set_key(t, G2M, "OL_m", '"1.81"'), "technologies.gen2.mass.OL_m"),
    "bool_for_number": (lambda t: set_key(t, "[technologies.gen1.inertia]", "T_ref", "true"),
                        "technologies.gen1.inertia.T_ref"),
    "string_law": (lambda t: set_key(t, "[laws]", "motor_torque_density_exponent", '"0.13"'),
                   "laws.motor_torque_density_exponent"),
    "negative": (lambda t: set_key(t, G2M, "r_p", "-3.96"), "technologies.gen2.mass.r_p"),
    "zero": (lambda t: set_key(t, "[technologies.gen3.inertia]", "k", "0.0"), "technologies.gen3.inertia.k"),
    "negative_zeta": (lambda t: set_key(t, "[technologies.hd.inertia]", "zeta_ref", "-28.977"),
                      "technologies.hd.inertia.zeta_ref"),
    "nan": (lambda t: set_key(t, G2M, "tau_f_c", "nan"), "technologies.gen2.mass.tau_f_c"),
    "inf_not_allowed": (lambda t: set_key(t, G3M, "OL_m", "inf"), "technologies.gen3.mass.OL_m"),
    "non_integer_N": (lambda t: set_key(t, G1M, "N", "2.5"), "technologies.gen1.mass.N"),
    "unknown_mass_key": (lambda t: add_line(t, G1M, "tau_x = 1.0"), "technologies.gen1.mass.tau_x"),
    "unknown_tech_key": (lambda t: add_line(t, "[technologies.gen2]", 'colour = "red"'),
                         "technologies.gen2.colour"),
    "unknown_law": (lambda t: add_line(t, "[laws]", "friction_exponent = 1.0"), "laws.friction_exponent"),
    "unknown_top_level": (lambda t: t + "\n[extras]\nx = 1\n", "extras"),
    "bad_kind": (lambda t: set_key(t, "[technologies.hd]", "kind", '"hydraulic"'), "technologies.hd.kind"),
    "finite_clutch_on_conventional": (lambda t: set_key(t, HDM, "tau_c_ref", "5.0"),
                                      "technologies.hd.mass.tau_c_ref"),
    "infinite_clutch_on_mr": (lambda t: set_key(t, G1M, "tau_c_ref", "inf"), "technologies.gen1.mass.tau_c_ref"),
    "bad_flag": (lambda t: set_key(t, "[technologies.hd.inertia]", "zeta_ref_thousands_ambiguous", '"yes"'),
                 "technologies.hd.inertia.zeta_ref_thousands_ambiguous"),
    "bad_syntax": (lambda t: set_key(t, G1M, "N", "= 2"), "<file>"),
    "unclosed_table": (lambda t: t.replace("[technologies.gen2]", "[technologies.gen2", 1), "<file>"),
}


@pytest.mark.parametrize("case", sorted(ACT_CASES))
def test_malformed_actuator_file(case, tmp_path):
    edit, field = ACT_CASES[case]
    broken = edit(ACT_TEXT)
    assert broken != ACT_TEXT
    check_data_error(tech_records.load_technologies, tmp_path, f"actuators_{case}.toml", broken, field)


def test_actuator_file_without_technologies(tmp_path):
    lines = ACT_TEXT.splitlines(keepends=True)
    cut = _header_index(lines, "[technologies.gen1]", 0)
    check_data_error(tech_records.load_technologies, tmp_path, "a.toml", "".join(lines[:cut]), "technologies")
    check_data_error(tech_records.load_technologies, tmp_path, "b.toml", "".join(lines[:cut]) + "[technologies]\n",
                     "technologies")


def test_missing_files(tmp_path):
    for loader in (tech_records.load_technologies, load_arm):
        path = tmp_path / "nope.toml"
        with pytest.raises(DataError) as exc:
            loader(path)
        assert str(path) in str(exc.value) and exc.value.field == "<file>"


ARM_CASES = {
    "missing_reach": (lambda t: set_key(t, None, "reach", None), "reach"),
    "missing_name": (lambda t: set_key(t, None, "name", None), "name"),
    "missing_joint_a": (lambda t: set_key(t, "[[joints]]", "a", None, 1), "joints[1].a"),
    "missing_link_structure": (lambda t: set_key(t, "[[links]]", "structure", None, 4), "links[4].structure"),
    "missing_calibration": (lambda t: drop_table(t, "[calibration]", 0), "calibration"),
    "string_torque": (lambda t: set_key(t, "[[joints]]", "rated_torque", '"150"', 0), "joints[0].rated_torque"),
    "string_alpha": (lambda t: set_key(t, "[[joints]]", "alpha", '"pi/2"', 3), "joints[3].alpha"),
    "negative_torque": (lambda t: set_key(t, "[[joints]]", "rated_torque", "-28.0", 3), "joints[3].rated_torque"),
    "zero_speed": (lambda t: set_key(t, "[[joints]]", "max_speed", "0.0", 5), "joints[5].max_speed"),
    "negative_link_mass": (lambda t: set_key(t, "[[links]]", "mass", "-2.846", 2), "links[2].mass"),
    "negative_reach": (lambda t: set_key(t, None, "reach", "-0.85"), "reach"),
    "zero_calibration_ratio": (lambda t: set_key(t, "[calibration]", "ratio", "0.0"), "calibration.ratio"),
    "negative_radius": (lambda t: set_key(t, "[[links]]", "structure",
                                          '{ axis = "y", radius = -0.045, length = 0.12 }', 0),
                        "links[0].structure.radius"),
    "bad_axis": (lambda t: set_key(t, "[[links]]", "structure", '{ axis = "w", radius = 0.045, length = 0.12 }', 0),
                 "links[0].structure.axis"),
    "short_com": (lambda t: set_key(t, "[[links]]", "com", "[0.2125, 0.0]", 1), "links[1].com"),
    "string_in_com": (lambda t: set_key(t, "[[links]]", "com", '[0.0, "a", 0.0]', 3), "links[3].com"),
    "mass_without_com": (lambda t: set_key(t, "[[links]]", "com", None, 0), "links[0].mass/com"),
    "negative_actuator_length": (lambda t: set_key(t, "[[actuators]]", "length", "-0.1", 2), "actuators[2].length"),
    "actuator_link_out_of_range": (lambda t: set_key(t, "[[actuators]]", "link", "6", 5), "actuators[5].link"),
    "actuator_link_float": (lambda t: set_key(t, "[[actuators]]", "link", "1.0", 1), "actuators[1].link"),
    "actuator_position_short": (lambda t: set_key(t, "[[actuators]]", "position", "[0.0, 0.0]", 2),
                                "actuators[2].position"),
    "unknown_joint_key": (lambda t: add_line(t, "[[joints]]", "offset = 0.0", 2), "joints[2].offset"),
    "unknown_link_key": (lambda t: add_line(t, "[[links]]", "colour = 1", 0), "links[0].colour"),
    "unknown_top_level": (lambda t: add_line(t, None, 'colour = "blue"'), "colour"),
    "unknown_calibration_key": (lambda t: add_line(t, "[calibration]", "speed = 1.0"), "calibration.speed"),
    "five_links": (lambda t: drop_table(t, "[[links]]", 5), "links"),
    "five_actuators": (lambda t: drop_table(t, "[[actuators]]", 0), "actuators"),
    "seven_links": (lambda t: t.replace("# Actuators 1..6", "[[links]]\nmass = 0.1\ncom = [0.0, 0.0, 0.0]\n"
                                        'structure = { axis = "z", radius = 0.01, length = 0.01 }\n\n'
                                        "# Actuators 1..6", 1), "links"),
    "wrist_host": (lambda t: set_key(t, "[wrist]", "host_link", "5"), "wrist.host_link"),
    "wrist_joints": (lambda t: set_key(t, "[wrist]", "joints", "[4, 7]"), "wrist.joints"),
    "wrist_joints_empty": (lambda t: set_key(t, "[wrist]", "joints", "[]"), "wrist.joints"),
    "bad_syntax": (lambda t: set_key(t, None, "reach", "0.85.1"), "<file>"),
    "duplicate_key": (lambda t: add_line(t, "[[joints]]", "a = 0.0", 0), "<file>"),
}


@pytest.mark.parametrize("case", sorted(ARM_CASES))
def test_malformed_arm_file(case, tmp_path):
    edit, field = ARM_CASES[case]
    broken = edit(ARM_TEXT)
    assert broken != ARM_TEXT
    check_data_error(load_arm, tmp_path, f"arm_{case}.toml", broken, field)


def test_wrong_link_count_message_gives_counts(tmp_path):
    err = check_data_error(load_arm, tmp_path, "arm.toml", drop_table(ARM_TEXT, "[[links]]", 5), "links")
    assert "6 entries" in str(err) and "5 entries" in str(err)


def test_link_lighter_than_its_calibration_actuator(tmp_path):
    """A published link mass below the HD actuator it carries cannot be calibrated: the error
    names the file and the field (raised when the model is built, not by load_arm)."""
    path = tmp_path / "light.toml"
    path.write_text(set_key(ARM_TEXT, "[[links]]", "mass", "0.01", 1))
    arm = load_arm(path)
    with pytest.raises(CodesignError) as exc:
        ArmModel(arm)
    assert str(path) in str(exc.value) and "links[1].mass" in str(exc.value)


def test_unknown_arm_name():
    with pytest.raises(InputError, match="ur99"):
        load_arm("ur99")


# ---- one validation path for quantities (codesign.records.quantities) ------------------------------
@pytest.mark.parametrize("name,good,bad", [
    ("payload_kg", [0, 0.0, 1e4, "12.5"], [-1e-9, 1e4 * (1 + 1e-12), math.nan, math.inf, True, "x", None]),
    ("speed_m_s", [1e-9, 100.0], [0.0, -1.0, 100.0 + 1e-9, -math.inf]),
    ("acceleration_m_s2", [0.0, 1e3], [-0.1, 1e3 + 1e-9, math.nan]),
    ("reach_m", [0.01, 100.0], [0.0099, 100.01, math.inf]),
])
def test_quantities_accept_their_range_and_refuse_the_rest(name, good, bad):
    from codesign.records import quantities
    for v in good:
        assert quantities.check(name, v, option="--x") == float(v)
    for v in bad:
        with pytest.raises(InputError, match=r"^--x: expected a number in"):
            quantities.check(name, v, option="--x")
        with pytest.raises(DataError) as e:
            quantities.check(name, v, source="p.toml", field=f"task.{name}")
        assert str(e.value).startswith(f"p.toml: field 'task.{name}': expected a number in")


def test_quantity_lists_refuse_duplicates_and_emptiness():
    from codesign.records.quantities import check_values
    assert check_values("payload_kg", [3, 1, 2], option="--values") == [3.0, 1.0, 2.0]
    with pytest.raises(InputError, match="distinct.*2 twice"):
        check_values("payload_kg", [1, 2, 2.0], option="--values")
    with pytest.raises(InputError, match="at least one value"):
        check_values("payload_kg", [], option="--values")


# ---- physically possible URDF inertials (records.urdf._check_inertial) -------------------------------
def _rotated(moments, seed=0):
    """R diag(moments) R^T for a random rotation R (numpy QR), the tensor in rotated link axes."""
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q @ np.diag(moments) @ q.T


@pytest.mark.parametrize("moments,ok", [((1.0, 2.0, 3.0), True),       # the edge of the triangle: a thin plate
                                        ((1.0, 1.0, 1.0), True),
                                        ((0.1, 0.2, 3.0), False),     # 3 > 0.1 + 0.2: no mass distribution has it
                                        ((1.0, 2.0, 0.0), False),     # not positive definite
                                        ((-1.0, 2.0, 2.0), False)])
def test_urdf_inertia_must_be_a_possible_rigid_body(moments, ok):
    from codesign.records.urdf import _check_inertial
    I = _rotated(moments)
    if ok:
        _check_inertial("l", 2.0, I, "r.urdf")
    else:
        with pytest.raises(DataError, match=r"r.urdf: field 'link l.inertial.inertia'"):
            _check_inertial("l", 2.0, I, "r.urdf")


@pytest.mark.parametrize("mass", [-2.5, math.nan, math.inf])
def test_urdf_mass_message_gives_the_value(mass):
    from codesign.records.urdf import _check_inertial
    with pytest.raises(DataError) as e:
        _check_inertial("forearm", mass, np.eye(3), "r.urdf")
    assert "link forearm.inertial.mass" in str(e.value) and repr(mass) in str(e.value)
