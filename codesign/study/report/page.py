"""The markdown results page, written from the analyses' result objects."""
from __future__ import annotations

import datetime as _dt
import os
import platform
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from codesign.infra.atomic import atomic_write, atomic_write_bytes
from codesign.infra.provenance import versions
from codesign.study.report.comparison import PaperComparison
from codesign.study.report.cycle_front import file_grid_points
from codesign.study.report.cycle import (
    CODESIGN,
    CODESIGN_START,
    FAMILIES,
    HD_100,
    CycleResults,
)
from codesign.study.report.distribution import Distribution
from codesign.study.report.global_ratio import GlobalRatio
from codesign.study.report.grids import LABEL, REGION, TECHS
from codesign.study.report.markdown import FACTOR, PCT, PCT1, md_table
from codesign.study.report.per_joint import PerJoint
from codesign.study.report.reach import Reach
from codesign.study.report.reachable import Reachable
from codesign.study.report.safety import SafeSpeeds
from codesign.study.report.sensitivity import Sensitivity
from codesign.study.report.task import FRONT_PAYLOADS, FRONT_TECH, TaskResults
from codesign.study.report.wrist import Wrist


@dataclass(frozen=True, eq=False)
class PageInputs:
    """What the results page is written from: the run's command line and the analyses' result
    objects (build.py builds it after the last analysis)."""
    command: str                   # the command line recorded on the page
    global_ratio: GlobalRatio
    reach: Reach
    wrist: Wrist
    per_joint: PerJoint
    safe_speeds: SafeSpeeds
    reachable: Reachable
    distribution: Distribution
    sensitivity: Sensitivity
    comparison: PaperComparison
    timing: pd.DataFrame           # table timing (the last row is the run's total)
    compiled: int                  # compiled libraries built during the run
    task: TaskResults | None = None
    cycle: CycleResults | None = None
    docs_page: Path | str | None = None   # also write the page there (its PNGs to its folder's figures/)


def write_page(ctx, inputs: PageInputs) -> str:
    """OUT/results.md and, if inputs.docs_page, that file with its PNGs in docs_page's folder/figures.
    Figure captions are those the context recorded when it wrote each figure."""
    x = inputs
    L = []
    a = L.append
    fig = _figure_writer(a, ctx.figures)
    _header(a, ctx, x.command, x.global_ratio)
    _global(a, x.global_ratio, fig)
    _reach(a, x.reach, fig)
    _wrist(a, x.wrist, fig)
    _per_joint(a, ctx.grid, x.per_joint)
    _safe_speeds(a, x.safe_speeds, fig)
    _reachable(a, x.reachable, x.global_ratio, fig)
    _distribution(a, x.distribution, fig)
    _sensitivity(a, x.sensitivity, fig)
    _comparison(a, x.comparison)
    if x.task is not None:
        _task(a, ctx.grid, x.task, fig)
    if x.cycle is not None:
        _cycle(a, x.cycle, fig)
    _timing(a, x.timing, x.compiled, ctx.machine())
    text = "\n".join(L) + "\n"
    atomic_write(ctx.out / "results.md", text)
    if x.docs_page is not None:
        dp = Path(x.docs_page)
        (dp.parent / "figures").mkdir(parents=True, exist_ok=True)
        for name in ctx.figures:
            atomic_write_bytes(dp.parent / "figures" / f"{name}.png",
                               (ctx.out / "figures" / f"{name}.png").read_bytes())
        atomic_write(dp, text)
    return text


def _figure_writer(a, captions):
    def fig(name):
        a(f"![{name}](figures/{name}.png)")
        a("")
        a(f"*{name}: {captions[name]}*")
        a("")
    return fig


