"""Problem files: every file in problems/ loads; malformed files fail with the file and key named."""
from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import pytest

from codesign import DataError
from codesign.problem import VARIABLE_UNITS, Problem, load_problem
from codesign.records.arm import load_arm
from codesign.records.readings import DEFAULT_READINGS
from codesign.metric.sampling import DEFAULT_N_RAW, SampleSpec

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
# calibrate_*.toml are calibration problems (codesign calibrate), not design problems
FILES = sorted(f for f in PROBLEMS.glob("*.toml") if not f.name.startswith("calibrate_"))
CALIBRATION_FILES = sorted(PROBLEMS.glob("calibrate_*.toml"))

BASE = """
[problem]
name = "t"
technology = "gen2"

[variables.gear_ratio]
lower = 5.0
upper = 200.0
initial = 50.0
unit = "-"

[objective]
kind = "M_gm_smooth"
"""


def write(tmp_path, text, name="bad.toml"):
    f = tmp_path / name
    f.write_text(text)
    return f


# ---- the shipped files ----------------------------------------------------------------

def test_problem_files_exist():
    names = {f.stem for f in FILES}
    expected = {f"ur5e_{kind}_{t}" for kind in ("global_ratio", "per_joint", "wrist_at_elbow")
                for t in ("hd", "gen1", "gen2", "gen3")}
    expected |= {"ur5e_reach_gen2", "codesign_gen2_speed", "codesign_gen3_speed", "default"}
    assert expected <= names


@pytest.mark.parametrize("path", CALIBRATION_FILES, ids=lambda p: p.name)
def test_every_calibration_problem_file_loads(path):
    from codesign.calibrate.problem import load_calibration_problem
    c = load_calibration_problem(path)
    assert c.free and c.targets and c.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_every_problem_file_loads(path):
    p = load_problem(path)
    assert isinstance(p, Problem)
    assert p.name == path.stem
    assert p.description.startswith(("Analysis (", "Beyond analyses", "Quick default"))
    assert p.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert p.variables and len(p.technologies) == load_arm(p.arm).n
    for v in p.variables:
        assert v.unit == VARIABLE_UNITS[v.name]
        assert v.lower.shape == v.upper.shape == v.initial.shape == (v.size,)
        assert np.all(v.lower <= v.initial) and np.all(v.initial <= v.upper)
        assert p.variable(v.name) is v
    assert p.variable("nonexistent") is None
    assert p.solver.multistart >= 1


def test_a_shipped_problem_on_a_non_ur_arm():
    p = load_problem(PROBLEMS / "panda_global_ratio_gen2.toml")
    arm = load_arm(p.arm)
    assert arm.name == "Panda" and arm.n == 7 and p.technologies == ("gen2",) * 7
    assert "Gaz" in arm.source and "Franka" in arm.source


def test_global_ratio_bounds_follow_the_paper():
    for t in ("gen1", "gen2", "gen3"):
        v = load_problem(PROBLEMS / f"ur5e_global_ratio_{t}.toml").variable("gear_ratio")
        assert (v.size, v.lower.tolist(), v.upper.tolist()) == (1, [5.0], [200.0])
    p = load_problem(PROBLEMS / "ur5e_global_ratio_hd.toml")
    v = p.variable("gear_ratio")
    assert (v.lower.tolist(), v.upper.tolist(), v.unit) == ([50.0], [160.0], "-")
    assert p.technologies == ("hd",) * 6 and p.objective.kind == "M_gm_smooth"
    assert p.objective.region == "hands_and_fingers" and p.solver.multistart == 4
    assert p.sample == SampleSpec() and p.readings == DEFAULT_READINGS and p.fixed == {}
    with pytest.raises(ValueError):          # bounds are read-only
        v.lower[0] = 1.0


def test_per_joint_wrist_reach_files():
    v = load_problem(PROBLEMS / "ur5e_per_joint_gen3.toml").variable("gear_ratios")
    assert v.size == 6 and v.lower.tolist() == [5.0] * 6 and v.upper.tolist() == [200.0] * 6
    p = load_problem(PROBLEMS / "ur5e_wrist_at_elbow_gen2.toml")
    assert p.wrist_delocalised and p.fixed == {"wrist_position": 1.0}
    p = load_problem(PROBLEMS / "ur5e_reach_gen2.toml")
    assert p.fixed == {"reach": 0.6} and not p.wrist_delocalised


