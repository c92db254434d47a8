"""Fidelity page (docs/fidelity.md): the report's analyses under the default model and under a
calibrated preset, side by side, and the paper's statements checked against both.

Input: the table dicts that two `build_report` runs return (default readings, then the preset);
nothing is recomputed here, so the page can be written from synthetic tables in tests. R is the
paper's Eq 54 factor M_gm(HD 100:1) / M_gm throughout.
"""
from __future__ import annotations

import datetime as _dt
from pathlib import Path

import numpy as np
import pandas as pd

from codesign.infra.atomic import atomic_write
from codesign.study.report.grids import LABEL, REFERENCE_RATIO, REGION, TECHS
from codesign.study.report.markdown import FACTOR, PCT1, md_table

MR = TECHS[1:]
# The paper's Table 4, "same gearing ratio" column: R_100:1,HD of the UR5e with one optimal global
# ratio per technology (the calibration targets of problems/calibrate_paper_table4.toml).
TABLE4 = {"hd": 1.14, "gen1": 2.11, "gen2": 4.32, "gen3": 5.89}
ABSTRACT_RANGE = (2.0, 6.0)        # "a factor ranging from 2 to 6 while keeping gearing ratios above 100:1"
HIGH_RATIO = 100.0
TOL = 0.10                         # relative tolerance of "2 to 6" (a factor read off the paper's figures)
SPEED_DOUBLE = (1.7, 2.3)          # "roughly double the safe speed": gain within 2 +- 15 %
RUNS = ("default", "preset")


def write_fidelity(path, default: dict, preset: dict, preset_readings: dict, command: str, also=None) -> str:
    """Write the page to `path` (and `also`, e.g. OUT/fidelity.md); return its text.

    default/preset: the tables (name -> DataFrame) of the two runs, as build_report returns them;
    preset_readings: the preset's overrides (name -> value), shown on the page."""
    text = fidelity_page(default, preset, preset_readings, command)
    for p in [path] + ([also] if also else []):
        Path(p).parent.mkdir(parents=True, exist_ok=True)
        atomic_write(Path(p), text)
    return text


def _spans(values) -> bool:
    """The factors span ABSTRACT_RANGE: lowest >= 2, highest 6, each within TOL."""
    lo, hi = min(values), max(values)
    return bool(lo >= ABSTRACT_RANGE[0] * (1 - TOL) and ABSTRACT_RANGE[1] * (1 - TOL) <= hi <= ABSTRACT_RANGE[1] * (1 + TOL))


def abstract_factor(T: dict) -> dict:
    """Statement "MR actuators reduce the reflected mass by a factor 2-6 while keeping ratios
    above 100:1", in two parts: (A) the MR technologies' R at their optimal global ratios span
    2-6; (B) so do their best R over the swept in-bounds ratios >= 100:1. 'agrees' if both,
    'differs in part' if (A) only."""
    g, o = T["global_ratio_sweep"], _opt(T)
    best = {}
    for t in MR:
        d = g[(g.technology == t) & g.in_bounds & (g.ratio >= HIGH_RATIO)]
        best[t] = (float(d.R_100_HD.max()), float(d.ratio[d.R_100_HD.idxmax()])) if len(d) else (np.nan, np.nan)
    at_opt = {t: float(o.R_100_HD_opt[t]) for t in MR}
    okA, okB = _spans(at_opt.values()), _spans([v[0] for v in best.values()])
    return {"best": best, "at_opt": at_opt, "lo": min(v[0] for v in best.values()),
            "hi": max(v[0] for v in best.values()), "okA": okA, "okB": okB,
            "verdict": "agrees" if okA and okB else ("differs in part" if okA else "differs")}


def speed_gain(T: dict, column="safe_speed_iso_reduced_mass_m_s") -> dict:
    """Safe speed (the report's body region) of each technology at its optimum over HD 100:1."""
    ss = T["safe_speed_regions"]
    d = ss[ss.region == REGION].set_index("design")
    ref = float(d.loc["HD 100:1 (reference)", column])
    gains = {t: float(d.loc[f"{LABEL[t]} at optimum", column]) / ref for t in TECHS}
    best = max(gains[t] for t in MR)
    ok = SPEED_DOUBLE[0] <= best <= SPEED_DOUBLE[1]
    return {"gains": gains, "best": best, "reference_m_s": ref, "verdict": "agrees" if ok else "differs"}


