"""The results report: every analysis of the paper's section 2.7, and its sensitivity, regenerated.

`build_report(out_dir, ReportRun(...))` runs the analyses at one pose sample (ReportRun: how the
run is done: sample, grid, workers, readings, ...) and writes figures (PNG and PDF)
to OUT/figures, tables (CSV) to OUT/tables and a markdown page OUT/results.md (optionally also
a committed page, e.g. docs/results.md, with its PNGs copied next to it); it returns every
table as a DataFrame. One module per analysis, each a function of the run context
(context.ReportContext) and of the earlier results it needs, returning a small result object:

  global_ratio   M_gm and its structure-/actuator-only variants against one global ratio,
                 optima (Figures 8a-8c) and R_100:1,HD (Figure 9)
  wrist          the same with the wrist actuators at the elbow (Figure 11)
  reach          R_100:1,HD over reach x ratio (Figure 10)
  per_joint      per-joint optimal ratios (Table 3) and R, one ratio against six (Table 4)
  safety         ISO/TS 15066 safe speed per body region at each optimum, both collision models
  reachable      fraction of poses where the safe speed is reachable under motor speed limits
  distribution   the maximal reflected mass over the workspace (histogram, map over q3 x q5)
  sensitivity    headline results under each reading and uncertain modelling choice
  comparison     the paper's qualitative statements checked against the numbers
  task           the task problems (designs, active constraints with prices, warnings) and a
                 Pareto front of the achievable safe speed against the payload
  cycle          the safe cycle time on the task path of ur5e_cycle_gen2.toml: HD 100:1 and each
                 technology at its global-ratio optimum (x % shorter cycle, limiting constraints),
                 the cycle co-design, and (cycle_front) the Pareto front of the lowest M_gm
                 against a bound on the cycle time, HD 100:1 beside it
  fidelity       two runs' tables (default readings, paper preset) side by side against the
                 paper (docs/fidelity.md; `codesign report --fidelity`)

Shared: grids (constants, ReportGrid, sweep points), optimum (grid refinement, Brent),
context (run context, sweeps), parallel (OpenMP, partitions), style (plots), markdown and
page (the results page), build (build_report). Every grid goes through
codesign.study.sweep.run_sweep (checkpoints in OUT/sweeps/<name>/, so a rerun resumes).
Units: kg, m, m/s, s; ratios dimensionless. R_100:1,HD is the paper's Eq 54 factor
M_gm(HD 100:1) / M_gm (as are the `factor_vs_*` columns); `benefit_*`/`*_reduction*` columns are
fractions 1 - M_gm/M_gm,ref; `_pct` columns are relative changes in percent. `ReportRun(readings=...)`
applies readings overrides (a preset) to every analysis.
"""
from codesign.study.report.build import ReportRun, build_report
from codesign.study.report.grids import BOUNDS, FIGURES, TABLES, TECHS, ReportGrid
from codesign.study.report.sensitivity_rows import sensitivity_rows

__all__ = ["build_report", "ReportRun", "ReportGrid", "sensitivity_rows", "BOUNDS", "FIGURES", "TABLES", "TECHS"]