def _header(a, ctx, command, global_ratio):
    s = ctx.sample()
    a("# Results (generated)")
    a("")
    a(f"This page is written by `codesign report` (codesign/study/report/); do not edit it by hand. "
      f"Generated {_dt.datetime.now().strftime('%Y-%m-%d %H:%M')} by")
    a("")
    a("```")
    a(command)
    a("```")
    a("")
    v = versions()
    a(f"**Sample.** Latin hypercube n_raw = {s.n_raw:,}, seed {s.spec.seed}, |det J| >= {s.spec.det_threshold} m^3: "
      f"**{s.n:,} poses** kept ({100 * s.filtered_fraction:.2f} % filtered); joint ranges (deg) "
      + ", ".join(f"q{j + 2} [{np.degrees(lo):.0f}, {np.degrees(hi):.0f}]" for j, (lo, hi) in enumerate(s.spec.ranges))
      + (". Readings of docs/model.md with the overrides " + ", ".join(f"`{k} = {v}`" for k, v in ctx.readings)
         + " (preset / readings file) in every analysis" if ctx.readings else ". Default readings of docs/model.md")
      + f"; safe speeds for `{REGION}` unless a table says otherwise; "
      f"reference M_gm(HD 100:1, 0.85 m) = {global_ratio.reference.M_gm_kg:.4f} kg.")
    a("")
    a("**Versions.** " + ", ".join(f"{k} {x}" for k, x in v.items()) + f"; {platform.machine()}, "
      f"{os.cpu_count()} CPUs.")
    a("")
    g = ctx.grid
    cycle_grid = g.cycle_grid_points or "its file's"
    a(f"**Grids** (`ReportGrid`): global ratio {g.n_global} log-spaced points per technology over its bounds plus "
      f"{len(g.beyond_factors)} outside; wrist at elbow {g.n_wrist}; reach map {len(g.reaches)} reaches x "
      f"{g.n_reach_ratios} ratios (HD also 100:1); sensitivity windows of {g.window_points} points over "
      f"[r/{g.window_factor:g}, r x {g.window_factor:g}] around the default optimum r; per-joint solves with "
      f"{g.multistart} IPOPT starts" + (
          f" (also the task and cycle problems); the task path of section 11 on "
          f"{cycle_grid} intervals per segment{'' if g.cycle_codesign else ', without the co-design'}"
          f"{f', its cycle-time Pareto front at {len(g.cycle_front)} bounds' if g.cycle_front else ', without the cycle-time front'}. "
          if g.cycle else " (also the task problems); no safe cycle time (`ReportGrid.cycle_section` off: "
          "`--no-cycle`). " if g.beyond_paper else "; the paper's analyses only (`ReportGrid.beyond_paper` off: no "
          "task problems, no safe cycle time). ") +
      "Every grid ran through `codesign.study.sweep.run_sweep` (checkpoints in "
      "`OUT/sweeps/`); the reach map and the sensitivity windows, which read only M_gm, with the metric set "
      "`mass` (no structure-only, actuator-only or speed columns in their tables). Tables: `OUT/tables/*.csv`; "
      "figures: `OUT/figures/*.png|pdf`.")
    a("")
    a("Contents: [1 Global ratio](#1-global-gearing-ratio-figures-8-and-9) · [2 Reach](#2-reach-figure-10) · "
      "[3 Wrist at the elbow](#3-wrist-actuators-at-the-elbow-figure-11) · [4 Per-joint ratios]"
      "(#4-per-joint-ratios-tables-3-and-4) · [5 Safe speed per body region](#5-safe-speed-per-body-region) · "
      "[6 Reachable safe speed](#6-reachable-safe-speed) · [7 Distribution](#7-distribution-of-the-maximal-reflected-mass) · "
      "[8 Sensitivity](#8-sensitivity) · [9 Comparison with the paper](#9-comparison-with-the-papers-qualitative-statements) · "
      + ("[10 Task problems](#10-task-problems) · " if g.beyond_paper else "")
      + ("[11 Safe cycle time](#11-safe-cycle-time-on-a-task-path) · " if g.cycle else "") + "[12 Timing](#12-timing)")
    a("")


def _global(a, global_ratio, fig):
    a("## 1 Global gearing ratio (Figures 8 and 9)")
    a("")
    a("R_100:1,HD is the paper's Eq 54, the improvement factor M_gm(HD 100:1) / M_gm (2× halves the reflected "
      "mass; 1 is no change); the fractional reduction 1 - M_gm/M_gm(HD 100:1) is `M_gm_reduction` in the sweep "
      "tables.")
    a("")
    a("One ratio on all six joints of the UR5e; the optimum is the sweep's grid minimum refined by bounded Brent "
      "on the exact median (`refine_source`: which one won). Table `global_ratio_optima`:")
    a("")
    a(md_table(global_ratio.optima, ["technology", "ratio_opt", "M_gm_opt_kg", "M_gm_structure_opt_kg",
                                     "M_gm_actuator_opt_kg", "R_100_HD_opt", "safe_speed_opt_m_s",
                                     "reachable_fraction_opt", "at_bound", "refine_source", "ratio_grid_min",
                                     "M_gm_grid_min_kg", "ratio_within_0.5pct_lo", "ratio_within_0.5pct_hi"],
               {"ratio_opt": ".4g", "M_gm_opt_kg": ".4f", "M_gm_structure_opt_kg": ".4f", "M_gm_actuator_opt_kg": ".4g",
                "R_100_HD_opt": FACTOR, "safe_speed_opt_m_s": ".4f", "reachable_fraction_opt": PCT1,
                "ratio_grid_min": ".4g", "M_gm_grid_min_kg": ".4f", "ratio_within_0.5pct_lo": ".3g",
                "ratio_within_0.5pct_hi": ".3g"},
               {"ratio_opt": "optimal ratio", "M_gm_opt_kg": "M_gm (kg)", "M_gm_structure_opt_kg": "structure only (kg)",
                "M_gm_actuator_opt_kg": "actuators only (kg)", "R_100_HD_opt": "R_100:1,HD (factor)",
                "safe_speed_opt_m_s": "safe speed (m/s)", "reachable_fraction_opt": "reachable (%)",
                "ratio_grid_min": "grid min ratio", "M_gm_grid_min_kg": "grid min M_gm (kg)",
                "ratio_within_0.5pct_lo": "M_gm within 0.5 %: from", "ratio_within_0.5pct_hi": "to"}))
    a("")
    a("The last two columns give the swept ratios whose M_gm is within 0.5 % of the optimum (about the sampling "
      "uncertainty of M_gm, docs/workspace.md section 10): the optimum is flat over that range, so a shift of the "
      "optimal ratio inside it is not a resolved change.")
    a("")
    fig("fig8_global_ratio")
    fig("fig9_R_global_ratio")


