"""No packaged-default fallbacks below records/: the model layer takes its records from the caller,
the calibration's models read the problem's catalogue, and the pose sample reads none."""
from __future__ import annotations

import ast
import json
import textwrap
from pathlib import Path

import numpy as np
import pytest

from codesign.calibrate import targets
from codesign.calibrate.problem import load_calibration_problem
from codesign.errors import DataError, InputError
from codesign.metric.evaluator_cache import EvaluatorCache
from codesign.metric.sampling import SampleSpec, draw
from codesign.model import ArmModel
from codesign.model import actuator_laws as act
from codesign.model.speed_limits import joint_speed_limit
from codesign.records.arm import load_arm
from codesign.records.catalogue import default_catalogue, load_catalogue
from codesign.records.fields import package_data_path
from codesign.records.readings import DEFAULT_READINGS

PKG = Path(__file__).resolve().parent.parent / "codesign"
Q = [0.1, -0.7, 1.2, 0.4, 0.9, 0.0]

# A planetary-gearbox actuator (docs/data-files.md's worked example), known only to a user catalogue.
from test_catalogue import PLANETARY  # noqa: E402  (the catalogue tests' worked example)


def _calls_of(path: Path, name: str) -> list:
    """(enclosing function, line) of every call of `name` in a module."""
    tree = ast.parse(path.read_text())
    out = []
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(fn):
                if isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", None)) == name:
                    out.append((fn.name, node.lineno))
    return out


def test_the_model_layer_resolves_no_packaged_records_but_at_the_api_boundary():
    found = {str(p.relative_to(PKG)): _calls_of(p, "default_catalogue") for p in sorted((PKG / "model").glob("*.py"))}
    found.update({f: _calls_of(PKG / f, "default_catalogue") for f in
                  ("metric/evaluator.py", "metric/registry.py", "calibrate/targets.py", "calibrate/problem.py",
                   "study/pareto.py")})
    calls = {f: c for f, c in found.items() if c}
    assert list(calls) == ["model/arm_model.py"] and [f for f, _ in calls["model/arm_model.py"]] == ["__init__"]


def test_actuator_laws_take_the_record_and_the_laws():
    cat = default_catalogue()
    with pytest.raises(InputError, match=r"tech: expected a Technology record \(Catalogue.technology\(name\)\), got 'hd'"):
        act.actuator_mass("hd", 100.0, 28.0, DEFAULT_READINGS, cat.laws)
    with pytest.raises(InputError, match="tech: expected a Technology record"):
        act.zeta_ref("gen2")
    with pytest.raises(TypeError, match="laws"):
        act.output_inertia(cat.technology("hd"), 100.0, 28.0, DEFAULT_READINGS)       # noqa


def test_joint_speed_limits_read_the_callers_motors(tmp_path):
    f = tmp_path / "fast.toml"
    f.write_text(PLANETARY.replace('motor = "kollmorgen_kbm"', 'motor = "fast"')      # its top-level source first
                 + '[motors.fast]\nmax_speed = 900.0\nbase_speed = 600.0\nmax_power = 400.0\nsource = "test"\n')
    cat = load_catalogue(f, notes=lambda msg: None)
    with pytest.raises(TypeError, match="catalogue"):
        joint_speed_limit(cat.technology("planetary"), 50.0, 10.0)                     # noqa
    w = joint_speed_limit(cat.technology("planetary"), 50.0, 100.0, "none", catalogue=cat)
    assert w == pytest.approx(900.0 / 50.0, rel=1e-15)           # the user's motor, r_p = 1


def _calibration_file(tmp_path, catalogue_line, technology="planetary"):
    (tmp_path / "planetary.toml").write_text(PLANETARY)
    f = tmp_path / "cal.toml"
    f.write_text(textwrap.dedent(f"""\
        name = "user catalogue"
        {catalogue_line}
        [sample]
        n_raw = 300
        seed = 3
        [calibration.structure_share]
        lower = 0.2
        upper = 1.0
        [[targets]]
        quantity = "reflected_mass_kg"
        technology = "{technology}"
        ratio = 50
        q = {Q}
        value = 2.0
        sigma = 0.1
        [[targets]]
        quantity = "M_gm_kg"
        technology = "{technology}"
        ratio = 50
        value = 2.0
        sigma = 0.1
        """))
    return f