def test_codesign_file():
    p = load_problem(PROBLEMS / "codesign_gen2_speed.toml")
    assert [v.name for v in p.variables] == ["gear_ratios", "reach", "torques", "wrist_position"]
    t = p.variable("torques")
    assert t.unit == "N m" and t.size == 6
    # the task sizes the torques: a bound far below what holding 5 kg at 0.85 m needs (~40 N m at joint 2)
    assert t.lower.tolist() == [2.0] * 6 and t.upper.tolist() == [400.0] * 3 + [100.0] * 3
    assert t.initial.tolist() == [150.0] * 3 + [28.0] * 3
    r = p.variable("reach")
    assert r.unit == "m" and (r.lower[0], r.upper[0]) == (0.6, 1.0)
    assert p.objective.kind == "achievable_safe_speed"
    c = p.constraints
    assert c.motor_speed_limits and c.min_reachable_fraction == 0.5 and c.payload_kg is None
    assert c.torque_safety_factor == 1.0 and c.max_M_gm_kg is None
    assert p.solver.multistart == 6 and p.wrist_delocalised
    # the task keeps the UR5e's reach and carries its rated payload; the reach bound it sets is explained
    assert (p.task.reach_m, p.task.payload_kg, p.task.acceleration_m_s2) == (0.85, 5.0, 4.0)
    assert "reach_m" in r.bound_reason("lower")


def test_every_ratio_bound_of_a_shipped_problem_says_why():
    """The gearing bounds are the paper's practical limits (section 2.7): every shipped file says so,
    so an optimum on one of them is reported with its reason."""
    for f in FILES:
        p = load_problem(f)
        for v in p.variables:
            if v.name in ("gear_ratio", "gear_ratios"):
                assert "section 2.7" in v.bound_reason("lower") and "section 2.7" in v.bound_reason("upper"), f.name
            if v.name == "wrist_position":
                assert "elbow" in v.bound_reason("upper"), f.name
            if v.name == "reach":       # kept by the task's reach_m, or bounded by the task path's layout
                kept = p.task is not None and p.task.reach_m is not None
                assert v.bound_reason("lower") and (kept or p.task_path is not None and v.bound_reason("upper")), f.name


# ---- parsed values of a full file -------------------------------------------------------

FULL = """
[problem]
name = "full"
description = "all keys"
arm = "ur5e"
technology = ["hd", "hd", "hd", "gen2", "gen2", "gen2"]
wrist_delocalised = true

[variables.torques]
lower = [10, 10, 10, 5, 5, 5]
upper = 300
initial = [150, 150, 150, 28, 28, 28]
unit = "N m"

[variables.wrist_position]
lower = 0
upper = 1
unit = "-"

[parameters]
gear_ratio = 80
reach = 0.7

[parameters.readings]
collision_model = "paper_eq1"
clutch_mass_exponent = 0.54
contact = "quasi_static"

[objective]
kind = "safe_speed"
region = "chest"
smoothing = 0.05

[constraints]
motor_speed_limits = true
min_reachable_fraction = 1.0
payload_kg = 0
torque_safety_factor = 1.5
max_M_gm_kg = 10

[sample]
n_raw = 2000
seed = 3
det_threshold = 0.01
joint_ranges_deg = [[0, 90], [-90, 90], [-180, 180], [-45, 45]]

[solver]
multistart = 2
seed = 7
print_level = 5

[solver.ipopt]
tol = 1e-9
max_iter = 50
mu_strategy = "adaptive"
"""


