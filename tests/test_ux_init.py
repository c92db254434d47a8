"""`codesign init` writes a problem template that loads as `codesign solve` loads it, for the chosen arm,
technology and objective (checked against the arm files themselves)."""
import pytest

from codesign.cli import main
from codesign.problem.loader import load_problem
from codesign.records.arm import load_arm


@pytest.mark.parametrize("arm,tech,objective", [("ur10e", "gen3", "safe_speed"), ("ur3e", "hd", "M_gm_smooth"),
                                                ("examples/panda.placement.toml", "gen2", "achievable_safe_speed")])
def test_init_template_loads_with_the_choices(tmp_path, capsys, arm, tech, objective):
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    arm_arg = str(root / arm) if arm.endswith(".toml") else arm
    out = tmp_path / "study.toml"
    assert main(["init", str(out), "--arm", arm_arg, "--tech", tech, "--objective", objective]) == 0
    text = out.read_text()
    assert text.count("#") > 10                      # commented
    prob = load_problem(out)
    data = load_arm(arm_arg)
    assert prob.name == "study" and prob.objective.kind == objective
    assert prob.technologies == (tech,) * data.n
    torques = prob.variable("torques")
    assert list(torques.initial) == pytest.approx(data.rated_torques)
    assert list(torques.upper) == pytest.approx([2 * t for t in data.rated_torques])
    assert prob.task is not None and prob.task.payload_kg == 5.0
    ratio = prob.variable("gear_ratio")
    assert (ratio.lower[0], ratio.upper[0]) == ((50.0, 160.0) if tech == "hd" else (5.0, 200.0))


def test_init_refuses_to_overwrite_and_bad_names(tmp_path, capsys):
    out = tmp_path / "a.toml"
    out.write_text("keep")
    assert main(["init", str(out)]) == 2 and out.read_text() == "keep"
    assert "exists" in capsys.readouterr().err
    assert main(["init", str(tmp_path / "b.toml"), "--tech", "planetary"]) == 2
    assert "unknown technology 'planetary'" in capsys.readouterr().err
    assert not (tmp_path / "b.toml").exists()
    assert main(["init", str(out), "--force", "--region", "chest"]) == 0
    assert load_problem(out).objective.region == "chest"