def test_calibration_targets_read_the_problems_catalogue(tmp_path, monkeypatch):
    prob = load_calibration_problem(_calibration_file(tmp_path, 'catalogue = ["planetary.toml"]'))
    cat = load_catalogue(tmp_path / "planetary.toml", notes=lambda msg: None)
    assert prob.catalogue == cat and "planetary" in prob.catalogue.names
    # the direct model with the user's records, independently of TargetModel
    direct = ArmModel(prob.arm, "planetary", prob.readings, catalogue=cat)
    m_q = float(direct.f_m_max(Q, direct.design(ratio=50.0)))
    built = []

    class Stub:                        # the evaluator's model, without compiling it
        def __init__(self, model, sample):
            built.append(model)
            self.model = model

        def masses(self, p):
            return np.full(5, 1.5)
    monkeypatch.setattr(targets, "WorkspaceEvaluator", Stub)
    values = targets.TargetModel(prob).values(prob.readings)
    assert values[0][0] == pytest.approx(m_q, rel=1e-13)
    assert [m.catalogue.key for m in built] == [cat.key] and built[0].technologies == ("planetary",) * 6


def test_calibration_technologies_are_checked_against_the_problems_catalogue(tmp_path):
    with pytest.raises(DataError, match=r"targets\[0\]\.technology"):        # not a packaged technology
        load_calibration_problem(_calibration_file(tmp_path, ""))
    with pytest.raises(DataError) as e:
        load_calibration_problem(_calibration_file(tmp_path, 'catalogue = ["missing.toml"]'))
    assert "cal.toml" in str(e.value) and "catalogue" in str(e.value)


def test_the_pose_sample_needs_no_catalogue(tmp_path):
    """An arm calibrated with a technology of the user's catalogue samples like the same kinematics."""
    text = package_data_path("arms", "ur5e.toml").read_text()
    assert '[calibration]\ntechnology = "hd"' in text
    arm_file = tmp_path / "ur5e_planetary.toml"
    arm_file.write_text(text.replace('[calibration]\ntechnology = "hd"', '[calibration]\ntechnology = "planetary"'))
    (tmp_path / "planetary.toml").write_text(PLANETARY)
    cat = load_catalogue(tmp_path / "planetary.toml", notes=lambda msg: None)
    arm = load_arm(str(arm_file))
    spec = SampleSpec(n_raw=300, seed=11)
    s = EvaluatorCache(cat).sample(arm, spec)
    ref = draw(ArmModel(), spec)
    assert np.array_equal(s.q, ref.q) and np.array_equal(s.det, ref.det)
    assert ArmModel(arm, "planetary", catalogue=cat).kinematics.J.shape == (6, 6)
    with pytest.raises(InputError, match="unknown technology 'planetary'"):
        ArmModel(arm)                   # the packaged records alone cannot calibrate this arm


def test_calibrate_catalogue_option_merges_over_the_file(tmp_path, run_cli):
    """`codesign calibrate --catalogue FILE` gives the targets a technology the file does not list,
    and the result records the catalogue it read."""
    f = _calibration_file(tmp_path, "")
    prob = load_calibration_problem(f, extra_catalogues=[str(tmp_path / "planetary.toml")])
    assert "planetary" in prob.catalogue.names
    code, out, err = run_cli("calibrate", f, "--out", tmp_path / "out", "--multistart", 1,
                             "--catalogue", tmp_path / "planetary.toml", "--quiet")
    assert "targets[0].technology" not in err
    res = json.loads((tmp_path / "out" / "result.json").read_text())
    assert res["catalogue"]["sources"][-1].endswith("planetary.toml") and res["catalogue"]["key"] == prob.catalogue.key
    assert code in (0, 3)          # converged, or reported as not converged: never a half-written folder