def fidelity_page(default: dict, preset: dict, preset_readings: dict, command: str) -> str:
    runs = {"default": default, "preset": preset}
    L = []
    a = L.append
    a("# Fidelity: the default model and the paper preset against the paper (generated)")
    a("")
    a(f"This page is written by `codesign report --fidelity` (codesign/study/report/fidelity.py); do not edit it "
      f"by hand. Generated {_dt.datetime.now().strftime('%Y-%m-%d %H:%M')} by")
    a("")
    a("```")
    a(command)
    a("```")
    a("")
    n = {k: int(T["global_ratio_sweep"].n_poses.iloc[0]) for k, T in runs.items()
         if "n_poses" in T["global_ratio_sweep"]}
    a("Two runs of the report's analyses of the paper (docs/results.md is the first, with every section; the "
      "preset's run has sections 1 to 9, all that this page reads): **default** = the readings of docs/model.md "
      "(the published UR5e link masses); **preset** = `--preset paper` (docs/calibration.md), the readings "
      + ", ".join(f"`{k} = {v}`" for k, v in preset_readings.items()) + ", fitted to the paper's Table 4. "
      + (f"Both on the same sample ({n.get('default', 0):,} poses). " if n else "")
      + "R is the paper's Eq 54, the factor R_100:1,HD = M_gm(HD 100:1) / M_gm (2× halves the reflected mass).")
    a("")
    s_abs = {k: abstract_factor(T) for k, T in runs.items()}
    s_spd = {k: speed_gain(T) for k, T in runs.items()}
    s_eq1 = {k: speed_gain(T, "safe_speed_paper_eq1_m_s") for k, T in runs.items()}
    _plain(a, runs, s_abs, s_spd, s_eq1)
    _global(a, runs)
    _reach(a, runs)
    _wrist(a, runs)
    _per_joint(a, runs)
    _speeds(a, runs, s_spd, s_eq1)
    _statements(a, runs, s_abs, s_spd, s_eq1)
    return "\n".join(L) + "\n"


def _opt(T):
    return T["global_ratio_optima"].set_index("technology")


def _plain(a, runs, s_abs, s_spd, s_eq1):
    a("## In short")
    a("")
    for k in RUNS:
        o = _opt(runs[k])
        a(f"- **{'Default model' if k == 'default' else 'Paper preset'}.** R at the optimal global ratio: "
          + ", ".join(f"{LABEL[t]} {o.R_100_HD_opt[t]:.2f}× ({o.ratio_opt[t]:.3g}:1)" for t in TECHS)
          + f". MR range {min(s_abs[k]['at_opt'].values()):.2f}×-{max(s_abs[k]['at_opt'].values()):.2f}× at the "
          f"optima, {s_abs[k]['lo']:.2f}×-{s_abs[k]['hi']:.2f}× for the best R at ratios >= 100:1 "
          f"(abstract: 2 to 6 above 100:1, **{s_abs[k]['verdict']}**). Best MR safe-speed gain over HD 100:1 "
          f"({REGION.replace('_', ' ')}): {s_spd[k]['best']:.2f}× with the ISO reduced mass, "
          f"{s_eq1[k]['best']:.2f}× with the paper's Eq 1 (abstract: roughly double, "
          f"**{s_spd[k]['verdict']}** / **{s_eq1[k]['verdict']}**).")
    res = _table4_residuals(runs["preset"])
    worst = max(res, key=lambda t: abs(res[t]))
    a(f"- **What the calibration could not reproduce.** The preset is fitted to Table 4, so its four R values "
      f"agree by construction, to within {100 * abs(res[worst]):.1f} % ({LABEL[worst]}); they are not a test. "
      + _not_reproduced(runs["preset"], s_abs["preset"], s_spd["preset"], s_eq1["preset"]))
    a("")


def _table4_residuals(T):
    o = _opt(T)
    return {t: float(o.R_100_HD_opt[t] / TABLE4[t] - 1) for t in TECHS}


def _not_reproduced(T, s_abs, s_spd, s_eq1):
    out = []
    pc = T["paper_comparison"]
    bad = [r.statement.split(")")[0] + ")" for r in pc.itertuples() if r.verdict != "agrees"]
    if bad:
        out.append("The preset does not support the qualitative statement(s) " + ", ".join(bad) +
                   " as worded (section 6).")
    if not s_abs["okA"]:
        out.append("The MR factors at the optima do not span 2-6 (" + ", ".join(
            f"{LABEL[t]} {v:.2f}×" for t, v in s_abs["at_opt"].items()) + ").")
    if not s_abs["okB"]:
        out.append("Above 100:1 the factors do not span 2-6: best R at ratios >= 100:1 " + ", ".join(
            f"{LABEL[t]} {v[0]:.2f}×" for t, v in s_abs["best"].items()) + ".")
    if s_spd["verdict"] != "agrees" and s_eq1["verdict"] != "agrees":
        why = {k: "too low" if s["best"] < SPEED_DOUBLE[0] else "too high" for k, s in (("ISO", s_spd), ("Eq 1", s_eq1))}
        out.append(f"The safe speed is not roughly doubled with either collision model (best MR gain "
                   f"{s_spd['best']:.2f}× with the ISO reduced mass, {why['ISO']}; {s_eq1['best']:.2f}× with "
                   f"the paper's Eq 1, {why['Eq 1']})"
                   + (": with the ISO reduced mass the human's own effective mass caps the gain."
                      if why["ISO"] == "too low" else "."))
    at = [LABEL[t] for t, b in _opt(T).at_bound.items() if isinstance(b, str) and b]
    if at:
        out.append("Optima on a ratio bound under the preset: " + ", ".join(at) + ".")
    return " ".join(out) if out else "Every statement checked here holds under the preset."