def _reach(a, reach, fig):
    a("## 2 Reach (Figure 10)")
    a("")
    ro = reach.optima
    a("Optimal global ratio at each reach (grid minimum + parabola in log ratio) and R_100:1,HD there (Eq 54 "
      "factor M_gm(HD 100:1, 0.85 m) / M_gm, so R includes the effect of the reach itself); the last columns give "
      "the same factor against HD 100:1, and against HD at its own optimal ratio, at the *same* reach. "
      "Table `reach_optima`:")
    a("")

    def wide(col, techs):
        return ro.pivot(index="reach_m", columns="technology", values=col)[list(techs)]
    ratio, R = wide("ratio_opt", TECHS), wide("R_100_HD_opt", TECHS)
    vs100, vsopt = wide("factor_vs_hd100_same_reach", TECHS[1:]), wide("factor_vs_hd_opt_same_reach", TECHS[1:])
    tab = pd.DataFrame({"reach (m)": ratio.index})
    for t in TECHS:
        tab[f"{LABEL[t]} ratio"] = ratio[t].values
    for t in TECHS:
        tab[f"{LABEL[t]} R"] = R[t].values
    for t in TECHS[1:]:
        tab[f"{LABEL[t]} vs HD 100:1 same reach"] = vs100[t].values
    for t in TECHS[1:]:
        tab[f"{LABEL[t]} vs HD opt. same reach"] = vsopt[t].values
    fm = {c: (".3g" if "ratio" in c else FACTOR) for c in tab.columns if c != "reach (m)"}
    fm["reach (m)"] = ".2f"
    a(md_table(tab, formats=fm))
    a("")
    fig("fig10_reach_map")


def _wrist(a, wrist, fig):
    a("## 3 Wrist actuators at the elbow (Figure 11)")
    a("")
    a("Wrist actuators at the elbow (`wrist_position` = 1, docs/model.md section 2), optimum by grid + Brent as in "
      "section 1; `baseline` is the UR5e of section 1. The `vs HD` columns compare with HD on the same arm "
      "(HD at 100:1, or HD at its own optimum) as Eq 54 factors M_gm(HD)/M_gm; `M_gm reduction` is "
      "1 - M_gm/M_gm(baseline). Table `wrist_optima`:")
    a("")
    a(md_table(wrist.optima, ["technology", "ratio_opt", "M_gm_opt_kg", "M_gm_structure_opt_kg", "M_gm_actuator_opt_kg",
                              "R_100_HD_opt", "baseline_ratio_opt", "baseline_M_gm_opt_kg", "M_gm_reduction_vs_baseline",
                              "factor_vs_hd100_same_arm", "baseline_factor_vs_hd100", "factor_vs_hd_opt_same_arm",
                              "baseline_factor_vs_hd_opt", "at_bound"],
               {"ratio_opt": ".4g", "M_gm_opt_kg": ".4f", "M_gm_structure_opt_kg": ".4f", "M_gm_actuator_opt_kg": ".4g",
                "R_100_HD_opt": FACTOR, "baseline_ratio_opt": ".4g", "baseline_M_gm_opt_kg": ".4f",
                "M_gm_reduction_vs_baseline": PCT, "factor_vs_hd100_same_arm": FACTOR,
                "baseline_factor_vs_hd100": FACTOR, "factor_vs_hd_opt_same_arm": FACTOR,
                "baseline_factor_vs_hd_opt": FACTOR},
               {"ratio_opt": "optimal ratio", "M_gm_opt_kg": "M_gm (kg)", "M_gm_structure_opt_kg": "structure only (kg)",
                "M_gm_actuator_opt_kg": "actuators only (kg)", "R_100_HD_opt": "R_100:1,HD (factor)",
                "baseline_ratio_opt": "baseline ratio", "baseline_M_gm_opt_kg": "baseline M_gm (kg)",
                "M_gm_reduction_vs_baseline": "M_gm reduction (%)",
                "factor_vs_hd100_same_arm": "vs HD 100:1, wrist at elbow",
                "baseline_factor_vs_hd100": "vs HD 100:1, baseline",
                "factor_vs_hd_opt_same_arm": "vs HD opt., wrist at elbow",
                "baseline_factor_vs_hd_opt": "vs HD opt., baseline"}))
    a("")
    fig("fig11_wrist_at_elbow")


def _per_joint(a, g, per_joint):
    a("## 4 Per-joint ratios (Tables 3 and 4)")
    a("")
    a(f"`problems/ur5e_per_joint_{{tech}}.toml` solved with `codesign.solve.solve` (objective M_gm_smooth, "
      f"{g.multistart} starts) on this sample; M_gm and R are the exact median at the solution. `joints_at_bound`: "
      f"joints whose ratio is on the lower (L) or upper (U) bound. Table 3 (`table3_per_joint_ratios`):")
    a("")
    t3 = per_joint.table3
    a(md_table(t3, [c for c in ["technology", "ratio_j1", "ratio_j2", "ratio_j3", "ratio_j4", "ratio_j5", "ratio_j6",
                                "M_gm_kg", "R_100_HD", "joints_at_bound", "status", "converged_starts"] if c in t3],
               {**{f"ratio_j{j}": ".4g" for j in range(1, 7)}, "M_gm_kg": ".4f", "R_100_HD": FACTOR},
               {"R_100_HD": "R_100:1,HD (factor)", "M_gm_kg": "M_gm (kg)"}))
    a("")
    a("Table 4 (`table4_R_one_vs_six`): R_100:1,HD (Eq 54 factor) with the optimal global ratio against the six "
      "per-joint ratios; `gain` is the ratio of the two factors, R six / R one = M_gm(one ratio) / M_gm(six ratios).")
    a("")
    a(md_table(per_joint.table4, formats={"ratio_global_opt": ".4g", "M_gm_global_kg": ".4f", "R_global": FACTOR,
                                          "M_gm_six_ratios_kg": ".4f", "R_six_ratios": FACTOR, "gain_factor": ".3f"},
               headers={"R_global": "R one ratio", "R_six_ratios": "R six ratios", "gain_factor": "gain (R six / R one)"}))
    a("")


