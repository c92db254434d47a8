"""The fidelity page (default model vs paper preset) written from synthetic report tables, so
that each statement can be made to come out either way."""
import pandas as pd
import pytest

pytestmark = pytest.mark.slow      # a report or a fit per module

from codesign.study.report.fidelity import TABLE4, abstract_factor, fidelity_page, speed_gain, write_fidelity
from codesign.study.report.grids import LABEL, REGION, TECHS


def _tables(R_opt: dict, R_high: dict, v_gain: dict, verdicts=("agrees",) * 5):
    """Tables shaped like build_report's: R at each optimum (R_opt), at 150:1 (R_high), and safe
    speeds at the optima v_gain x that of HD 100:1."""
    M_ref = 10.0
    opt = pd.DataFrame({"technology": list(TECHS), "ratio_opt": [60.0, 50.0, 150.0, 190.0],
                        "M_gm_opt_kg": [M_ref / R_opt[t] for t in TECHS], "R_100_HD_opt": [R_opt[t] for t in TECHS],
                        "safe_speed_opt_m_s": [1.3 * v_gain[t] for t in TECHS],
                        "reachable_fraction_opt": [0.1, 0.2, 0.3, 0.4], "at_bound": ["", "", "", "upper"]})
    sw = []
    for t in TECHS:
        for r, R in ((20.0, 0.9 * R_opt[t]), (150.0, R_high[t]), (300.0, 10.0)):   # 300: outside the bounds
            sw.append({"technology": t, "ratio": r, "R_100_HD": R, "M_gm_kg": M_ref / R, "in_bounds": r <= 200,
                       "n_poses": 500})
    sw.append({"technology": "hd", "ratio": 100.0, "R_100_HD": 1.0, "M_gm_kg": M_ref, "in_bounds": True, "n_poses": 500})
    ss = [{"region": REGION, "design": "HD 100:1 (reference)", "technology": "hd",
           "safe_speed_iso_reduced_mass_m_s": 1.0, "safe_speed_paper_eq1_m_s": 0.5}]
    ss += [{"region": REGION, "design": f"{LABEL[t]} at optimum", "technology": t,
            "safe_speed_iso_reduced_mass_m_s": v_gain[t], "safe_speed_paper_eq1_m_s": 0.5 * v_gain[t] ** 2}
           for t in TECHS]
    ro = pd.DataFrame([{"technology": t, "reach_m": R, "ratio_opt": 50.0, "R_100_HD_opt": R_opt[t] * 0.85 / R,
                        "factor_vs_hd100_same_reach": R_opt[t]} for R in (0.6, 0.85, 1.1) for t in TECHS])
    wo = pd.DataFrame({"technology": list(TECHS), "ratio_opt": 50.0, "R_100_HD_opt": [1.2 * R_opt[t] for t in TECHS],
                       "M_gm_reduction_vs_baseline": 0.2, "factor_vs_hd100_same_arm": 2.0,
                       "baseline_factor_vs_hd100": 1.5})
    t4 = pd.DataFrame({"technology": list(TECHS), "R_global": [R_opt[t] for t in TECHS],
                       "R_six_ratios": [1.05 * R_opt[t] for t in TECHS], "gain_factor": 1.05})
    t3 = pd.DataFrame({"technology": list(TECHS), **{f"ratio_j{j}": 10.0 * j for j in range(1, 7)}})
    pc = pd.DataFrame({"statement": [f"({s}) statement {s}" for s in ("i", "ii", "iii", "iv", "v")],
                       "verdict": list(verdicts)})
    return {"global_ratio_optima": opt, "global_ratio_sweep": pd.DataFrame(sw), "safe_speed_regions": pd.DataFrame(ss),
            "reach_optima": ro, "wrist_optima": wo, "table4_R_one_vs_six": t4, "table3_per_joint_ratios": t3,
            "paper_comparison": pc}


LOW = _tables({"hd": 1.1, "gen1": 1.7, "gen2": 2.6, "gen3": 3.2}, {"hd": 1.0, "gen1": 1.1, "gen2": 2.6, "gen3": 3.2},
              {"hd": 1.0, "gen1": 1.01, "gen2": 1.03, "gen3": 1.05}, ("agrees", "agrees", "agrees", "differs", "differs"))
PAPER = _tables(dict(TABLE4), {"hd": 1.0, "gen1": 2.05, "gen2": 4.3, "gen3": 5.9},
                {"hd": 1.0, "gen1": 1.4, "gen2": 1.7, "gen3": 2.0})
PART = _tables(dict(TABLE4), {"hd": 1.0, "gen1": 1.05, "gen2": 4.3, "gen3": 5.9},
               {"hd": 1.0, "gen1": 1.4, "gen2": 2.6, "gen3": 3.0})


def test_abstract_factor_comes_out_either_way():
    assert abstract_factor(LOW)["verdict"] == "differs"
    assert abstract_factor(PAPER)["verdict"] == "agrees"
    a = abstract_factor(PART)
    assert a["verdict"] == "differs in part" and a["okA"] and not a["okB"]
    # the best R at >= 100:1 is the sweep's, not the optimum's (and not the point outside the bounds)
    assert a["best"]["gen1"] == (1.05, 150.0)


def test_speed_gain_is_the_ratio_to_hd100_and_comes_out_either_way():
    g = speed_gain(PAPER)
    assert g["gains"]["gen3"] == pytest.approx(2.0) and g["verdict"] == "agrees"
    assert speed_gain(LOW)["verdict"] == "differs"
    e = speed_gain(PART, "safe_speed_paper_eq1_m_s")          # Eq 1 column: 0.5 g^2 / 0.5 = g^2
    assert e["best"] == pytest.approx(9.0) and e["verdict"] == "differs"


def test_page_states_both_runs_and_what_was_not_reproduced(tmp_path):
    text = write_fidelity(tmp_path / "docs" / "fidelity.md", LOW, PART, {"structure_share": 0.3}, "codesign report X",
                          also=tmp_path / "out" / "fidelity.md")
    assert (tmp_path / "docs" / "fidelity.md").read_text() == text == (tmp_path / "out" / "fidelity.md").read_text()
    assert "codesign report X" in text and "`structure_share = 0.3`" in text
    # section 1 shows each run's R and the paper's target
    row = next(l for l in text.splitlines() if l.startswith("| Gen3 |") and "5.89×" in l)
    assert "3.20×" in row
    # the statements table: (a) differs (default) / differs in part (preset); (iv) differs / agrees
    a_row = next(l for l in text.splitlines() if l.startswith("| (a) abstract"))
    assert "**differs** | **differs in part**" in a_row
    iv = next(l for l in text.splitlines() if l.startswith("| (iv)"))
    assert "**differs** | **agrees**" in iv
    short = text.split("## 1")[0]
    assert "Above 100:1 the factors do not span 2-6" in short        # preset PART fails (B)
    assert "Gen1 1.05×" in short
    # a preset that reproduces everything says so
    ok = fidelity_page(LOW, PAPER, {}, "c").split("## 1")[0]
    assert "Optima on a ratio bound under the preset: Gen3." in ok
    assert "Above 100:1" not in ok and "not roughly doubled" not in ok


def test_table4_residuals_on_the_page():
    text = fidelity_page(LOW, _tables({t: 1.1 * v for t, v in TABLE4.items()}, {"hd": 1, "gen1": 2.3, "gen2": 4.7,
                                                                             "gen3": 6.4}, {t: 2.0 for t in TECHS}),
                         {}, "c")
    assert "to within 10.0 %" in text