def _side(runs, table, cols, index="technology"):
    """One table with each column of both runs (default, preset) next to each other."""
    out = None
    for k in RUNS:
        d = runs[k][table].set_index(index)[cols].add_suffix(f" ({k})")
        out = d if out is None else out.join(d)
    order = [f"{c} ({k})" for c in cols for k in RUNS]
    return out[order].reset_index()


def _fm(cols, spec):
    return {f"{c} ({k})": spec[c] for c in cols for k in RUNS}


def _global(a, runs):
    a("## 1 Global gearing ratio (Figures 8, 9; Table 4 'same gearing ratio')")
    a("")
    cols = ["ratio_opt", "M_gm_opt_kg", "R_100_HD_opt"]
    tab = _side(runs, "global_ratio_optima", cols)
    tab["paper Table 4 R"] = [TABLE4[t] for t in tab.technology]
    spec = {"ratio_opt": ".4g", "M_gm_opt_kg": ".3f", "R_100_HD_opt": FACTOR}
    a(md_table(tab, formats={**_fm(cols, spec), "paper Table 4 R": FACTOR}))
    a("")
    ref = {k: float(runs[k]["global_ratio_sweep"].query(f"technology == 'hd' and ratio == {REFERENCE_RATIO}")
                    .M_gm_kg.iloc[0]) for k in RUNS}
    a(f"Reference M_gm(HD 100:1): {ref['default']:.3f} kg (default), {ref['preset']:.3f} kg (preset).")
    a("")


def _reach(a, runs):
    a("## 2 Reach (Figure 10)")
    a("")
    a("Optimal ratio and R at the shortest, the UR5e's and the longest reach of the map; `same reach`: the factor "
      "against an HD 100:1 arm of that reach (R itself uses the 0.85 m UR5e as reference).")
    a("")
    rows = []
    for k in RUNS:
        ro = runs[k]["reach_optima"]
        reaches = sorted(ro.reach_m.unique())
        pick = sorted({reaches[0], min(reaches, key=lambda r: abs(r - 0.85)), reaches[-1]})
        for R in pick:
            for t in TECHS:
                r = ro[(ro.technology == t) & np.isclose(ro.reach_m, R)].iloc[0]
                rows.append({"run": k, "reach (m)": R, "technology": t, "ratio_opt": r.ratio_opt,
                             "R": r.R_100_HD_opt, "same reach": r.get("factor_vs_hd100_same_reach", np.nan)})
    a(md_table(pd.DataFrame(rows), formats={"reach (m)": ".2f", "ratio_opt": ".3g", "R": FACTOR,
                                            "same reach": FACTOR}))
    a("")


def _wrist(a, runs):
    a("## 3 Wrist actuators at the elbow (Figure 11)")
    a("")
    cols = ["ratio_opt", "R_100_HD_opt", "M_gm_reduction_vs_baseline", "factor_vs_hd100_same_arm",
            "baseline_factor_vs_hd100"]
    spec = {"ratio_opt": ".4g", "R_100_HD_opt": FACTOR, "M_gm_reduction_vs_baseline": PCT1,
            "factor_vs_hd100_same_arm": FACTOR, "baseline_factor_vs_hd100": FACTOR}
    a("`M_gm_reduction_vs_baseline` in %: 1 - M_gm(wrist at elbow)/M_gm(baseline), each at its optimum; the last "
      "two: the factor against HD 100:1 of the same arm, wrist at the elbow and baseline.")
    a("")
    a(md_table(_side(runs, "wrist_optima", cols), formats=_fm(cols, spec)))
    a("")