def test_full_file_values(tmp_path):
    f = write(tmp_path, FULL, "full.toml")
    p = load_problem(f)
    assert p.path == str(f) and p.sha256 == hashlib.sha256(f.read_bytes()).hexdigest()
    assert p.technologies == ("hd",) * 3 + ("gen2",) * 3 and p.arm == "ur5e"
    t = p.variable("torques")
    assert t.lower.dtype == float and t.upper.tolist() == [300.0] * 6
    w = p.variable("wrist_position")
    assert w.initial.tolist() == [0.5]                      # default: mid-range
    assert p.fixed == {"gear_ratios": (80.0,) * 6, "reach": 0.7}
    assert p.readings == DEFAULT_READINGS.replace(collision_model="paper_eq1", clutch_mass_exponent=0.54,
                                                  contact="quasi_static")
    assert p.objective.kind == "safe_speed" and p.objective.region == "chest" and p.objective.smoothing == 0.05
    c = p.constraints
    assert (c.min_reachable_fraction, c.payload_kg, c.torque_safety_factor, c.max_M_gm_kg) == (1.0, 0.0, 1.5, 10.0)
    s = p.sample
    assert (s.n_raw, s.seed, s.det_threshold) == (2000, 3, 0.01)
    np.testing.assert_allclose(np.array(s.ranges), np.radians([[0, 90], [-90, 90], [-180, 180], [-45, 45]]),
                               rtol=0, atol=1e-15)
    assert s.ranges[0][1] == pytest.approx(math.pi / 2)
    assert p.solver.multistart == 2 and p.solver.seed == 7 and p.solver.print_level == 5
    assert p.solver.ipopt == {"tol": 1e-9, "max_iter": 50, "mu_strategy": "adaptive"}


def test_defaults(tmp_path):
    p = load_problem(write(tmp_path, BASE, "base.toml"))
    assert p.arm == "ur5e" and p.description == "" and not p.wrist_delocalised
    assert p.objective.region == "hands_and_fingers" and p.objective.smoothing == 0.02
    c = p.constraints
    assert c.motor_speed_limits and c.min_reachable_fraction is None and c.payload_kg is None
    assert c.torque_safety_factor == 1.0 and c.max_M_gm_kg is None
    assert p.sample.n_raw == DEFAULT_N_RAW and p.sample == SampleSpec()
    assert (p.solver.multistart, p.solver.seed, p.solver.ipopt, p.solver.print_level) == (4, 0, {}, 0)
    assert p.readings == DEFAULT_READINGS


def test_gear_ratios_parameter_and_default_initial(tmp_path):
    text = BASE.replace("[variables.gear_ratio]\nlower = 5.0\nupper = 200.0\ninitial = 50.0\nunit = \"-\"",
                        "[variables.torques]\nlower = 10\nupper = 1000\nunit = \"N m\"") + \
        "\n[parameters]\ngear_ratios = [10, 20, 30, 40, 50, 60]\n"
    p = load_problem(write(tmp_path, text, "t.toml"))
    assert p.fixed == {"gear_ratios": (10.0, 20.0, 30.0, 40.0, 50.0, 60.0)}
    np.testing.assert_allclose(p.variable("torques").initial, [100.0] * 6)   # geometric mid-range


def test_relative_arm_path_resolved_against_problem_dir(tmp_path):
    from codesign.records.fields import package_data_path
    sub = tmp_path / "arms"
    sub.mkdir()
    (sub / "myarm.toml").write_bytes(package_data_path("arms", "ur5e.toml").read_bytes())
    pdir = tmp_path / "probs"
    pdir.mkdir()
    f = write(pdir, BASE.replace('name = "t"', 'name = "t"\narm = "../arms/myarm.toml"'), "p.toml")
    p = load_problem(f)
    assert Path(p.arm).resolve() == (sub / "myarm.toml").resolve()


def test_problems_compare_by_value():
    a = load_problem(PROBLEMS / "codesign_gen3_speed.toml")
    b = load_problem(PROBLEMS / "codesign_gen3_speed.toml")
    assert a == b and a.variables == b.variables and hash(a.variables[0]) == hash(b.variables[0])
    assert a != load_problem(PROBLEMS / "codesign_gen2_speed.toml")


def test_loading_writes_nothing(tmp_path):
    f = write(tmp_path, FULL, "full.toml")
    before = sorted(tmp_path.iterdir())
    load_problem(f)
    assert sorted(tmp_path.iterdir()) == before


# ---- malformed files --------------------------------------------------------------------