def _safe_speeds(a, safe_speeds, fig):
    a("## 5 Safe speed per body region")
    a("")
    a("ISO/TS 15066 safe speed v = F_lim / sqrt(k m_eff) at M_gm, transient contact, for the UR5e and each "
      "technology at its optimal global ratio; m_eff is the ISO reduced mass (default) or the paper's Eq 1 term "
      "(docs/model.md reading (e)). Skull/forehead and face have no transient limit in the standard: quasi-static used. "
      "Table `safe_speed_regions` (m/s):")
    a("")
    ss = safe_speeds.table
    wide = pd.DataFrame({"region": list(dict.fromkeys(ss.region))})
    for dname in dict.fromkeys(ss.design):
        d = ss[ss.design == dname].set_index("region")
        short = dname.replace(" (reference)", "").replace(" at optimum", " opt")
        wide[f"{short} ISO"] = d.loc[wide.region, "safe_speed_iso_reduced_mass_m_s"].values
        wide[f"{short} Eq1"] = d.loc[wide.region, "safe_speed_paper_eq1_m_s"].values
    a(md_table(wide, formats={c: ".3f" for c in wide.columns if c != "region"}))
    a("")
    fig("safe_speed_regions")


def _reachable(a, reachable, global_ratio, fig):
    a("## 6 Reachable safe speed")
    a("")
    rf = reachable.table
    a("Fraction of poses where the hands-and-fingers ISO safe speed can be reached along the worst collision "
      "direction under the motor speed limits (docs/solving.md), at a few ratios of the global sweep "
      "(full curve: `reachable_fraction.csv`) and at each optimum:")
    a("")
    sel = []
    for t in TECHS:        # six ratios spread over each curve
        d = rf[rf.technology == t].sort_values("ratio")
        idx = np.unique(np.linspace(0, len(d) - 1, 6).round().astype(int))
        sel.append(d.iloc[idx])
    a(md_table(pd.concat(sel), ["technology", "ratio", "reachable_fraction", "median_reachable_speed_m_s",
                                "median_achievable_safe_speed_m_s", "safe_speed_m_s"],
               {"ratio": ".4g", "reachable_fraction": PCT1, "median_reachable_speed_m_s": ".3g",
                "median_achievable_safe_speed_m_s": ".3g", "safe_speed_m_s": ".3f"},
               {"reachable_fraction": "reachable (%)", "median_reachable_speed_m_s": "median reachable speed (m/s)",
                "median_achievable_safe_speed_m_s": "median achievable safe speed (m/s)",
                "safe_speed_m_s": "safe speed at M_gm (m/s)"}))
    a("")
    a("At the optima: " + "; ".join(f"{LABEL[r.technology]} {r.ratio_opt:.3g}:1 {100 * r.reachable_fraction_opt:.1f} %"
                                   for r in global_ratio.optima.itertuples()) + ".")
    a("")
    fig("reachable_fraction")


def _distribution(a, distribution, fig):
    a("## 7 Distribution of the maximal reflected mass")
    a("")
    a("M_gm is the median of the per-pose maximal reflected mass; the table shows where it sits in the distribution "
      "(`distribution_summary`, kg):")
    a("")
    a(md_table(distribution.summary, ["design", "n_poses", "min_kg", "p05_kg", "p25_kg", "median_kg", "p75_kg",
                                      "p95_kg", "p99_kg", "max_kg", "mean_kg", "fraction_above_2x_median"],
               {**{c: ".3f" for c in ["min_kg", "p05_kg", "p25_kg", "median_kg", "p75_kg", "p95_kg", "p99_kg", "mean_kg"]},
                "max_kg": ".4g", "fraction_above_2x_median": PCT1},
               {"fraction_above_2x_median": "> 2 x median (%)"}))
    a("")
    fig("distribution_histogram")
    fig("distribution_map")


