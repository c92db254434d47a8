"""`codesign calibrate`: the problem loader, recovery of known parameters, outputs, failure, readings files."""
from __future__ import annotations

import json
import textwrap

import numpy as np
import pandas as pd
import pytest

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("calibrate")]   # module fixtures: one worker

from codesign.calibrate.problem import load_calibration_problem
from codesign.cli import main
from codesign.errors import DataError
from codesign.metric.sampling import SampleSpec, draw
from codesign.model import ArmModel
from codesign.records.readings import Readings
from codesign.records.readings_file import load_readings_file

N_RAW = 800
Q = [0.1, -0.7, 1.2, 0.4, 0.9, 0.0]


def _median_mass(tech, ratio, readings, smooth=True):
    """M_gm (kg) with the direct symbolic model, pose by pose (independent of the compiled evaluator);
    smooth: the smooth median the fit uses (band 0.02), else the exact median."""
    from codesign.metric.smoothing import smooth_median
    s = draw(ArmModel(), SampleSpec(n_raw=N_RAW, seed=3))
    m = ArmModel(technologies=tech, readings=readings)
    p = m.design(ratio=ratio)
    x = np.array([float(m.f_m_max(q, p)) for q in s.q])
    return float(smooth_median(x, 0.02)[0]) if smooth else float(np.median(x))


def _problem(tmp_path, targets, free="", solver="", extra=""):
    text = textwrap.dedent(f"""\
        name = "test"
        {extra}
        [sample]
        n_raw = {N_RAW}
        seed = 3
        [solver]
        multistart = 2
        seed = 1
        tol = 1e-10
        {solver}
        {free or '''[calibration.structure_share]
        lower = 0.2
        upper = 1.0
        start = 0.9'''}
        """) + targets
    f = tmp_path / "cal.toml"
    f.write_text(text)
    return f


@pytest.fixture(scope="module")
def truth():
    """Targets made by the direct model at structure_share = 0.55."""
    r = Readings(structure_share=0.55)
    M2 = _median_mass("gen2", 57, r)
    M_ref = _median_mass("hd", 100, r)
    m = ArmModel(technologies="gen3", readings=r)
    mq = float(m.f_m_max(Q, m.design(ratio=114)))
    return {"M2": M2, "R2": M_ref / M2, "mq": mq, "M2_exact": _median_mass("gen2", 57, r, smooth=False)}


def _targets(truth):
    return textwrap.dedent(f"""
        [[targets]]
        quantity = "M_gm_kg"
        technology = "gen2"
        ratio = 57
        value = {truth['M2']!r}
        sigma = 0.01
        [[targets]]
        quantity = "R_100_HD"
        technology = "gen2"
        ratio = 57
        value = {truth['R2']!r}
        sigma = 0.01
        [[targets]]
        quantity = "reflected_mass_kg"
        technology = "gen3"
        ratio = 114
        q = {Q}
        value = {truth['mq']!r}
        sigma = 0.01
        """)


