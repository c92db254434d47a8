"""Data-entry fixes of issue 19: fit-actuator writes a self-contained catalogue with tied parameters tied,
urdf-placement chooses add_actuators where subtraction leaves no link mass (the Panda), and a warning
names the joints whose arm speed cap governs the motor. Baselines: the data files read with tomllib, the
URDF read by Pinocchio."""
import tomllib

import pytest

from codesign.cli import main
from codesign.errors import CodesignError, DataError
from codesign.records.catalogue import default_catalogue, load_catalogue
from codesign.records.fields import package_data_path
from codesign.records.readings import Readings

FIT = """
[actuator]
name = "planetary_fit"
base = "hd"
fit = {fit}

[[points]]
ratio = 36.0
torque = 40.0
mass = 1.45
output_inertia = 0.052

[[points]]
ratio = 80.0
torque = 150.0
mass = 4.3
output_inertia = 0.61

[[points]]
ratio = 100.0
torque = 300.0
mass = 8.2
output_inertia = 1.9
"""


def test_fit_actuator_catalogue_is_self_contained_and_tied(tmp_path, capsys):
    (tmp_path / "ds.toml").write_text(FIT.format(fit='["mass.tau_g_r_c", "mass.tau_m_c_ref", "inertia.k"]'))
    out = tmp_path / "fitted.toml"
    assert main(["fit-actuator", str(tmp_path / "ds.toml"), "--out", str(out)]) == 0
    doc = tomllib.loads(out.read_text())
    tech = doc["technologies"]["planetary_fit"]
    # tied: one quantity under two names for a conventional actuator
    assert tech["inertia"]["tau_g"] == tech["mass"]["tau_g_r_c"]
    # the motor is in the file, a copy of the base's packaged motor (motors.toml read independently)
    packaged = tomllib.loads(package_data_path("motors.toml").read_text())["motors"]
    hd_motor = tomllib.loads(package_data_path("actuators.toml").read_text())["technologies"]["hd"]["motor"]
    copy = doc["motors"][tech["motor"]]
    for k in ("max_speed", "base_speed", "max_power"):
        assert copy[k] == packaged[hd_motor][k]
    # it loads over the packaged catalogue without replacing any packaged entry
    notes = []
    cat = load_catalogue(str(out), notes=notes.append)
    assert notes == [] and cat.motor_of("planetary_fit").max_speed == packaged[hd_motor]["max_speed"]


def test_fit_actuator_refuses_both_tied_parameters(tmp_path):
    (tmp_path / "ds.toml").write_text(FIT.format(fit='["mass.tau_g_r_c", "inertia.tau_g"]'))
    from codesign.study.fit_actuator import load_fit_file
    with pytest.raises(DataError, match="actuator.fit.*same quantity"):
        load_fit_file(tmp_path / "ds.toml", default_catalogue())


@pytest.mark.pinocchio
def test_panda_skeleton_chooses_add_actuators(tmp_path, capsys):
    from codesign.cli.urdf_placement import choose_structure
    from codesign.model.arm_model import ArmModel
    from codesign.records.arm import load_arm
    from codesign.records.urdf import locate_distribution_file, placement_skeleton
    pin = pytest.importorskip("pinocchio")
    panda = locate_distribution_file("example-robot-data", "panda_description/urdf/panda.urdf")
    ur5 = locate_distribution_file("example-robot-data", "ur_description/urdf/ur5_robot.urdf")
    raw = placement_skeleton(panda, "panda_link0", "panda_link8")
    assert 'structure = "subtract_actuators"' in raw
    chosen = choose_structure(raw)
    assert 'structure = "add_actuators"' in chosen and "links[1].mass" in chosen
    assert "add_actuators" in capsys.readouterr().err
    # the reason holds in the URDF itself (Pinocchio): panda_link2 weighs less than the HD 100:1 actuator
    # sized for joint 3's rated torque (the actuator mass law, Eq 29, on the packaged hd record)
    from codesign.model import actuator_laws as act
    model = pin.buildModelFromUrdf(str(panda))
    m_link2 = model.inertias[model.getJointId("panda_joint2")].mass
    hd = default_catalogue().technology("hd")
    effort = model.effortLimit[model.joints[model.getJointId("panda_joint3")].idx_v]
    m_act = float(act.actuator_mass(hd, 100.0, float(effort), Readings(), default_catalogue().laws))
    assert m_link2 < m_act
    # the chosen file builds a model; the subtracting one does not
    for text, ok in ((chosen, True), (raw, False)):
        pl = tmp_path / f"p{int(ok)}.toml"
        pl.write_text(text.replace("reach = 1.0", "reach = 0.855"))
        if ok:
            assert ArmModel(load_arm(str(pl))).n == 7
        else:
            with pytest.raises(CodesignError, match="calibration actuators"):
                ArmModel(load_arm(str(pl)))
    # an arm whose links carry their actuators keeps subtract_actuators
    ur = placement_skeleton(ur5, "base_link", "tool0")
    assert choose_structure(ur) == ur


def test_speed_cap_warning_names_the_capped_joints(capsys):
    """HD at 50:1: the motor's joint speed max_speed / 50 exceeds the arm's 180 deg/s on every joint, so the
    cap governs (both read from the data files); MR joints are not capped (reading speed_cap)."""
    from codesign.model.speed_limits import capped_joints_of
    from codesign.records.arm import load_arm
    arm, cat = load_arm("ur5e"), default_catalogue()
    motors = tomllib.loads(package_data_path("motors.toml").read_text())["motors"]
    w = motors["kollmorgen_kbm"]["max_speed"] / 50
    caps = [j.max_speed for j in arm.joints]
    expect = [j + 1 for j, c in enumerate(caps) if w > c]
    hd = [cat.technology("hd")] * 6
    got = capped_joints_of(arm, hd, [50.0] * 6, Readings(), cat)
    assert [g[0] for g in got] == expect and expect
    assert all(g[2] == pytest.approx(w) for g in got)
    assert capped_joints_of(arm, hd, [50.0] * 6, Readings(speed_cap="none"), cat) == []
    assert capped_joints_of(arm, [cat.technology("gen2")] * 6, [50.0] * 6, Readings(), cat) == []
    assert main(["evaluate", "--tech", "hd", "--ratio", "50", "--samples", "1000", "--no-baseline"]) == 0
    assert "joint speed cap, not the motor" in capsys.readouterr().err
    assert main(["evaluate", "--tech", "hd", "--ratio", "50", "--samples", "1000", "--no-baseline",
                 "--set", "speed_cap=none"]) == 0
    assert "joint speed cap" not in capsys.readouterr().err


def test_bound_lines_print_a_unit_only_where_the_variable_has_one(capsys):
    """A ratio or share on a bound reads 'gear_ratios[1] = 5', a length 'reach = 0.85 m' (no stray '-')."""
    from types import SimpleNamespace
    from codesign.cli.solve import _print_explanation
    bound = {"bound": "lower", "price_per_unit": -0.5, "price_unit": "m/s of safe speed per +1 of x"}
    e = {"total_arm_mass_kg": 20.0, "structure_mass_kg": 12.0, "actuator_mass_kg": 8.0, "actuators_on_base": [],
         "variables_on_bounds": [{**bound, "variable": "gear_ratios[1]", "value": 5.0, "unit": "-"},
                                 {**bound, "variable": "reach", "value": 0.8500000004, "unit": "m"}],
         "active_constraints": []}
    _print_explanation(SimpleNamespace(explanation=e, warnings=[]))
    out = capsys.readouterr().out
    assert "gear_ratios[1] = 5  (price" in out and "reach = 0.85 m  (price" in out
