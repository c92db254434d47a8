"""A yardstick in every answer (issue 19): the reference design compared on the same sample, what the body
region leaves to the design, and the payload's place in the safe speed. Baselines: the Python API on
the same sample, the ISO/TS 15066 closed forms."""
import csv
import json
import math

import numpy as np
import pytest

from codesign.cli import main
from codesign.metric.sampling import SampleSpec
from codesign.metric.workspace import evaluate
from codesign.records.catalogue import default_catalogue
from codesign.records.readings import Readings

pytestmark = pytest.mark.xdist_group("ux_baseline")     # its module fixture is costly: one worker runs the module

SPEC = SampleSpec(n_raw=2000, seed=3)
CLI_SAMPLE = ["--samples", "2000", "--seed", "3"]


def _evaluate_json(capsys, *args):
    assert main(["evaluate", *CLI_SAMPLE, "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


def test_evaluate_baseline_is_hd_100_on_the_same_sample(capsys):
    res = _evaluate_json(capsys, "--tech", "gen3", "--ratio", "120", "--region", "chest")
    ref = evaluate("hd", ratio=100, region="chest", spec=SPEC)            # the API, independently
    rows = {r["metric"]: r for r in res["baseline"]["comparison"]}
    for key in ("M_gm_kg", "MRM_kg", "safe_speed_m_s", "median_achievable_safe_speed_m_s", "reachable_fraction"):
        assert rows[key]["baseline"] == pytest.approx(ref[key], rel=1e-12), key
        assert rows[key]["design"] == pytest.approx(res[key], rel=1e-12)
        assert rows[key]["factor"] == pytest.approx(res[key] / ref[key], rel=1e-12)
        assert rows[key]["difference"] == pytest.approx(res[key] - ref[key], rel=1e-12, abs=1e-15)
    # Eq 54's reference M_gm is the baseline's M_gm: the two definitions agree
    assert rows["M_gm_kg"]["baseline"] == pytest.approx(res["M_gm_reference_kg"], rel=1e-12)
    assert res["baseline"]["technology"] == "hd" and res["baseline"]["gear_ratio"] == 100


def test_region_effect_matches_the_closed_form(capsys):
    """Halving m_R multiplies the ISO reduced-mass safe speed by sqrt(2 (M/2 + m_H) / (M + m_H))."""
    res = _evaluate_json(capsys, "--tech", "gen2", "--ratio", "57")
    eff = res["region_effect"]
    M = res["M_gm_kg"]
    cat = default_catalogue()
    for row in eff["regions"]:
        mH = cat.region(row["region"]).m_H
        assert row["speed_gain_if_M_gm_halved"] == pytest.approx(math.sqrt(2 * (M / 2 + mH) / (M + mH)) - 1, rel=1e-12)
    hands = cat.region("hands_and_fingers").m_H
    assert eff["region"] == "hands_and_fingers" and eff["capped_by_region"] == (
        math.sqrt(2 * (M / 2 + hands) / (M + hands)) - 1 < 0.05)
    heaviest = max(r.m_H for r in cat.regions.values())
    assert cat.region(eff["matters_most"]).m_H == heaviest
    capsys.readouterr()
    assert main(["evaluate", *CLI_SAMPLE, "--tech", "gen2", "--ratio", "57"]) == 0
    out = capsys.readouterr().out
    assert "against the reference design" in out and "the body region caps the safe speed" in out


@pytest.mark.slow
def test_payload_in_effective_mass_follows_iso_annex_a(capsys):
    """Off (default): the payload leaves the safe speed unchanged. On: m_R = M_gm + m_L in the reduced mass
    mu = m_R m_H / (m_R + m_H), v = F / sqrt(k mu) (ISO/TS 15066 Annex A, Eq A.4)."""
    off = _evaluate_json(capsys, "--tech", "gen2", "--ratio", "57", "--payload-kg", "3")
    on = _evaluate_json(capsys, "--tech", "gen2", "--ratio", "57", "--payload-kg", "3",
                        "--set", "payload_in_effective_mass=true")
    bare = _evaluate_json(capsys, "--tech", "gen2", "--ratio", "57")
    reg = default_catalogue().region("hands_and_fingers")
    assert off["payload_in_effective_mass"] is False and on["payload_in_effective_mass"] is True
    assert off["task_payload_kg"] == on["task_payload_kg"] == 3.0
    assert off["safe_speed_m_s"] == pytest.approx(bare["safe_speed_m_s"], rel=1e-12)
    m = on["M_gm_kg"] + 3.0
    mu = m * reg.m_H / (m + reg.m_H)
    assert on["safe_speed_m_s"] == pytest.approx(reg.F_transient / math.sqrt(reg.k * mu), rel=1e-12)
    assert on["M_gm_kg"] == pytest.approx(off["M_gm_kg"], rel=1e-12)         # the reflected mass itself is the arm's
    # the per-pose programs carry it too: the share of poses where the motors reach v_safe can only rise
    assert on["reachable_fraction"] >= off["reachable_fraction"]
    assert "not in the effective mass" in off["payload_effect"] and "M_gm + 3 kg" in on["payload_effect"]


def test_reading_accepts_command_line_and_toml_spellings():
    assert Readings(payload_in_effective_mass="true").payload_in_effective_mass is True
    assert Readings(payload_in_effective_mass=False).payload_in_effective_mass is False
    from codesign.errors import InputError
    with pytest.raises(InputError, match="payload_in_effective_mass"):
        Readings(payload_in_effective_mass="maybe")


PROBLEM = """
[problem]
name = "ux_small"
arm = "ur5e"
technology = "gen2"

[variables.gear_ratio]
lower = 5.0
upper = 200.0
initial = 50.0
unit = "-"

[variables.torques]
lower = 2.0
upper = [400.0, 400.0, 400.0, 100.0, 100.0, 100.0]
initial = [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
unit = "N m"

[objective]
kind = "safe_speed"
region = "hands_and_fingers"

[constraints]
payload_kg = 3.0

[sample]
n_raw = 2000
seed = 3

[solver]
multistart = 2
seed = 0
print_level = 0
presolve_poses = 0
"""


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    d = tmp_path_factory.mktemp("ux")
    (d / "p.toml").write_text(PROBLEM)
    import subprocess
    import sys
    import os
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    p = subprocess.run([sys.executable, "-m", "codesign.cli", "solve", str(d / "p.toml"), "--out", str(d / "o"),
                        "--tech", "gen3", "--set", "collision_model=paper_eq1"], capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": str(root)}, timeout=900)
    assert p.returncode == 0, p.stderr
    return d, p.stdout, json.loads((d / "o" / "result.json").read_text())


@pytest.mark.slow
def test_solve_baseline_overrides_and_numbering(solved):
    d, out, r = solved
    # the overrides are applied and recorded
    assert r["overrides"] == {"technology": "gen3", "readings": {"collision_model": "paper_eq1"}}
    assert r["provenance"]["technologies"] == ["gen3"] * 6
    assert r["provenance"]["readings"]["collision_model"] == "paper_eq1"
    # the baseline is the arm's HD 100:1 on the solve's sample, under the solve's readings (API baseline)
    ref = evaluate("hd", ratio=100, region="hands_and_fingers", spec=SPEC,
                   readings=Readings(collision_model="paper_eq1"), payload_kg=3.0)
    rows = {row["metric"]: row for row in r["baseline"]["comparison"]}
    assert rows["M_gm_kg"]["baseline"] == pytest.approx(ref["M_gm_kg"], rel=1e-12)
    assert rows["safe_speed_m_s"]["baseline"] == pytest.approx(ref["safe_speed_m_s"], rel=1e-12)
    assert rows["safe_speed_m_s"]["design"] == pytest.approx(r["metrics"]["safe_speed_m_s"], rel=1e-12)
    assert ("reachable_fraction" in rows) == ("reachable_fraction" in r["metrics"])   # compared only if reported
    assert "against the reference design" in out
    # one numbering: starts from 1 in starts.csv, result.json and the console; joints from 1
    starts = list(csv.DictReader(open(d / "o" / "starts.csv")))
    assert [int(s["start"]) for s in starts] == [1, 2]
    assert [s["start"] for s in r["solver"]["starts"]] == [1, 2]
    objs = [s["objective"] for s in r["solver"]["starts"]]
    assert r["best_start"] == 1 + int(np.argmax(objs))                  # safe speed is maximised
    assert f"best is start {r['best_start']}" in out
    names = [row["variable"] for row in csv.DictReader(open(d / "o" / "design.csv"))]
    assert names == ["gear_ratio"] + [f"torques[{j}]" for j in range(1, 7)]
    assert "torques[0]" not in out and "x_torques[0]" not in open(d / "o" / "starts.csv").read()
    # no numpy reprs, poses in degrees
    assert "np.float64" not in out and "np.float64" not in json.dumps(r)
    for c in r["explanation"]["active_constraints"]:
        if c["constraint"].startswith("payload_torque"):
            assert c["constraint"].endswith("] deg")
    # price units in words
    for item in r["explanation"]["variables_on_bounds"] + r["explanation"]["active_constraints"]:
        assert " of safe speed per " in item["price_unit"] and "per -" not in item["price_unit"]
        assert "(N m)^2" not in item["price_unit"]


def test_tolerance_margins_do_not_warn():
    """A torque margin of -2.1e-05 % (solver tolerance) is no shortfall; -1 % is."""
    from types import SimpleNamespace
    from codesign.solve.explain import warnings
    nlp = SimpleNamespace(problem=SimpleNamespace(task=None))
    base = {"safe_speed_m_s": 1.3, "payload_kg": 3.0}
    assert not warnings(nlp, {**base, "torque_margin_min": -2.1e-7}, [])
    assert any("do not hold" in w for w in warnings(nlp, {**base, "torque_margin_min": -0.01}, []))