def _sensitivity(a, sensitivity, fig):
    a("## 8 Sensitivity")
    a("")
    a("Headline results per technology under each reading (docs/model.md section 2) and uncertain modelling choice. "
      "R is the Eq 54 factor and ΔR its relative change. Deltas are against the `default` row (the reach exponent-3 row against the exponent-1 row at the same reach). "
      "`method` says how each value was obtained. The safe speed is hands and fingers at M_gm, with the row's "
      "collision model and contact type. Not varied: reading (d) `lambda_form` (its as-printed form J A^-1 A J^T = "
      "J J^T contains no inertia, so the metric is no longer a mass), and `speed_cap`/`motion`, which change only "
      "the reachable speed of section 6, not M_gm, R or the safe speed; reading `structure_model = "
      "published_tensors`, whose structure bodies are the published UR link tensors minus the HD actuators: on the "
      "UR5e that difference is not a physical body (docs/calibration.md), so it is not a usable row. The "
      "`structure_share`, `calibration_actuator_mass` and `reflected_mass` rows are the unknowns of the calibration "
      "against the paper's Table 4 (docs/calibration.md). Table `sensitivity`:")
    a("")
    a(md_table(sensitivity.table, ["row", "technology", "ratio_opt", "M_gm_opt_kg", "R_100_HD_opt",
                                   "safe_speed_hands_m_s", "delta_ratio_opt_pct", "delta_M_gm_opt_kg_pct",
                                   "delta_R_100_HD_opt_pct", "delta_safe_speed_hands_m_s_pct", "at_bound", "n_poses",
                                   "method"],
               {"ratio_opt": ".4g", "M_gm_opt_kg": ".4f", "R_100_HD_opt": FACTOR, "safe_speed_hands_m_s": ".4f",
                "delta_ratio_opt_pct": "+.1f", "delta_M_gm_opt_kg_pct": "+.2f", "delta_R_100_HD_opt_pct": "+.2f",
                "delta_safe_speed_hands_m_s_pct": "+.2f", "technology": lambda t: LABEL[t]},
               {"ratio_opt": "optimal ratio", "M_gm_opt_kg": "M_gm (kg)", "R_100_HD_opt": "R (factor)",
                "safe_speed_hands_m_s": "safe speed (m/s)", "delta_ratio_opt_pct": "Δratio (%)",
                "delta_M_gm_opt_kg_pct": "ΔM_gm (%)", "delta_R_100_HD_opt_pct": "ΔR (%)",
                "delta_safe_speed_hands_m_s_pct": "Δspeed (%)"}))
    a("")
    a("Which assumptions move the conclusions (`sensitivity_summary`): `moves` lists a change of the ranking of "
      "the technologies by M_gm at their optima, an optimal ratio moving by more than 20 %, an R factor moving by "
      "more than 10 % (relative), an MR technology's R crossing 1 (no longer below/above HD 100:1), or an "
      "optimum reaching or leaving a bound.")
    a("")
    a(md_table(sensitivity.summary, ["row", "assumption", "ranking_by_M_gm", "max_abs_delta_ratio_opt_pct",
                                     "max_abs_delta_M_gm_opt_pct", "max_abs_delta_R_pct",
                                     "max_abs_delta_safe_speed_pct", "moves"],
               {"max_abs_delta_ratio_opt_pct": ".1f", "max_abs_delta_M_gm_opt_pct": ".2f", "max_abs_delta_R_pct": ".2f",
                "max_abs_delta_safe_speed_pct": ".2f"},
               {"ranking_by_M_gm": "M_gm at the optima, ascending", "max_abs_delta_ratio_opt_pct": "max |Δratio| (%)",
                "max_abs_delta_M_gm_opt_pct": "max |ΔM_gm| (%)", "max_abs_delta_R_pct": "max |ΔR| (%)",
                "max_abs_delta_safe_speed_pct": "max |Δspeed| (%)"}))
    a("")
    fig("sensitivity")


def _comparison(a, comparison):
    a("## 9 Comparison with the paper's qualitative statements")
    a("")
    a("The paper's Results section is not in the reference text; the statements are those of its abstract and "
      "section 2.7, checked against the numbers above with the stated criterion. `differs` means the numbers of "
      "this model do not support the statement as worded.")
    a("")
    pc = comparison.table
    a("Summary: " + "; ".join(f"{r.statement.split(')')[0]}) **{r.verdict}**" for r in pc.itertuples()) + ".")
    a("")
    for r in pc.itertuples():
        a(f"- **{r.statement}** — **{r.verdict}**. Criterion: {r.criterion}. Numbers: {r.evidence}.")
    a("")