def _sub(old, new):
    assert old in BASE
    return BASE.replace(old, new)


MALFORMED = {
    "bad_toml": (BASE + "\n[objective\n", "<file>"),
    "bad_toml_syntax": (_sub("lower = 5.0", "lower = = 5.0"), "<file>"),
    "duplicate_table": (BASE + '\n[objective]\nkind = "MRM"\n', "<file>"),
    "unknown_top_level": (BASE + "\n[extras]\nx = 1\n", "extras"),
    "unknown_problem_key": (_sub('name = "t"', 'name = "t"\ncolour = "red"'), "problem.colour"),
    "unknown_variable_key": (_sub('unit = "-"', 'unit = "-"\nstep = 1'), "variables.gear_ratio.step"),
    "unknown_variable": (BASE + '\n[variables.length]\nlower = 1\nupper = 2\nunit = "m"\n', "variables.length"),
    "missing_name": (_sub('name = "t"\n', ""), "problem.name"),
    "missing_problem": (_sub('[problem]\nname = "t"\ntechnology = "gen2"\n', ""), "problem"),
    "missing_kind": (_sub('kind = "M_gm_smooth"', 'region = "chest"'), "objective.kind"),
    "no_variables": (_sub('[variables.gear_ratio]\nlower = 5.0\nupper = 200.0\ninitial = 50.0\nunit = "-"\n',
                          "[variables]\n"), "variables"),
    "lower_gt_upper": (_sub("lower = 5.0", "lower = 500.0"), "variables.gear_ratio.lower"),
    "initial_outside": (_sub("initial = 50.0", "initial = 250.0"), "variables.gear_ratio.initial"),
    "nonpositive_ratio": (_sub("lower = 5.0", "lower = 0.0"), "variables.gear_ratio.lower"),
    "nonnumeric_bound": (_sub("upper = 200.0", 'upper = "200"'), "variables.gear_ratio.upper"),
    "bool_bound": (_sub("upper = 200.0", "upper = true"), "variables.gear_ratio.upper"),
    "nan_bound": (_sub("upper = 200.0", "upper = nan"), "variables.gear_ratio.upper"),
    "unit_missing": (_sub('unit = "-"\n', ""), "variables.gear_ratio.unit"),
    "ratio_wrong_unit": (_sub('unit = "-"', 'unit = "rad"'), "variables.gear_ratio.unit"),
    "reach_in_mm": (BASE + '\n[variables.reach]\nlower = 500\nupper = 1300\nunit = "mm"\n', "variables.reach.unit"),
    "reach_in_cm": (BASE + '\n[variables.reach]\nlower = 50\nupper = 130\nunit = "cm"\n', "variables.reach.unit"),
    "reach_nonpositive": (BASE + '\n[variables.reach]\nlower = -0.5\nupper = 1.3\nunit = "m"\n',
                          "variables.reach.lower"),
    "torques_wrong_unit": (BASE + '\n[variables.torques]\nlower = 1\nupper = 100\nunit = "Nm"\n',
                           "variables.torques.unit"),
    "torques_zero": (BASE + '\n[variables.torques]\nlower = 0\nupper = 100\nunit = "N m"\n',
                     "variables.torques.lower"),
    "list_wrong_length": (BASE + '\n[variables.torques]\nlower = [1, 1, 1]\nupper = 100\nunit = "N m"\n',
                          "variables.torques.lower"),
    "list_for_scalar_variable": (_sub("lower = 5.0", "lower = [5.0, 5.0, 5.0, 5.0, 5.0, 5.0]"),
                                 "variables.gear_ratio.lower"),
    "list_nonnumeric_item": (BASE + '\n[variables.torques]\nlower = [1, 1, 1, 1, "a", 1]\nupper = 100\n'
                             'unit = "N m"\n', "variables.torques.lower"),
    "wrist_without_delocalised": (BASE + '\n[variables.wrist_position]\nlower = 0\nupper = 1\nunit = "-"\n',
                                  "variables.wrist_position"),
    "wrist_outside_unit_interval": (_sub('technology = "gen2"', 'technology = "gen2"\nwrist_delocalised = true')
                                    + '\n[variables.wrist_position]\nlower = 0\nupper = 1.5\nunit = "-"\n',
                                    "variables.wrist_position.upper"),
    "fixed_wrist_without_delocalised": (BASE + "\n[parameters]\nwrist_position = 1.0\n", "parameters.wrist_position"),
    "fixed_wrist_outside": (_sub('technology = "gen2"', 'technology = "gen2"\nwrist_delocalised = true')
                            + "\n[parameters]\nwrist_position = 2.0\n", "parameters.wrist_position"),
    "unknown_technology": (_sub('technology = "gen2"', 'technology = "gen4"'), "problem.technology"),
    "technology_list_wrong_length": (_sub('technology = "gen2"', 'technology = ["gen2", "hd"]'),
                                     "problem.technology"),
    "unknown_arm": (_sub('name = "t"', 'name = "t"\narm = "ur99"'), "problem.arm"),
    "unknown_region": (_sub('kind = "M_gm_smooth"', 'kind = "M_gm_smooth"\nregion = "elbow"'), "objective.region"),
    "unknown_kind": (_sub('kind = "M_gm_smooth"', 'kind = "M_gm_mean"'), "objective.kind"),
    "bad_smoothing": (_sub('kind = "M_gm_smooth"', 'kind = "M_gm_smooth"\nsmoothing = 0'), "objective.smoothing"),
    "variable_also_fixed": (BASE + "\n[parameters]\ngear_ratios = [50, 50, 50, 50, 50, 50]\n",
                            "parameters.gear_ratios"),
    "variable_also_fixed_scalar": (BASE + "\n[parameters]\ngear_ratio = 50\n", "parameters.gear_ratio"),
    "ratio_and_ratios": (BASE + '\n[variables.gear_ratios]\nlower = 5\nupper = 200\nunit = "-"\n',
                         "variables.gear_ratios"),
    "fixed_ratio_and_ratios": (_sub('[variables.gear_ratio]\nlower = 5.0\nupper = 200.0\ninitial = 50.0\nunit = "-"',
                                    '[variables.reach]\nlower = 0.5\nupper = 1\nunit = "m"')
                               + "\n[parameters]\ngear_ratio = 50\ngear_ratios = 60\n", "parameters.gear_ratios"),
    "fixed_torques_wrong_length": (BASE + "\n[parameters]\ntorques = [150, 150]\n", "parameters.torques"),
    "unknown_parameter": (BASE + "\n[parameters]\nmass = 3\n", "parameters.mass"),
    "unknown_reading": (BASE + "\n[parameters.readings]\nfoo = 1\n", "parameters.readings.foo"),
    "bad_reading_choice": (BASE + '\n[parameters.readings]\ncontact = "sliding"\n', "parameters.readings.contact"),
    "bad_reading_number": (BASE + "\n[parameters.readings]\nmechanical_efficiency = 1.5\n",
                           "parameters.readings.mechanical_efficiency"),
    "bad_reading_type": (BASE + "\n[parameters.readings]\nclutch_mass_exponent = true\n",
                         "parameters.readings.clutch_mass_exponent"),
    "multistart_zero": (BASE + "\n[solver]\nmultistart = 0\n", "solver.multistart"),
    "multistart_float": (BASE + "\n[solver]\nmultistart = 2.5\n", "solver.multistart"),
    "print_level_high": (BASE + "\n[solver]\nprint_level = 13\n", "solver.print_level"),
    "negative_solver_seed": (BASE + "\n[solver]\nseed = -1\n", "solver.seed"),
    "ipopt_bad_value": (BASE + "\n[solver.ipopt]\ntol = [1, 2]\n", "solver.ipopt.tol"),
    "unknown_solver_key": (BASE + "\n[solver]\nthreads = 4\n", "solver.threads"),
    "fraction_zero": (BASE + "\n[constraints]\nmin_reachable_fraction = 0.0\n", "constraints.min_reachable_fraction"),
    "fraction_above_one": (BASE + "\n[constraints]\nmin_reachable_fraction = 1.2\n",
                           "constraints.min_reachable_fraction"),
    "fraction_without_speed_limits": (BASE + "\n[constraints]\nmotor_speed_limits = false\n"
                                      "min_reachable_fraction = 0.5\n", "constraints.min_reachable_fraction"),
    "achievable_without_speed_limits": (_sub('kind = "M_gm_smooth"', 'kind = "achievable_safe_speed"')
                                        + "\n[constraints]\nmotor_speed_limits = false\n",
                                        "constraints.motor_speed_limits"),
    "negative_payload": (BASE + "\n[constraints]\npayload_kg = -1\n", "constraints.payload_kg"),
    "zero_safety_factor": (BASE + "\n[constraints]\ntorque_safety_factor = 0\n", "constraints.torque_safety_factor"),
    "zero_max_M_gm": (BASE + "\n[constraints]\nmax_M_gm_kg = 0\n", "constraints.max_M_gm_kg"),
    "speed_limits_not_bool": (BASE + '\n[constraints]\nmotor_speed_limits = "yes"\n',
                              "constraints.motor_speed_limits"),
    "n_raw_zero": (BASE + "\n[sample]\nn_raw = 0\n", "sample.n_raw"),
    "unknown_sample_key": (BASE + "\n[sample]\nfixed = [0, 0]\n", "sample.fixed"),
    "joint_ranges_wrong_count": (BASE + "\n[sample]\njoint_ranges_deg = [[0, 90], [0, 90]]\n",
                                 "sample.joint_ranges_deg"),
    "joint_range_reversed": (BASE + "\n[sample]\njoint_ranges_deg = [[0, 90], [90, -90], [0, 90], [0, 90]]\n",
                             "sample.joint_ranges_deg[1]"),
    "negative_det_threshold": (BASE + "\n[sample]\ndet_threshold = -0.1\n", "sample.det_threshold"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_file_names_file_and_key(tmp_path, case):
    text, key = MALFORMED[case]
    f = write(tmp_path, text, f"{case}.toml")
    with pytest.raises(DataError) as exc:
        load_problem(f)
    msg = str(exc.value)
    assert str(f) in msg, msg
    assert f"'{key}'" in msg, msg
    assert exc.value.field == key
    assert "expected" in msg


def test_malformed_count():
    assert len(MALFORMED) >= 15


def test_messages_say_what_was_expected(tmp_path):
    def err(case):
        with pytest.raises(DataError) as exc:
            load_problem(write(tmp_path, MALFORMED[case][0], f"{case}.toml"))
        return str(exc.value)
    assert 'expected "m"' in err("reach_in_mm") and "'mm'" in err("reach_in_mm")
    assert 'expected "N m"' in err("torques_wrong_unit")
    for name in ("gen1", "gen2", "gen3", "hd"):
        assert name in err("unknown_technology")
    for kind in ("M_gm", "M_gm_smooth", "MRM", "safe_speed", "achievable_safe_speed"):
        assert kind in err("unknown_kind")
    assert "hands_and_fingers" in err("unknown_region")
    assert "transient" in err("bad_reading_choice")
    assert "list of 6" in err("list_wrong_length")
    assert "M_gm_smooth" in err("missing_kind")
    assert "valid TOML" in err("bad_toml_syntax")


def test_missing_file(tmp_path):
    f = tmp_path / "nope.toml"
    with pytest.raises(DataError, match="nope.toml"):
        load_problem(f)


# ---- reasons for bounds ------------------------------------------------------------------

def test_bound_reasons_are_read_per_side(tmp_path):
    text = _sub('unit = "-"', 'unit = "-"\nupper_reason = "the paper\'s practical limit"')
    v = load_problem(write(tmp_path, text, "r.toml")).variable("gear_ratio")
    assert (v.bound_reason("upper"), v.bound_reason("lower")) == ("the paper's practical limit", "")
    assert v != load_problem(write(tmp_path, BASE, "b.toml")).variable("gear_ratio")   # reasons compare


def test_bound_reason_must_be_text(tmp_path):
    with pytest.raises(DataError) as exc:
        load_problem(write(tmp_path, _sub('unit = "-"', 'unit = "-"\nlower_reason = 5'), "r.toml"))
    assert exc.value.field == "variables.gear_ratio.lower_reason" and "string" in str(exc.value)