def test_recovers_a_known_structure_share(tmp_path, truth, capsys):
    f = _problem(tmp_path, _targets(truth))
    out = tmp_path / "out"
    assert main(["calibrate", str(f), "--out", str(out), "--quiet"]) == 0
    res = json.loads((out / "result.json").read_text())
    assert res["status"] == "converged" and "versions" in res and res["settings"]["sample"]["n_raw"] == N_RAW
    P = pd.read_csv(out / "parameters.csv")
    assert P.parameter.tolist() == ["structure_share"]
    assert P.value[0] == pytest.approx(0.55, abs=2e-4)
    T = pd.read_csv(out / "targets.csv")
    assert len(T) == 3 and (T.relative_residual.abs() < 1e-3).all()
    # the exact-median value at the fit is reported beside the smooth one that was fitted
    assert T.model_exact_median[0] == pytest.approx(truth["M2_exact"], rel=2e-3)
    assert len(res["singular_values_range_scaled"]) == 1 and res["singular_values_range_scaled"][0] > 0
    # the readings file holds the fitted value and evaluate accepts it
    rd = load_readings_file(out / "readings.toml")
    assert rd["structure_share"] == pytest.approx(P.value[0], rel=1e-6)
    capsys.readouterr()
    assert main(["evaluate", "--samples", str(N_RAW), "--seed", "3", "--tech", "gen2", "--ratio", "57", "--json",
                 "--readings-file", str(out / "readings.toml")]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["M_gm_kg"] == pytest.approx(truth["M2_exact"], rel=2e-3)
    assert r["readings"]["structure_share"] == pytest.approx(P.value[0], rel=1e-6)


def test_two_parameters_covariance_and_singular_values(tmp_path, truth):
    """Two parameters the targets can tell apart: both recovered, a finite covariance."""
    free = """[calibration.structure_share]
lower = 0.2
upper = 1.0
start = 0.8
[calibration.calibration_actuator_mass_scale]
lower = 0.5
upper = 1.3
start = 1.0
"""
    f = _problem(tmp_path, _targets(truth), free=free)
    out = tmp_path / "two"
    assert main(["calibrate", str(f), "--out", str(out), "--quiet", "--multistart", "1"]) == 0
    res = json.loads((out / "result.json").read_text())
    vals = {p["parameter"]: p["value"] for p in res["parameters"]}
    assert vals["structure_share"] == pytest.approx(0.55, abs=5e-3)
    assert vals["calibration_actuator_mass_scale"] == pytest.approx(1.0, abs=2e-2)
    cov = np.array(res["covariance"])
    assert cov.shape == (2, 2) and np.all(np.isfinite(cov)) and np.all(np.diag(cov) >= 0)
    assert len(res["singular_values_range_scaled"]) == 2


def test_failed_fit_exits_3_and_writes_no_readings(tmp_path, truth, capsys):
    f = _problem(tmp_path, _targets(truth), solver="max_iter = 1")
    out = tmp_path / "fail"
    assert main(["calibrate", str(f), "--out", str(out), "--quiet"]) == 3
    res = json.loads((out / "result.json").read_text())
    assert res["status"] == "failed" and not (out / "readings.toml").exists()
    assert "FAILED" in capsys.readouterr().err


@pytest.mark.parametrize("change,key", [
    ("[calibration.nonsense]\nlower = 0\nupper = 1\n", "calibration.nonsense"),
    ("[calibration.structure_share]\nlower = 0.9\nupper = 0.5\n", "calibration.structure_share.upper"),
    ("[calibration.structure_share]\nlower = 0.1\nupper = 2.0\n", "calibration.structure_share.upper"),
])
def test_bad_free_parameters_name_file_and_key(tmp_path, truth, change, key):
    f = _problem(tmp_path, _targets(truth), free=change)
    with pytest.raises(DataError) as e:
        load_calibration_problem(f)
    assert key in str(e.value) and str(f) in str(e.value)


@pytest.mark.parametrize("old,new,key", [
    ('quantity = "M_gm_kg"', 'quantity = "mass"', "targets[0].quantity"),
    ("sigma = 0.01", "sigma = -1", "targets[0].sigma"),
    ('technology = "gen2"', 'technology = "gen9"', "targets[0].technology"),
])
def test_bad_targets_name_file_and_key(tmp_path, truth, old, new, key):
    f = _problem(tmp_path, _targets(truth).replace(old, new, 1))
    with pytest.raises(DataError) as e:
        load_calibration_problem(f)
    assert key in str(e.value)


def test_preset_and_readings_file_in_problem_files(tmp_path):
    from codesign.problem.loader import load_problem
    (tmp_path / "r.toml").write_text('[readings]\nstructure_share = 0.4\nreflected_mass = "orientation_held"\n')
    import re
    # the default problem without its own readings table, so the ones appended here are the only ones
    text = re.sub(r"\[parameters\.readings\]\n(?:[^\[\n][^\n]*\n)*\n?", "", open("problems/default.toml").read())
    assert "[parameters" not in text and "[task]" in text
    f = tmp_path / "p.toml"
    f.write_text(text + '\n[parameters]\nreadings_file = "r.toml"\n[parameters.readings]\nstructure_share = 0.7\n')
    p = load_problem(f)
    assert p.readings.reflected_mass == "orientation_held"
    assert p.readings.structure_share == 0.7            # explicit readings win over the file
    g = tmp_path / "q.toml"
    g.write_text(text + '\n[parameters]\npreset = "paper"\n')
    from codesign.records.readings_file import preset_path
    assert load_problem(g).readings == Readings().replace(**load_readings_file(preset_path("paper")))
    for bad, key in (('readings_file = "missing.toml"', "parameters.readings_file"), ('preset = "nope"', "parameters.preset")):
        b = tmp_path / "bad.toml"
        b.write_text(text + f"\n[parameters]\n{bad}\n")
        with pytest.raises(DataError, match=key):
            load_problem(b)


def test_evaluate_with_the_paper_preset_prints_the_factor(capsys):
    from codesign.records.readings_file import preset_path
    pre = load_readings_file(preset_path("paper"))
    assert main(["evaluate", "--preset", "paper", "--tech", "gen3", "--ratio", "185", "--samples", str(N_RAW),
                 "--seed", "3", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    for k, v in pre.items():
        assert r["readings"][k] == (list(v) if isinstance(v, tuple) else v), k
    assert r["R_100_HD"] == pytest.approx(r["M_gm_reference_kg"] / r["M_gm_kg"], rel=1e-12) and r["R_100_HD"] > 1
    # the preset changes the model: the default readings give another M_gm
    assert main(["evaluate", "--tech", "gen3", "--ratio", "185", "--samples", str(N_RAW), "--seed", "3", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["M_gm_kg"] != pytest.approx(r["M_gm_kg"], rel=1e-3)
    assert main(["evaluate", "--preset", "nope", "--samples", "500"]) == 2
    assert "unknown preset" in capsys.readouterr().err