def _task(a, g, task, fig):
    a("## 10 Task problems")
    a("")
    tk = task.task                       # the front's problem's; the three files share it but for the speed
    a(f"`problems/ur5e_task_{{gen2,gen3,hd}}.toml` (docs/problems.md): a UR5e-class task, {tk.payload_kg:g} kg "
      f"payload, {tk.reach_m:g} m reach kept, {tk.acceleration_m_s2:g} m/s^2 in every direction (and, MR only, while "
      f"moving at {tk.speed_m_s:g} m/s in every direction, velocity terms included) at >= {100 * tk.share:g} % of "
      f"{tk.n_poses} task poses; gearing ratios, reach, "
      f"wrist position and the six torques free; the median achievable safe speed "
      f"({getattr(task, 'region', 'hands_and_fingers').replace('_', ' ')}) maximised. "
      f"Solved with `codesign.solve.solve` ({g.multistart} starts, staged) on this sample. Table `task_designs`:")
    a("")
    d = task.designs
    cols = ["technology", "status", "converged_starts", "achievable_safe_speed_m_s", "M_gm_kg", "safe_speed_m_s",
            "reachable_fraction", "reach_m", "wrist_position"] + [f"ratio_j{j}" for j in range(1, 7)] \
        + [f"torque_j{j}_N_m" for j in range(1, 7)] + ["total_arm_mass_kg", "actuator_mass_kg", "solve_time_s"]
    a(md_table(d, [c for c in cols if c in d],
               {"achievable_safe_speed_m_s": ".4f", "M_gm_kg": ".4f", "safe_speed_m_s": ".4f",
                "reachable_fraction": PCT1, "reach_m": ".4g", "wrist_position": ".3g",
                **{f"ratio_j{j}": ".4g" for j in range(1, 7)}, **{f"torque_j{j}_N_m": ".4g" for j in range(1, 7)},
                "total_arm_mass_kg": ".3f", "actuator_mass_kg": ".3f", "solve_time_s": ".1f"},
               {"achievable_safe_speed_m_s": "achievable safe speed (m/s)", "M_gm_kg": "M_gm (kg)",
                "safe_speed_m_s": "safe speed (m/s)", "reachable_fraction": "reachable (%)", "reach_m": "reach (m)",
                "wrist_position": "wrist (0 wrist, 1 elbow)", "total_arm_mass_kg": "arm mass (kg)",
                "actuator_mass_kg": "actuators (kg)", "solve_time_s": "solve (s)"}))
    a("")
    a("Variables on a bound and active constraints, with their prices: the change of the objective (m/s) per unit "
      "the bound or requirement is tightened (negative: tightening costs speed). Table `task_constraints`:")
    a("")
    a(md_table(task.constraints, ["technology", "what", "price_per_unit", "price_unit"],
               {"price_per_unit": ".3g"}, {"what": "bound or constraint", "price_per_unit": "price"}))
    a("")
    for t, ws in task.warnings.items():
        for w in ws:
            a(f"* **Warning ({t}):** {w}")
    if any(task.warnings.values()):
        a("")
    st = task.designs.set_index("technology").status.get(FRONT_TECH)
    how = ("the point at the file's own payload is the task problem's solve above, and the front runs outward "
           "from it, each point warm from its neighbour" if st == "converged" else
           f"the task problem's solve above ended {st}, so the front's first point has its own starts and each "
           "later one a warm start from the one before")
    a(f"Pareto front of `ur5e_task_{FRONT_TECH}.toml` against the payload ({', '.join(f'{x:g}' for x in FRONT_PAYLOADS)} "
      f"kg; `codesign pareto`, warm starts along the front): {how}. Table `pareto_payload`:")
    a("")
    f = task.front
    a(md_table(f, [c for c in ["payload_kg", "status", "objective", "objective_per_unit", "M_gm_kg", "safe_speed_m_s",
                               "reachable_fraction", "total_arm_mass_kg", "actuator_mass_kg"] if c in f],
               {"objective": ".4f", "objective_per_unit": ".2e", "M_gm_kg": ".4f", "safe_speed_m_s": ".4f",
                "reachable_fraction": PCT1, "total_arm_mass_kg": ".3f", "actuator_mass_kg": ".3f"},
               {"payload_kg": "payload (kg)", "objective": "achievable safe speed (m/s)",
                "objective_per_unit": "per kg more payload (m/s)", "M_gm_kg": "M_gm (kg)",
                "safe_speed_m_s": "safe speed (m/s)", "reachable_fraction": "reachable (%)",
                "total_arm_mass_kg": "arm mass (kg)", "actuator_mass_kg": "actuators (kg)"}))
    a("")
    fig(f"pareto_payload_{FRONT_TECH}")