def _per_joint(a, runs):
    a("## 4 Per-joint ratios (Tables 3, 4)")
    a("")
    cols = ["R_global", "R_six_ratios", "gain_factor"]
    spec = {"R_global": FACTOR, "R_six_ratios": FACTOR, "gain_factor": ".3f"}
    a("R with one optimal global ratio and with six per-joint ratios (IPOPT); gain = R six / R one.")
    a("")
    a(md_table(_side(runs, "table4_R_one_vs_six", cols), formats=_fm(cols, spec)))
    a("")
    t3 = {k: runs[k]["table3_per_joint_ratios"].set_index("technology") for k in RUNS}
    if all("ratio_j1" in t3[k] for k in RUNS):
        a("Per-joint ratios j1-j6: " + "; ".join(
            f"{LABEL[t]} default " + "/".join(f"{t3['default'].loc[t, f'ratio_j{j}']:.3g}" for j in range(1, 7))
            + ", preset " + "/".join(f"{t3['preset'].loc[t, f'ratio_j{j}']:.3g}" for j in range(1, 7))
            for t in TECHS) + ".")
        a("")


def _speeds(a, runs, s_spd, s_eq1):
    a("## 5 Reachable safe speed and safe-speed gain")
    a("")
    rows = []
    for t in TECHS:
        row = {"technology": t}
        for k in RUNS:
            o = _opt(runs[k])
            row[f"reachable (%) ({k})"] = o.reachable_fraction_opt[t]
            row[f"safe speed ISO (m/s) ({k})"] = o.safe_speed_opt_m_s[t]
            row[f"gain ISO ({k})"] = s_spd[k]["gains"][t]
            row[f"gain Eq 1 ({k})"] = s_eq1[k]["gains"][t]
        rows.append(row)
    tab = pd.DataFrame(rows)
    fm = {c: (PCT1 if "reachable" in c else ".3f" if "m/s" in c else FACTOR) for c in tab.columns if c != "technology"}
    a(f"At each technology's optimal global ratio: fraction of poses where the {REGION.replace('_', ' ')} safe "
      f"speed is reachable under the motor speed limits, the safe speed at M_gm, and its gain over HD 100:1 "
      f"(ISO reduced mass; the paper's Eq 1). HD 100:1 safe speed: {s_spd['default']['reference_m_s']:.3f} m/s "
      f"(default), {s_spd['preset']['reference_m_s']:.3f} m/s (preset), ISO.")
    a("")
    a(md_table(tab, formats=fm))
    a("")


def _statements(a, runs, s_abs, s_spd, s_eq1):
    a("## 6 The paper's statements")
    a("")
    a("Criteria of (i)-(v) as on docs/results.md section 9 (their numbers are there, and for the preset in "
      "OUT/preset_paper/results.md). The abstract's two statements: (a) the MR technologies' R (A) at their "
      f"optimal global ratios and (B) at the best swept ratio >= {HIGH_RATIO:g}:1 span {ABSTRACT_RANGE[0]:g} to "
      f"{ABSTRACT_RANGE[1]:g} (lowest >= {ABSTRACT_RANGE[0]:g}, highest {ABSTRACT_RANGE[1]:g}, within "
      f"{100 * TOL:g} %); `agrees` needs both, `differs in part` (A) only; (b) the best MR safe-speed gain over "
      f"HD 100:1 at the optima lies in [{SPEED_DOUBLE[0]:g}, {SPEED_DOUBLE[1]:g}], with the ISO reduced mass and "
      f"with the paper's Eq 1.")
    a("")
    rows = [{"statement": "(a) abstract: reflected mass reduced by a factor 2 to 6 with ratios above 100:1",
             **{k: s_abs[k]["verdict"] for k in RUNS},
             **{f"numbers ({k})": "optima " + ", ".join(f"{LABEL[t]} {v:.2f}×" for t, v in s_abs[k]["at_opt"].items())
                + "; >= 100:1 " + ", ".join(f"{LABEL[t]} {b[0]:.2f}× at {b[1]:.3g}:1"
                                            for t, b in s_abs[k]["best"].items()) for k in RUNS}},
            {"statement": "(b) abstract: roughly double the safe speed",
             **{k: f"{s_spd[k]['verdict']} (ISO) / {s_eq1[k]['verdict']} (Eq 1)" for k in RUNS},
             **{f"numbers ({k})": ", ".join(f"{LABEL[t]} {s_spd[k]['gains'][t]:.2f}× / {s_eq1[k]['gains'][t]:.2f}×"
                                            for t in MR) for k in RUNS}}]
    pcs = {k: runs[k]["paper_comparison"].reset_index(drop=True) for k in RUNS}
    for i, r in pcs["default"].iterrows():
        rows.append({"statement": r.statement, **{k: pcs[k].verdict[i] for k in RUNS},
                     **{f"numbers ({k})": "" for k in RUNS}})
    a(md_table(pd.DataFrame(rows), formats={k: (lambda v: f"**{v}**") for k in RUNS}))
    a("")
