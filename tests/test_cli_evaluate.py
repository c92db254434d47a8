import json

import numpy as np
import pytest

from codesign.cli import main
from codesign.model.safety import safe_speed
from codesign.records.catalogue import default_catalogue

region = default_catalogue().region
from codesign.model import ArmModel
from codesign.records.readings import Readings


def _run(capsys, *args):
    rc = main(["evaluate", "--samples", "3000", "--seed", "2", "--json", *args])
    out = capsys.readouterr()
    return rc, out


@pytest.mark.slow
def test_evaluate_json_keys_and_consistency(capsys):
    rc, out = _run(capsys, "--tech", "gen2", "--ratio", "57", "--region", "chest")
    assert rc == 0
    r = json.loads(out.out)
    for k in ("M_gm_kg", "R_100_HD", "safe_speed_m_s", "n_poses", "filtered_fraction"):
        assert k in r
    assert r["safe_speed_m_s"] == pytest.approx(float(safe_speed(r["M_gm_kg"], region("chest"), Readings())))
    # Eq 54: R_100:1,HD is the factor M_gm(HD 100:1) / M_gm; the fraction is M_gm_reduction
    assert r["M_gm_reduction"] == pytest.approx(1 - r["M_gm_kg"] / r["M_gm_reference_kg"])
    assert 0 < r["n_poses"] <= 3000 and r["n_poses"] == round(3000 * (1 - r["filtered_fraction"]))
    # M_gm equals the median over the same sample computed with the direct model
    from codesign.metric.sampling import SampleSpec, draw
    s = draw(ArmModel(), SampleSpec(n_raw=3000, seed=2))
    m = ArmModel(technologies="gen2")
    p = m.design(ratio=57)
    direct = np.median([float(m.f_m_max(q, p)) for q in s.q])
    assert r["M_gm_kg"] == pytest.approx(direct, rel=1e-12)
    hd = ArmModel(technologies="hd")
    ref = np.median([float(hd.f_m_max(q, hd.design(ratio=100))) for q in s.q])
    assert r["M_gm_reference_kg"] == pytest.approx(ref, rel=1e-12)
    assert r["R_100_HD"] == pytest.approx(ref / direct, rel=1e-12) and r["R_100_HD"] > 1


def test_evaluate_hd_reference_has_unit_factor(capsys):
    rc, out = _run(capsys, "--tech", "hd", "--ratio", "100")
    r = json.loads(out.out)
    assert rc == 0 and r["R_100_HD"] == pytest.approx(1.0, abs=1e-14)
    assert r["M_gm_reduction"] == pytest.approx(0.0, abs=1e-14)


@pytest.mark.slow
def test_evaluate_options_change_results(capsys):
    base = json.loads(_run(capsys, "--tech", "gen3", "--ratio", "100")[1].out)
    short = json.loads(_run(capsys, "--tech", "gen3", "--ratio", "100", "--reach", "0.6")[1].out)
    elbow = json.loads(_run(capsys, "--tech", "gen3", "--ratio", "100", "--wrist-at-elbow")[1].out)
    per = json.loads(_run(capsys, "--tech", "gen3", "--ratios", "100,100,100,50,50,50")[1].out)
    assert short["M_gm_kg"] < base["M_gm_kg"] and short["design"]["reach_m"] == 0.6
    assert elbow["M_gm_kg"] < base["M_gm_kg"]
    assert per["M_gm_kg"] != base["M_gm_kg"]


@pytest.mark.parametrize("args,needle", [
    (["--region", "elbowz"], "unknown body region"),
    (["--tech", "gen9"], "unknown technology"),
    (["--ratios", "1,2"], "--ratios"),
    (["--set", "collision_model=foo"], "collision_model"),
])
def test_evaluate_bad_input(capsys, args, needle):
    rc = main(["evaluate", "--samples", "500", *args])
    assert rc != 0
    assert needle in capsys.readouterr().err


@pytest.mark.slow
def test_evaluate_payload_enters_pose_torque_speed_limits(capsys):
    """--payload-kg/--payload-com: under speed_envelope=pose_torque a heavier payload leaves less
    envelope speed (the reachable fraction cannot rise); under the default reading the speeds do
    not depend on it, only the holding-torque margin does."""
    out = {}
    for reading in ("no_load", "pose_torque"):
        for kg in ("0", "8"):
            rc, o = _run(capsys, "--tech", "gen2", "--ratio", "100", "--set", f"speed_envelope={reading}",
                         "--payload-kg", kg, "--payload-com", "0.02,0,0.05")
            assert rc == 0
            out[reading, kg] = json.loads(o.out)
    assert out["pose_torque", "8"]["payload_kg"] == 8.0 and out["pose_torque", "8"]["payload_com_m"] == [0.02, 0, 0.05]
    assert out["pose_torque", "8"]["reachable_fraction"] <= out["pose_torque", "0"]["reachable_fraction"]
    assert (out["pose_torque", "8"]["median_achievable_safe_speed_m_s"]
            < out["pose_torque", "0"]["median_achievable_safe_speed_m_s"])
    assert out["no_load", "8"]["reachable_fraction"] == out["no_load", "0"]["reachable_fraction"]
    assert out["no_load", "8"]["torque_margin_min"] < out["no_load", "0"]["torque_margin_min"]
    with pytest.raises(SystemExit) as exc:           # argparse names the option
        main(["evaluate", "--payload-com", "0,0"])
    assert exc.value.code == 2 and "--payload-com" in capsys.readouterr().err