def _cycle(a, cycle, fig):
    prob, d = cycle.problem, cycle.designs
    path = prob.task_path
    by = d.set_index("design")
    hd = by.cycle_time_s.get(HD_100)
    a("## 11 Safe cycle time on a task path")
    a("")
    regions = ", ".join(dict.fromkeys(s.region.replace("_", " ") for s in path.segments))
    a(f"The [path] of `problems/{prob.name}.toml` (docs/path.md): a pick-and-place cycle of "
      f"{len(path.segments)} segments beside a person (body regions {regions}), {path.payload_kg:g} kg payload, "
      f"{sum(s.dwell_s for s in path.segments):g} s of dwells, {path.grid_points} grid intervals per segment "
      f"(`ReportGrid.cycle_grid_points`; the file's own: 50). Each cycle time (s) is the time-optimal profile at a "
      f"fixed design under the joint torques within the motor envelope, the motor speed limits and the ISO/TS 15066 "
      f"permissible speed of each segment's region at the reflected mass in the direction of motion, the solve of "
      f"`codesign evaluate --path FILE` (cold start); `shorter than HD 100:1` is 1 - T / T(HD 100:1) on the same path and "
      f"grid; R is the Eq 54 factor of the design's M_gm (section 1; the co-design's on this sample), the "
      f"workspace metric the shorter cycle is set beside. The fixed designs are HD 100:1 and each technology at its "
      f"optimal global ratio of section 1, with the UR5e's rated torques. `limited by` is the share of the path's "
      f"grid points (segment ends excluded) whose closest-to-active constraint is safety (the permissible speed), "
      f"the peak or RMS torque, the motor envelope (the torque where the motor's voltage-limited line has lowered "
      f"it: the motor's speed through the gearing) or the motor speed limit; N vs 2N is the relative change of "
      f"the cycle time on twice the grid. Table `cycle_designs`:")
    a("")
    t = d.copy()
    t["m_u_range"] = [("" if not np.isfinite(lo) else f"{lo:.2f}–{hi:.2f}") for lo, hi in
                      zip(t.get("m_u_min_kg", np.nan), t.get("m_u_max_kg", np.nan))]
    a(md_table(t, ["design", "status", "cycle_time_s", "shorter_cycle_than_hd_100", "R_100_HD"]
               + [f"share_{f}" for f in FAMILIES] + ["m_u_range", "grid_relative_difference"],
               {"cycle_time_s": ".3f", "shorter_cycle_than_hd_100": PCT1, "R_100_HD": FACTOR,
                **{f"share_{f}": PCT1 for f in FAMILIES}, "grid_relative_difference": PCT},
               {"cycle_time_s": "cycle (s)", "shorter_cycle_than_hd_100": "shorter than HD 100:1 (%)",
                "R_100_HD": "R_100:1,HD (M_gm factor)", "share_safety": "limited by safety (%)",
                "share_torque": "by torque (%)", "share_motor_envelope": "by motor envelope (%)",
                "share_motor_speed": "by motor speed limit (%)",
                "m_u_range": "m_u along the path (kg)", "grid_relative_difference": "N vs 2N (%)"}))
    a("")
    fixed = d[d.source == "section 1 optimum"].dropna(subset=["cycle_time_s"])
    if hd is not None and np.isfinite(hd) and len(fixed):
        f = fixed.loc[fixed.cycle_time_s.idxmin()]
        name = f"{LABEL[f.technology]} at {f.ratio:.3g}:1"
        a(f"HD 100:1 takes {hd:.3f} s. Of the fixed designs, {name} is the fastest: {f.cycle_time_s:.3f} s, "
          f"{100 * f.shorter_cycle_than_hd_100:.1f} % shorter, for an M_gm factor R = {f.R_100_HD:.2f}. Safety limits "
          f"{100 * by.share_safety[HD_100]:.0f} % of the path's points for HD 100:1 and {100 * f.share_safety:.0f} % "
          f"for {name}.")
        for r in fixed[(fixed.shorter_cycle_than_hd_100 < 0) & (fixed.R_100_HD > 1)].itertuples():   # lower M_gm, longer cycle
            fam = max(FAMILIES, key=lambda k: getattr(r, f"share_{k}"))
            a(f" {LABEL[r.technology]} at {r.ratio:.3g}:1 has a lower M_gm than HD 100:1 (R = {r.R_100_HD:.2f}) and a "
              f"longer cycle: {r.cycle_time_s:.3f} s, {-100 * r.shorter_cycle_than_hd_100:.1f} % longer, "
              f"{fam.replace('_', ' ')} limiting {100 * getattr(r, f'share_{fam}'):.0f} % of the path's points.")
    if cycle.solve is not None:
        s = cycle.solve
        row = by.loc[CODESIGN]
        start = by.cycle_time_s.get(CODESIGN_START, np.nan)
        if row.status == "converged":
            rr = ", ".join(f"{row[f'ratio_j{j}']:.3g}" for j in range(1, 7))
            tq = ", ".join(f"{row[f'torque_j{j}_N_m']:.3g}" for j in range(1, 7))
            a(f" The co-design (`codesign solve problems/{prob.name}.toml` on this grid and sample, "
              f"{row.converged_starts} starts converged, {s['solver'].get('total_time_s', float('nan')):.0f} s) "
              f"frees the six gearing ratios and torques under the problem's total-mass bound: "
              f"{row.cycle_time_s:.3f} s, {100 * row.shorter_cycle_than_hd_100:.1f} % shorter than HD 100:1 and "
              f"{100 * (1 - row.cycle_time_s / start):.1f} % shorter than its start design ({start:.3f} s); gearing "
              f"{rr}, torques {tq} N m.")
        else:
            a(f" The co-design did not converge ({row.status}); no co-designed cycle is reported.")
    a("")
    fig("cycle_speed_profile")
    if cycle.front is not None:
        _cycle_front(a, cycle.front, cycle.front_problem, fig)


def _cycle_front(a, front, prob, fig):
    ok = front[front.status == "converged"]
    hd = front.iloc[0]
    fractions = ", ".join(f"{f:g}" for f in front.bound_fraction_of_hd_100)
    a(f"**The cycle-time Pareto front.** `problems/{prob.name}.toml`, the reverse problem on the same path: the "
      f"lowest M_gm (hands and fingers) of the Gen2 arm, gearing and torques free under the same total-mass bound, "
      f"whose time-optimal safe cycle takes at most `path.max_cycle_time_s`. The bounds are {fractions} times HD "
      f"100:1's cycle time on this path at {prob.task_path.grid_points} intervals per segment "
      f"({hd.hd_100_cycle_time_s:.3f} s; `ReportGrid.cycle_front`, `ReportGrid.cycle_grid_points`, the file's own "
      f"grid: {file_grid_points(prob)}), tightest first, on this sample, by an epsilon-constraint sweep (as `codesign pareto` traces it "
      f"with `--quantity max_cycle_time_s`; the first point with {prob.solver.multistart} starts, "
      f"each later one warm from the previous optimum). `cycle reached` is the fixed-design time-optimal cycle at "
      f"each optimum (as `codesign evaluate --path FILE`); R is HD 100:1's M_gm on this sample "
      f"({hd.hd_100_M_gm_kg:.3f} kg) over the point's; the arm and actuator masses include the actuators on the "
      f"base (HD 100:1: {hd.hd_100_total_arm_mass_kg:.2f} kg and {hd.hd_100_actuator_mass_kg:.2f} kg). A point that "
      f"did not converge is listed with its status and no numbers. Table `cycle_pareto`:")
    a("")
    a(md_table(front, ["max_cycle_time_s", "bound_fraction_of_hd_100", "status", "M_gm_kg", "R_100_HD", "cycle_time_s",
                       "shorter_cycle_than_hd_100", "total_arm_mass_kg", "actuator_mass_kg", "objective_per_unit"],
               {"max_cycle_time_s": ".3f", "bound_fraction_of_hd_100": ".3g", "M_gm_kg": ".4f", "R_100_HD": FACTOR,
                "cycle_time_s": ".4f", "shorter_cycle_than_hd_100": PCT1, "total_arm_mass_kg": ".2f",
                "actuator_mass_kg": ".2f", "objective_per_unit": ".3g"},
               {"max_cycle_time_s": "cycle-time bound (s)", "bound_fraction_of_hd_100": "bound / HD 100:1 cycle",
                "M_gm_kg": "lowest M_gm (kg)", "R_100_HD": "R_100:1,HD", "cycle_time_s": "cycle reached (s)",
                "shorter_cycle_than_hd_100": "shorter than HD 100:1 (%)", "total_arm_mass_kg": "arm mass (kg)",
                "actuator_mass_kg": "actuators (kg)", "objective_per_unit": "dM_gm/dbound (kg/s)"}))
    a("")
    bad = front[front.status != "converged"]
    if len(ok) >= 2:
        lo, hi = ok.loc[ok.max_cycle_time_s.idxmin()], ok.loc[ok.max_cycle_time_s.idxmax()]
        a(f"From a bound of {hi.max_cycle_time_s:.3f} s to {lo.max_cycle_time_s:.3f} s "
          f"({100 * (1 - lo.max_cycle_time_s / hi.max_cycle_time_s):.1f} % shorter) the lowest M_gm rises from "
          f"{hi.M_gm_kg:.3f} kg to {lo.M_gm_kg:.3f} kg ({100 * (lo.M_gm_kg / hi.M_gm_kg - 1):+.1f} %) and the actuators "
          f"from {hi.actuator_mass_kg:.2f} kg to {lo.actuator_mass_kg:.2f} kg; at the tightest bound the cycle is "
          f"{100 * lo.shorter_cycle_than_hd_100:.1f} % shorter than HD 100:1's at R = {lo.R_100_HD:.2f}.")
    if len(bad):
        a(" Not converged (no result shown): " + ", ".join(
            f"{r.max_cycle_time_s:.3f} s ({r.status})" for r in bad.itertuples()) + ".")
    a("")
    fig("cycle_pareto_gen2")


def _count(df, col) -> int:
    return int(df[col].fillna(0).sum()) if col in df else 0


def _work(r) -> str:
    """'computed / resumed' sweep points and solves of one timing row."""
    def n(c):
        v = r.get(c)
        return 0 if v is None or v != v else int(v)
    parts = [f"{n('points_computed')} / {n('points_resumed')} points"]
    if n("solves_computed") or n("solves_resumed"):
        parts.append(f"{n('solves_computed')} / {n('solves_resumed')} solves")
    return ", ".join(parts)


def _timing(a, timing, compiled, machine):
    a("## 12 Timing")
    a("")
    steps = timing.iloc[:-1] if len(timing) else timing          # the last row is the run's total
    resumed = bool(steps["resumed"].fillna(False).astype(bool).any()) if "resumed" in steps else None
    total = timing.iloc[-1] if len(timing) else {}                # distinct sweep points of the whole run
    done = (f"{int(total.get('points_computed', 0))} sweep points and {_count(steps, 'solves_computed')} IPOPT "
            f"solves computed, {int(total.get('points_resumed', 0))} points and {_count(steps, 'solves_resumed')} "
            f"solves resumed from an earlier run's checkpoints")
    if resumed is None:
        a("Wall time of this run, per step.")
    elif resumed:
        a(f"**This run was resumed** ({done}): a step marked resumed timed the reading of checkpoints, not its work. "
          f"The last column gives each step's time in the last run of this output folder that did all of that step's "
          f"work (blank: none did); only those times say what the analyses cost.")
    else:
        a(f"**A fresh run** ({done}): every time below is real work.")
    a("")
    a(f"Per step: wall time, and the work done (computed in this run / resumed). The two background sweeps and the "
      f"lanes (the task problems' and the cycle's solves, their steps marked 'in the lane') run in worker processes while this process does the "
      f"steps listed after them, so their times overlap those rows; a background sweep's time runs until this "
      f"process needed its result (when its workers finished: `sweep_ended_s` of table `timing`); the total is the "
      f"wall time. {compiled} compiled libraries were built during the run (0 = warm compile cache). Measured on "
      f"{machine}.")
    a("")
    t = timing.copy()
    t["work"] = [_work(r) for r in t.to_dict("records")]
    cols = ["analysis", "time_s", "work"]
    if "fresh_time_s" in t:
        t["fresh"] = [("" if v is None or v != v else f"{v:.1f} ({m})") for v, m in
                      zip(t["fresh_time_s"], t.get("fresh_measured", [""] * len(t)))]
        t.loc[t.index[-1], "fresh"] = ""
        cols.append("fresh")
    a(md_table(t, cols=cols, formats={"time_s": ".1f"},
               headers={"time_s": "wall time (s)", "work": "computed / resumed",
                        "fresh": "fresh-run time (s, when measured)"}))
    a("")
