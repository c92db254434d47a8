"""The results report: every analysis of the paper's section 2.7, and its sensitivity, regenerated.

`build_report(out_dir)` runs, at one pose sample (default: the ~115,000-pose default), the
analyses below and writes figures (PNG and PDF) to OUT/figures, tables (CSV) to OUT/tables
and a markdown page OUT/results.md (optionally also a committed page, e.g. docs/results.md,
with its PNGs copied to a figures/ folder next to it). It returns every table as a pandas
DataFrame. Each analysis is also a function of a `Report` (the run context) that returns its
main DataFrame:

  global_ratio       M_gm, structure-only and actuator-only M_gm against one global ratio,
                     optimum of each technology (paper Figures 8a-8c) and R_100:1,HD (Fig 9)
  wrist_at_elbow     the same with the wrist actuators at the elbow (Figure 11)
  reach_map          R_100:1,HD over reach x ratio (Figure 10)
  per_joint          per-joint optimal ratios (Table 3) and R, one ratio against six (Table 4)
  safe_speeds        ISO/TS 15066 safe speed per body region at each optimum, both collision models
  reachable          fraction of poses where the safe speed is reachable under motor speed limits
  distribution       the maximal reflected mass over the workspace (histogram, map over q3 x q5)
  sensitivity        headline results under each reading and uncertain modelling choice
  paper_comparison   the paper's qualitative statements checked against the numbers

Every grid of evaluations goes through `codesign.sweep.run_sweep` (checkpoints in
OUT/sweeps/<analysis>/, so a rerun resumes and computes only missing points). Optima on the
global-ratio curves are the sweep's grid minimum refined by bounded Brent
(`scipy.optimize.minimize_scalar`) on the exact sample median, through a WorkspaceEvaluator.
Units: kg, m, m/s; ratios dimensionless; R in percent only where a column says `_pct`.
"""
from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import datetime as _dt
import hashlib
import json
import os
import platform
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from codesign.metric.sampling import DEG, SampleSpec
from codesign.study.sweep import SweepPoint, load_points, run_sweep

TECHS = ("hd", "gen1", "gen2", "gen3")
LABEL = {"hd": "HD", "gen1": "Gen1", "gen2": "Gen2", "gen3": "Gen3"}
COLOR = {"hd": "#444444", "gen1": "#1f77b4", "gen2": "#2ca02c", "gen3": "#d62728"}
# Bounds of the paper, section 2.7: [5, 200] for MR actuators, [50, 160] for HD.
BOUNDS = {"hd": (50.0, 160.0), "gen1": (5.0, 200.0), "gen2": (5.0, 200.0), "gen3": (5.0, 200.0)}
REGION = "hands_and_fingers"
ARM = "ur5e"
REFERENCE_RATIO = 100.0
DPI = 110

FIGURES = ("fig8_global_ratio", "fig9_R_global_ratio", "fig10_reach_map", "fig11_wrist_at_elbow",
           "safe_speed_regions", "reachable_fraction", "distribution_histogram", "distribution_map",
           "sensitivity")
TABLES = ("global_ratio_sweep", "global_ratio_optima", "wrist_sweep", "wrist_optima", "reach_map",
          "reach_optima", "table3_per_joint_ratios", "table4_R_one_vs_six", "safe_speed_regions",
          "reachable_fraction", "distribution_summary", "sensitivity", "sensitivity_summary",
          "paper_comparison", "timing")


@dataclass(frozen=True)
class ReportGrid:
    """Sizes of the design grids (chosen for the time budget; see docs/results.md)."""
    n_global: int = 20                 # global ratio, log-spaced over each technology's bounds
    beyond_factors: tuple = (0.8, 1.25)   # extra points beyond the bounds (x lower, x upper)
    n_wrist: int = 10
    reaches: tuple = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3)   # m
    n_reach_ratios: int = 6            # per technology (HD also gets 100:1, the UR design)
    window_points: int = 3             # sensitivity: points around the default optimum
    window_factor: float = 1.35        # ... from r/f to r*f (clipped to the bounds)
    max_extensions: int = 4
    multistart: int = 2                # per-joint solves (Table 3)
    sensitivity_reach: float = 0.6     # m, reach of the structure-mass-exponent rows


@dataclass(frozen=True)
class SensitivityRow:
    name: str
    assumption: str
    readings: tuple = ()               # sorted (name, value) pairs
    sample: SampleSpec | None = None   # None: the report's sample
    reach: float | None = None         # m; None: the arm's own
    baseline: str = "default"


def sensitivity_rows(spec: SampleSpec, reach: float = 0.6):
    """The assumptions varied in the sensitivity table (docs/model.md section 2, workspace.md 1)."""
    rep = dataclasses.replace
    r345 = ((0.0, 90 * DEG), (-90 * DEG, 90 * DEG), (-90 * DEG, 90 * DEG), (-90 * DEG, 90 * DEG))
    return [
        SensitivityRow("default", "default readings and sample"),
        SensitivityRow("hd_zeta_as_printed", "(a) HD motor torque-to-inertia as printed (28.977)",
                       (("hd_zeta_reading", "as_printed"),)),
        SensitivityRow("clutch_exponent_0.54", "(b) clutch size-law exponent 0.54 (Eq 33 as printed)",
                       (("clutch_mass_exponent", 0.54),)),
        SensitivityRow("overload_table1", "(c) gearing overload OL_g from Table 1 in both models",
                       (("overload_source", "table1"),)),
        SensitivityRow("overload_table2", "(c) gearing overload OL_g from Table 2 in both models",
                       (("overload_source", "table2"),)),
        SensitivityRow("torque_brake", "(f) rated torque is the brake torque, T_a,ind = T/0.85 "
                       "(mass moves from structure to actuators in the calibration)",
                       (("torque_basis", "brake"),)),
        SensitivityRow("collision_paper_eq1", "(e) collision model: the paper's Eq 1", (("collision_model", "paper_eq1"),)),
        SensitivityRow("contact_quasi_static", "ISO/TS 15066 quasi-static contact limits", (("contact", "quasi_static"),)),
        SensitivityRow("det_threshold_0.001", "pose filter |det J| >= 0.001 m^3", sample=rep(spec, det_threshold=0.001)),
        SensitivityRow("det_threshold_0.02", "pose filter |det J| >= 0.02 m^3", sample=rep(spec, det_threshold=0.02)),
        SensitivityRow("joints345_90deg", "joints 3-5 sampled in [-90, 90] deg instead of full turns",
                       sample=rep(spec, ranges=r345)),
        SensitivityRow(f"reach{reach:g}_exponent1", f"reach {reach:g} m, structure mass ~ s^1 (same cross-sections); "
                       f"against the default 0.85 m arm this row shows the effect of the reach itself",
                       reach=reach),
        SensitivityRow(f"reach{reach:g}_exponent3", f"reach {reach:g} m, structure mass ~ s^3 (geometric similarity)",
                       (("structure_mass_exponent", 3.0),), reach=reach, baseline=f"reach{reach:g}_exponent1"),
    ]


# ---- OpenMP and process-pool workers ----------------------------------------------------
def _libgomp(load=False):
    try:
        return ctypes.CDLL("libgomp.so.1", mode=0 if load else getattr(os, "RTLD_NOLOAD", 4))
    except OSError:
        return None


@contextlib.contextmanager
def _one_thread_per_worker(active=True):
    """Local sweep workers run one OpenMP thread each (2 workers x 1 thread on 2 cores).

    OMP_NUM_THREADS=1 reaches spawned workers; this process's libgomp is loaded first, so
    it keeps its own thread count (it reads the variable once, when it is loaded).
    """
    if not active:
        yield
        return
    _libgomp(load=True)
    old = os.environ.get("OMP_NUM_THREADS")
    os.environ["OMP_NUM_THREADS"] = "1"
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("OMP_NUM_THREADS", None)
        else:
            os.environ["OMP_NUM_THREADS"] = old


@contextlib.contextmanager
def _serial_openmp_in_this_thread():
    """One OpenMP thread for the parallel regions started from this thread.

    Used (1) by this process while background sweep workers occupy the cores, and (2) around
    run_sweep for workers forked from this thread: libgomp is not fork-safe, and a child forked
    after the parent ran a 2-thread parallel region hangs in its first one; with the thread
    count at 1 while the pool forks, the children's regions are serial. (codesign.sweep now
    starts its workers with 'spawn', for which (2) is moot.)"""
    gomp = _libgomp()
    if gomp is None:
        yield
        return
    n = gomp.omp_get_max_threads()
    gomp.omp_set_num_threads(1)
    try:
        yield
    finally:
        gomp.omp_set_num_threads(n)


def _readings_tuple(d):
    return tuple(sorted(dict(d).items()))


def _pt(tech, ratio, spec, reach=None, wrist=None, readings=()):
    return SweepPoint(tech, float(ratio), None, None if reach is None else float(reach),
                      None if wrist is None else float(wrist), REGION, tuple(readings), ARM, spec)


# Relative costs of a sweep worker (unit: one point, ~0.2 s at the default sample on one core).
_COST_POINT, _COST_CONFIG, _COST_REFERENCE, _COST_SAMPLE = 1.0, 7.0, 5.0, 1.0


def partition_points(points, n):
    """Split points into n lists of whole model configurations, balancing an estimated cost
    (greedy, largest first). A configuration's evaluator, and a reading set's reference and a
    sample, are then built by one worker only, instead of by every worker that gets a share."""
    groups = {}
    for p in points:
        groups.setdefault(p.config(), []).append(p)
    parts = [{"cost": 0.0, "points": [], "refs": set(), "samples": set()} for _ in range(max(1, n))]
    order = sorted(groups.items(), key=lambda kv: -len(kv[1]))
    for cfg, pts in order:
        ref, spec = (cfg[0], cfg[3], cfg[5]), cfg[5]

        def cost(part):
            return (part["cost"] + _COST_CONFIG + _COST_POINT * len(pts)
                    + (0 if ref in part["refs"] else _COST_REFERENCE) + (0 if spec in part["samples"] else _COST_SAMPLE))
        best = min(parts, key=cost)
        best["cost"] = cost(best)
        best["points"] += pts
        best["refs"].add(ref)
        best["samples"].add(spec)
    return [p["points"] for p in parts if p["points"]]


class _Background:
    """A sweep running in threads while this process does other work: with the local pool,
    one single-worker sweep per core over a partition of whole configurations."""

    def __init__(self, rep, name, points, chunk, label=None):
        import threading
        self.rep, self.name = rep, name
        self.errors, self.dfs = [], []
        todo = rep._todo(name, points)
        if rep.scheduler is None:
            parts = partition_points(points, rep.workers or os.cpu_count() or 1)
            jobs = [(part, 1) for part in parts]
        else:
            parts, jobs = [points], [(points, rep.workers)]
        self.record = {"analysis": f"background sweep: {label or name} ({len(parts)} workers; overlaps the rows "
                                   f"below it)",
                       "time_s": 0.0, "points_computed": todo, "points_resumed": len(points) - todo}
        rep.timings.append(self.record)         # listed where it starts; time_s set when it ends
        self.t0 = time.perf_counter()
        self.threads = [threading.Thread(target=self._run, args=(pts, w, chunk), daemon=True) for pts, w in jobs]
        for th in self.threads:
            th.start()

    def _run(self, pts, workers, chunk):
        try:
            self.dfs.append(self.rep._run_sweep(self.name, pts, chunk, progress=False, workers=workers))
        except BaseException as exc:          # re-raised in result()
            self.errors.append(exc)

    def result(self):
        for th in self.threads:
            th.join()
        self.record["time_s"] = time.perf_counter() - self.t0
        self.rep.log(f"{self.record['analysis']}: {self.record['time_s']:.1f} s, "
                     f"{self.record['points_computed']} points computed, {self.record['points_resumed']} resumed")
        if self.errors:
            raise self.errors[0]
        return pd.concat(self.dfs, ignore_index=True) if self.dfs else pd.DataFrame()


# ---- the run context ----------------------------------------------------------------------
class Report:
    """State of one report run: output folders, sample, evaluators, tables, figures, timings."""

    def __init__(self, out_dir, sample: SampleSpec = SampleSpec(), grid: ReportGrid = ReportGrid(),
                 scheduler=None, workers=None, progress=True):
        self.out = Path(out_dir)
        for d in ("figures", "tables", "sweeps", "solves"):
            (self.out / d).mkdir(parents=True, exist_ok=True)
        self.spec, self.grid = sample, grid
        self.scheduler, self.workers, self.progress = scheduler, workers, progress
        self.tables: dict[str, pd.DataFrame] = {}
        self.figures: dict[str, str] = {}            # name -> caption
        self.timings: list[dict] = []
        self.defer_figures = False
        self._deferred = []
        self._evs, self._solves = {}, {}
        self._computed_keys, self._found_keys = set(), set()
        self._cur = None
        self.compiled = 0
        self.reference = self.optima = self.wrist_optima = self.reach_optima = None

    # -- bookkeeping
    def log(self, msg):
        if self.progress:
            print(f"[report] {msg}", flush=True)

    @contextlib.contextmanager
    def timed(self, name):
        rec = {"analysis": name, "time_s": 0.0, "points_computed": 0, "points_resumed": 0}
        prev, self._cur = self._cur, rec
        t = time.perf_counter()
        try:
            yield rec
        finally:
            rec["time_s"] = time.perf_counter() - t
            self._cur = prev
            self.timings.append(rec)
            self.log(f"{name}: {rec['time_s']:.1f} s ({rec['points_computed']} sweep points computed, "
                     f"{rec['points_resumed']} resumed)")

    def table(self, name, df: pd.DataFrame):
        self.tables[name] = df
        tmp = self.out / "tables" / f".{name}.csv"
        df.to_csv(tmp, index=False)
        os.replace(tmp, self.out / "tables" / f"{name}.csv")
        return df

    def draw(self, fn, *args):
        """Draw a figure now, or later (build_report defers figures to overlap a sweep)."""
        if self.defer_figures:
            self._deferred.append((fn, args))
        else:
            fn(self, *args)

    def draw_deferred(self):
        while self._deferred:
            fn, args = self._deferred.pop(0)
            fn(self, *args)

    def figure(self, name, fig, caption):
        import matplotlib.pyplot as plt
        for ext in ("png", "pdf"):
            tmp = self.out / "figures" / f".{name}.{ext}"
            fig.savefig(tmp, dpi=DPI, format=ext)
            os.replace(tmp, self.out / "figures" / f"{name}.{ext}")
        plt.close(fig)
        self.figures[name] = caption

    # -- sample and evaluators (this process)
    def sample(self, spec=None):
        from codesign.model.arm_model import ArmModel
        from codesign.metric.workspace import sample
        return sample(ArmModel(ARM).arm.path, spec or self.spec)

    def evaluator(self, tech, wrist=False, readings=(), spec=None):
        """Compiled evaluator of one configuration in this process (region: hands and fingers),
        the same model and sample as the sweep points of that configuration."""
        spec = spec or self.spec
        key = (tech, bool(wrist), tuple(readings), spec)
        if key not in self._evs:
            from codesign.metric.evaluator import WorkspaceEvaluator
            from codesign.model.arm_model import ArmModel
            from codesign.records.readings import Readings
            model = ArmModel(ARM, tech, Readings().replace(**dict(readings)), bool(wrist))
            self._evs[key] = WorkspaceEvaluator(model, self.sample(spec), model.catalogue.region(REGION))
        return self._evs[key]

    def point_metrics(self, ev, p, M_ref):
        """The sweep's metric set of one design (codesign.workspace.design_metrics), in this process."""
        from codesign.metric.workspace import design_metrics
        res = {k: v for k, v in design_metrics(ev, p, M_ref).items() if not isinstance(v, list)}
        res["n_poses"] = int(ev.n)
        return res

    # -- sweeps
    def _todo(self, name, points):
        """Number of points without a checkpoint; records which keys this run computes and which
        it finds from an earlier run."""
        out = self.out / "sweeps" / name
        done = set(load_points(out)) if (out / "points").exists() else set()
        keys = {(name, p.key()) for p in points}
        todo = {k for k in keys if k[1] not in done}
        self._computed_keys |= todo
        self._found_keys |= keys - todo
        return len(todo)

    def _run_sweep(self, name, points, chunk, progress, workers=None):
        with _serial_openmp_in_this_thread():
            return run_sweep(list(dict.fromkeys(points)), self.out / "sweeps" / name, scheduler=self.scheduler,
                             workers=workers or self.workers, progress=progress, chunk=chunk)

    def sweep(self, name, points, chunk=None) -> pd.DataFrame:
        """run_sweep into OUT/sweeps/<name> (resumes); counts computed/resumed points."""
        points = list(dict.fromkeys(points))
        todo = self._todo(name, points)
        df = self._run_sweep(name, points, chunk, self.progress)
        if self._cur is not None:
            self._cur["points_computed"] += todo
            self._cur["points_resumed"] += len(points) - todo
        return df

    def sweep_background(self, name, points, chunk=None, label=None) -> _Background:
        return _Background(self, name, list(dict.fromkeys(points)), chunk, label)


# ---- numerics ------------------------------------------------------------------------------
def ratio_grid(tech, n):
    lo, hi = BOUNDS[tech]
    return np.geomspace(lo, hi, n)


def _parabolic_min(r, M):
    """Minimum of M(r) from a sorted grid, without new evaluations: the parabola in log r through
    the grid minimum and its neighbours (the first or last three points when the minimum is at
    an end), its vertex kept inside the cells next to the grid minimum. Returns (r, M, where):
    where is 'interior', or 'lower edge'/'upper edge' when the estimate is the first/last point."""
    r, M = np.asarray(r, float), np.asarray(M, float)
    k, n = int(np.argmin(M)), len(r)
    if n < 3:
        return float(r[k]), float(M[k]), "lower edge" if k == 0 else "upper edge"
    j = min(max(k - 1, 0), n - 3)
    x = np.log(r[j:j + 3])
    a, b, c = np.polyfit(x, M[j:j + 3], 2)
    lo_x, hi_x = np.log(r[max(k - 1, 0)]), np.log(r[min(k + 1, n - 1)])
    xv = float(np.clip(-b / (2 * a), lo_x, hi_x)) if a > 0 else float(np.log(r[k]))
    Mv = a * xv * xv + b * xv + c
    if a <= 0 or Mv >= M[k]:
        xv, Mv = float(np.log(r[k])), float(M[k])
    if np.isclose(xv, np.log(r[0]), rtol=0, atol=1e-12):
        return float(r[0]), float(Mv), "lower edge"
    if np.isclose(xv, np.log(r[-1]), rtol=0, atol=1e-12):
        return float(r[-1]), float(Mv), "upper edge"
    return float(np.exp(xv)), float(Mv), "interior"


def refine_optimum(ev, tech, r, M, wrist=False, xatol=1e-4):
    """Grid minimum of a global-ratio curve refined by bounded Brent on the exact median.

    r, M: the sweep's in-bounds grid (sorted). Brent runs in log r over the two grid cells
    around the grid minimum; the result is the better of Brent's point and the grid point
    (both evaluated with the same program), so it is never worse than any grid value.
    Returns dict(ratio, M_gm_kg, nfev, source)."""
    from scipy.optimize import minimize_scalar
    model = ev.model
    wp = 1.0 if wrist else None

    def f(x):
        return float(np.median(ev.masses(model.design(ratio=float(np.exp(x)), wrist_position=wp))))

    r = np.asarray(r, float)
    k = int(np.argmin(M))
    a, b = np.log(r[max(k - 1, 0)]), np.log(r[min(k + 1, len(r) - 1)])
    res = minimize_scalar(f, bounds=(a, b), method="bounded", options={"xatol": xatol})
    f_grid = f(np.log(r[k]))
    if res.fun < f_grid:
        return {"ratio": float(np.exp(res.x)), "M_gm_kg": float(res.fun), "nfev": int(res.nfev) + 1,
                "source": "Brent"}
    return {"ratio": float(r[k]), "M_gm_kg": f_grid, "nfev": int(res.nfev) + 1, "source": "grid"}


def _at_bound(tech, ratio, rel=5e-3):
    lo, hi = BOUNDS[tech]
    if ratio <= lo * (1 + rel):
        return "lower"
    if ratio >= hi * (1 - rel):
        return "upper"
    return ""


def _cached_json(path: Path, key, compute):
    """compute() once per key; the result is kept in a JSON file for reruns."""
    try:
        data = json.loads(path.read_text()) if path.exists() else {}
    except (OSError, UnicodeDecodeError, ValueError) as exc:     # a damaged cache: set aside, recompute
        print(f"codesign: warning: {path} is unreadable ({exc.__class__.__name__}): moved to {path}.corrupt; "
              f"recomputing", file=sys.stderr)
        os.replace(path, path.with_name(path.name + ".corrupt"))
        data = {}
    k = json.dumps(key, sort_keys=True, default=str)
    if k not in data:
        data[k] = compute()
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(data, indent=1))
        os.replace(tmp, path)
    return data[k]


# ---- plotting helpers -----------------------------------------------------------------------
RC = {"font.size": 8.5, "axes.titlesize": 9, "axes.labelsize": 8.5, "legend.fontsize": 7.5, "axes.grid": True,
      "grid.alpha": 0.3, "figure.constrained_layout.use": True}


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _styled(fn):
    """Run a figure function under the report's matplotlib style (global rcParams untouched)."""
    import functools

    @functools.wraps(fn)
    def wrapper(*a, **k):
        with _plt().rc_context(RC):
            return fn(*a, **k)
    return wrapper


def _plain_log_axis(axis, ticks):
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter
    axis.set_major_locator(FixedLocator(ticks))
    axis.set_major_formatter(ScalarFormatter())
    axis.set_minor_formatter(NullFormatter())


def _log_ratio_axis(ax):
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter
    ax.set_xscale("log")
    ticks = [3, 5, 10, 20, 30, 50, 100, 200, 300]
    ax.xaxis.set_major_locator(FixedLocator(ticks))
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("global gearing ratio i (-)")


# ---- analyses -------------------------------------------------------------------------------
GRIDS = "grids"            # sweep folder of every grid (global ratio, wrist, reach map, sensitivity)


def global_points(rep):
    g = rep.grid
    pts = []
    for t in TECHS:
        lo, hi = BOUNDS[t]
        rs = list(ratio_grid(t, g.n_global)) + [lo * f for f in g.beyond_factors if f < 1] + \
            [hi * f for f in g.beyond_factors if f > 1]
        pts += [_pt(t, r, rep.spec) for r in rs]
    return pts + [_pt("hd", REFERENCE_RATIO, rep.spec)]


def wrist_points(rep):
    return [_pt(t, r, rep.spec, wrist=1.0) for t in TECHS for r in ratio_grid(t, rep.grid.n_wrist)] + \
        [_pt("hd", REFERENCE_RATIO, rep.spec, wrist=1.0)]


def reach_points(rep):
    pts = []
    for t in TECHS:
        rs = sorted(list(ratio_grid(t, rep.grid.n_reach_ratios)) + ([REFERENCE_RATIO] if t == "hd" else []))
        pts += [_pt(t, r, rep.spec, reach=R) for R in rep.grid.reaches for r in rs]
    return pts


def _optimum(rep, curve, t, d, wrist=False):
    """Refined optimum of one curve (sorted sweep rows d) and the sweep metrics there, computed
    with this process's evaluator; kept in OUT/sweeps/refinements.json for reruns."""
    key = {"curve": curve, "tech": t, "sample": rep.spec.key(), "keys": list(d.key)}

    def compute():
        ev = rep.evaluator(t, wrist)
        r = refine_optimum(ev, t, d.ratio.values, d.M_gm_kg.values, wrist=wrist)
        p = ev.model.design(ratio=r["ratio"], wrist_position=1.0 if wrist else None)
        return {"refine": r, "metrics": rep.point_metrics(ev, p, float(d.M_gm_reference_kg.iloc[0]))}
    return _cached_json(rep.out / "sweeps" / "refinements.json", key, compute)


def global_ratio(rep: Report) -> pd.DataFrame:
    """Figures 8a-8c and 9: M_gm, structure-only and actuator-only M_gm and R_100:1,HD against
    one global ratio, with the optimum of each technology (sweep grid + Brent on the exact
    median; the metrics at the optimum come from the same evaluator)."""
    with rep.timed("global ratio (Figures 8, 9)"):
        df = rep.sweep(GRIDS, global_points(rep))
        df["in_bounds"] = [BOUNDS[t][0] * (1 - 1e-9) <= r <= BOUNDS[t][1] * (1 + 1e-9)
                           for t, r in zip(df.technology, df.ratio)]
        df = df.sort_values(["technology", "ratio"]).reset_index(drop=True)
        rep.reference = df[(df.technology == "hd") & np.isclose(df.ratio, REFERENCE_RATIO)].iloc[0]
        out = []
        for t in TECHS:
            d = df[(df.technology == t) & df.in_bounds].sort_values("ratio")
            k = int(np.argmin(d.M_gm_kg.values))
            res = _optimum(rep, "global", t, d)
            r_, o = res["refine"], res["metrics"]
            beyond = df[(df.technology == t) & ~df.in_bounds]
            b_best = beyond.loc[beyond.M_gm_kg.idxmin()] if len(beyond) else None
            flat = d[d.M_gm_kg <= 1.005 * o["M_gm_kg"]].ratio
            out.append({"technology": t, "ratio_opt": r_["ratio"], "M_gm_opt_kg": o["M_gm_kg"],
                        "M_gm_structure_opt_kg": o["M_gm_structure_kg"], "M_gm_actuator_opt_kg": o["M_gm_actuator_kg"],
                        "R_100_HD_opt": o["R_100_HD"], "safe_speed_opt_m_s": o["safe_speed_m_s"],
                        "reachable_fraction_opt": o["reachable_fraction"], "MRM_opt_kg": o["MRM_kg"],
                        "at_bound": _at_bound(t, r_["ratio"]), "lower_bound": BOUNDS[t][0], "upper_bound": BOUNDS[t][1],
                        "ratio_grid_min": float(d.ratio.values[k]), "M_gm_grid_min_kg": float(d.M_gm_kg.values[k]),
                        "refine_source": r_["source"], "refine_evaluations": r_["nfev"],
                        "ratio_within_0.5pct_lo": float(flat.min()) if len(flat) else r_["ratio"],
                        "ratio_within_0.5pct_hi": float(flat.max()) if len(flat) else r_["ratio"],
                        "best_beyond_bounds_ratio": None if b_best is None else b_best.ratio,
                        "best_beyond_bounds_M_gm_kg": None if b_best is None else b_best.M_gm_kg,
                        "beyond_bounds_improves": bool(b_best is not None and b_best.M_gm_kg < o["M_gm_kg"])})
        opt = pd.DataFrame(out)
        rep.table("global_ratio_sweep", df)
        rep.table("global_ratio_optima", opt)
        rep.optima = opt.set_index("technology")
        rep.draw(_fig8, df, opt)
        rep.draw(_fig9, df, opt)
    return df


def _curve(df, t, col, in_bounds=True):
    d = df[(df.technology == t) & (df.in_bounds == in_bounds)].sort_values("ratio")
    return d.ratio.values, d[col].values


@_styled
def _fig8(rep, df, opt):
    plt = _plt()
    fig, axs = plt.subplots(1, 3, figsize=(11, 3.6))
    cols = [("M_gm_kg", "M_gm_opt_kg", "(a) total: $M_{gm}$ (kg)"),
            ("M_gm_structure_kg", "M_gm_structure_opt_kg", "(b) structure only ($A = A_s$), $M_{gm}$ (kg)"),
            ("M_gm_actuator_kg", "M_gm_actuator_opt_kg", "(c) actuators only ($A = A_a$), $M_{gm}$ (kg)")]
    M_ref = rep.reference.M_gm_kg
    for ax, (c, co, lab) in zip(axs, cols):
        for t in TECHS:
            x, y = _curve(df, t, c)
            ax.plot(x, y, color=COLOR[t], label=LABEL[t])
            xb, yb = _curve(df, t, c, False)
            ax.plot(xb, yb, "o", mfc="none", ms=3.5, color=COLOR[t])
            o = opt[opt.technology == t].iloc[0]
            ax.plot(o.ratio_opt, o[co], "*", ms=10, color=COLOR[t], mec="k", mew=0.5)
        _log_ratio_axis(ax)
        ax.set_ylabel(lab)
    axs[2].set_yscale("log")
    axs[0].axhline(M_ref, color="k", ls=":", lw=0.8)
    axs[0].plot([], [], "*", color="0.5", mec="k", mew=0.5, ms=9, label="optimum (grid + Brent)")
    axs[0].plot([], [], "o", color="0.5", mfc="none", ms=3.5, label="outside the paper's bounds")
    axs[0].plot([], [], ":", color="k", lw=0.8, label=f"HD 100:1 reference, {M_ref:.2f} kg")
    top = df[df.in_bounds].M_gm_kg.max()
    axs[0].set_ylim(top=1.55 * top)
    axs[0].legend(loc="upper left", ncol=2, fontsize=6.8)
    axs[0].set_title("Figure 8a: M_gm against the global ratio")
    axs[1].set_title("Figure 8b: structural contribution")
    axs[2].set_title("Figure 8c: actuator-inertia contribution")
    fig.suptitle(f"UR5e, one gearing ratio on all six joints; median over {int(rep.reference.n_poses):,} poses "
                 f"(stars: optimum with the total)", fontsize=9)
    rep.figure("fig8_global_ratio", fig, "M_gm against the global gearing ratio (a), its structure-only (b) "
               "and actuator-only (c) variants; stars mark the optimum of the total, at which (b) and (c) are "
               "also evaluated; hollow circles lie outside the paper's bounds ([5, 200] MR, [50, 160] HD).")


@_styled
def _fig9(rep, df, opt):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.2, 3.8))
    for t in TECHS:
        x, y = _curve(df, t, "R_100_HD")
        ax.plot(x, 100 * y, color=COLOR[t], label=LABEL[t])
        xb, yb = _curve(df, t, "R_100_HD", False)
        ax.plot(xb, 100 * yb, "o", mfc="none", ms=3.5, color=COLOR[t])
        o = opt[opt.technology == t].iloc[0]
        ax.plot(o.ratio_opt, 100 * o.R_100_HD_opt, "*", ms=10, color=COLOR[t], mec="k", mew=0.5)
        off, ha = {"gen2": ((-8, -13), "right"), "gen3": ((-8, 6), "right")}.get(t, ((4, 5), "left"))
        ax.annotate(f"{100 * o.R_100_HD_opt:.1f} % at {o.ratio_opt:.3g}:1", (o.ratio_opt, 100 * o.R_100_HD_opt),
                    textcoords="offset points", xytext=off, ha=ha, fontsize=7, color=COLOR[t])
    ax.axhline(0, color="k", lw=0.8)
    _log_ratio_axis(ax)
    ax.set_ylabel("$R_{100:1,HD}$ (%)")
    ax.plot([], [], "*", color="0.5", mec="k", mew=0.5, ms=9, label="optimum")
    ax.legend(loc="lower left")
    ax.set_title("Figure 9: reflected-mass reduction against UR HD 100:1")
    rep.figure("fig9_R_global_ratio", fig, "R_100:1,HD = 1 - M_gm/M_gm(HD 100:1, unit reach) against the global "
               "ratio; stars: optima of M_gm.")


def _need(rep, attr, fn):
    if getattr(rep, attr, None) is None:
        fn(rep)


def wrist_at_elbow(rep: Report) -> pd.DataFrame:
    """Figure 11: the global-ratio curves with the wrist actuators at the elbow."""
    _need(rep, "optima", global_ratio)
    with rep.timed("wrist at elbow (Figure 11)"):
        df = rep.sweep(GRIDS, wrist_points(rep)).sort_values(["technology", "ratio"]).reset_index(drop=True)
        df["in_bounds"] = True
        hd100w = df[(df.technology == "hd") & np.isclose(df.ratio, REFERENCE_RATIO)].iloc[0]
        out = []
        for t in TECHS:
            d = df[df.technology == t].sort_values("ratio")
            res = _optimum(rep, "wrist", t, d, wrist=True)
            r_, o = res["refine"], res["metrics"]
            b = rep.optima.loc[t]
            out.append({"technology": t, "ratio_opt": r_["ratio"], "M_gm_opt_kg": o["M_gm_kg"],
                        "M_gm_structure_opt_kg": o["M_gm_structure_kg"], "M_gm_actuator_opt_kg": o["M_gm_actuator_kg"],
                        "R_100_HD_opt": o["R_100_HD"], "refine_source": r_["source"], "at_bound": _at_bound(t, r_["ratio"]),
                        "baseline_ratio_opt": b.ratio_opt, "baseline_M_gm_opt_kg": b.M_gm_opt_kg,
                        "baseline_R_100_HD_opt": b.R_100_HD_opt,
                        "M_gm_reduction_vs_baseline": 1 - o["M_gm_kg"] / b.M_gm_opt_kg,
                        "M_gm_hd100_wrist_kg": hd100w.M_gm_kg,
                        "benefit_vs_hd100_same_arm": 1 - o["M_gm_kg"] / hd100w.M_gm_kg,
                        "baseline_benefit_vs_hd100": 1 - b.M_gm_opt_kg / rep.reference.M_gm_kg})
        opt = pd.DataFrame(out)
        hw, hb = opt.set_index("technology").M_gm_opt_kg["hd"], rep.optima.loc["hd"].M_gm_opt_kg
        opt["benefit_vs_hd_opt_same_arm"] = 1 - opt.M_gm_opt_kg / hw
        opt["baseline_benefit_vs_hd_opt"] = 1 - opt.baseline_M_gm_opt_kg / hb
        rep.table("wrist_sweep", df)
        rep.table("wrist_optima", opt)
        rep.wrist_optima = opt.set_index("technology")
        rep.draw(_fig11, df, opt)
    return df


@_styled
def _fig11(rep, df, opt):
    plt = _plt()
    base = rep.tables["global_ratio_sweep"]
    fig, axs = plt.subplots(1, 4, figsize=(13, 3.5))
    cols = [("M_gm_kg", "M_gm_opt_kg", "$M_{gm}$ (kg)", False), ("M_gm_structure_kg", "M_gm_structure_opt_kg",
            "structure only, $M_{gm}$ (kg)", False), ("M_gm_actuator_kg", "M_gm_actuator_opt_kg",
            "actuators only, $M_{gm}$ (kg)", True), ("R_100_HD", "R_100_HD_opt", "$R_{100:1,HD}$ (%)", False)]
    for ax, (c, co, lab, logy) in zip(axs, cols):
        s = 100 if c == "R_100_HD" else 1
        for t in TECHS:
            d = df[df.technology == t]
            ax.plot(d.ratio, s * d[c], color=COLOR[t], label=f"{LABEL[t]}, wrist at elbow")
            x, y = _curve(base, t, c)
            ax.plot(x, s * y, color=COLOR[t], ls="--", lw=0.8, alpha=0.8)
            o = opt[opt.technology == t].iloc[0]
            ax.plot(o.ratio_opt, s * o[co], "*", ms=10, color=COLOR[t], mec="k", mew=0.5)
        _log_ratio_axis(ax)
        ax.set_ylabel(lab)
        if logy:
            ax.set_yscale("log")
    axs[3].axhline(0, color="k", lw=0.8)
    axs[0].plot([], [], "--", color="0.4", lw=0.8, label="wrist actuators at the wrist (baseline)")
    axs[0].legend(loc="upper right", fontsize=6.5)
    fig.suptitle("Figure 11: UR5e with the three wrist actuators at the elbow (wrist_position = 1); "
                 "stars: optima", fontsize=9)
    rep.figure("fig11_wrist_at_elbow", fig, "M_gm, its structure-only and actuator-only variants and R_100:1,HD "
               "against the global ratio with the wrist actuators delocalised to the elbow (solid), against the "
               "baseline arm (dashed); stars: optima with the wrist at the elbow.")


def reach_map(rep: Report) -> pd.DataFrame:
    """Figure 10: R_100:1,HD over reach x global ratio, per technology (reference: HD 100:1 at
    the UR5e's own reach), with the optimal ratio at each reach."""
    g = rep.grid
    with rep.timed("reach map (Figure 10)"):
        df = rep.sweep(GRIDS, reach_points(rep)).sort_values(["technology", "reach", "ratio"]).reset_index(drop=True)
        hd100 = df[(df.technology == "hd") & np.isclose(df.ratio, REFERENCE_RATIO)].set_index("reach").M_gm_kg
        df["M_gm_hd100_same_reach_kg"] = df.reach.map(hd100)
        df["benefit_vs_hd100_same_reach"] = 1 - df.M_gm_kg / df.M_gm_hd100_same_reach_kg
        rows = []
        for t in TECHS:
            for R in g.reaches:
                d = df[(df.technology == t) & np.isclose(df.reach, R)].sort_values("ratio")
                r, M, where = _parabolic_min(d.ratio.values, d.M_gm_kg.values)
                M_ref = float(d.M_gm_reference_kg.iloc[0])
                rows.append({"technology": t, "reach_m": R, "ratio_opt": r, "M_gm_opt_kg": M,
                             "R_100_HD_opt": 1 - M / M_ref, "where": where,
                             "M_gm_hd100_same_reach_kg": float(hd100.loc[d.reach.iloc[0]]),
                             "benefit_vs_hd100_same_reach": 1 - M / float(hd100.loc[d.reach.iloc[0]])})
        opt = pd.DataFrame(rows)
        hd_opt = opt[opt.technology == "hd"].set_index("reach_m").M_gm_opt_kg
        opt["M_gm_hd_opt_same_reach_kg"] = opt.reach_m.map(hd_opt)
        opt["benefit_vs_hd_opt_same_reach"] = 1 - opt.M_gm_opt_kg / opt.M_gm_hd_opt_same_reach_kg
        rep.table("reach_map", df)
        rep.table("reach_optima", opt)
        rep.reach_optima = opt
        rep.draw(_fig10, df, opt)
    return df


@_styled
def _fig10(rep, df, opt):
    plt = _plt()
    from matplotlib.colors import TwoSlopeNorm
    fig, axs = plt.subplots(1, 4, figsize=(13, 3.6), sharey=True)
    vals = 100 * df.R_100_HD.values
    vmin = max(min(vals.min(), -1.0), -100.0)
    norm = TwoSlopeNorm(vcenter=0.0, vmin=vmin, vmax=max(vals.max(), 1.0))
    for ax, t in zip(axs, TECHS):
        d = df[df.technology == t]
        rs = np.sort(d.ratio.unique())
        Rs = np.sort(d.reach.unique())
        Z = d.pivot(index="reach", columns="ratio", values="R_100_HD").loc[Rs, rs].values * 100
        lx = np.log(rs)
        ex = np.exp(np.concatenate([[lx[0] - (lx[1] - lx[0]) / 2], (lx[1:] + lx[:-1]) / 2, [lx[-1] + (lx[-1] - lx[-2]) / 2]]))
        ey = np.concatenate([[Rs[0] - (Rs[1] - Rs[0]) / 2], (Rs[1:] + Rs[:-1]) / 2, [Rs[-1] + (Rs[-1] - Rs[-2]) / 2]])
        pc = ax.pcolormesh(ex, ey, Z, cmap="RdBu", norm=norm, shading="flat")
        if np.nanmin(Z) < 0 < np.nanmax(Z):
            ax.contour(rs, Rs, Z, levels=[0.0], colors="k", linewidths=0.8)
        o = opt[opt.technology == t]
        ax.plot(o.ratio_opt, o.reach_m, "w*-", ms=7, mec="k", mew=0.5, lw=1, label="optimal ratio at each reach")
        ax.axhline(0.85, color="k", ls=":", lw=0.8)
        _log_ratio_axis(ax)
        ax.set_xlim(ex[0], ex[-1])
        ax.set_title(f"{LABEL[t]} (ratio bounds {BOUNDS[t][0]:g}-{BOUNDS[t][1]:g})")
    axs[0].set_ylabel("reach (m); dotted: UR5e 0.85 m")
    axs[0].legend(loc="lower left", fontsize=6.5)
    cb = fig.colorbar(pc, ax=axs, shrink=0.9, extend="min" if vals.min() < vmin else "neither")
    cb.set_label("$R_{100:1,HD}$ (%)   (reference: HD 100:1 at 0.85 m)")
    fig.suptitle("Figure 10: reflected-mass reduction over reach x global ratio (black line: R = 0)", fontsize=9)
    rep.figure("fig10_reach_map", fig, "R_100:1,HD over reach (0.5-1.3 m, all lengths scaled, structure mass ~ s) "
               "and the global ratio, one panel per technology; the reference is the UR5e (HD 100:1) at its own "
               "0.85 m reach; white stars: optimal ratio at each reach (grid + parabola).")


def per_joint_solves(rep: Report) -> dict:
    """Solve problems/ur5e_per_joint_{tech}.toml (multistart reduced) on the report's sample;
    results kept in OUT/solves/<problem>/ and reused on a rerun with the same key."""
    from codesign.problem.loader import load_problem
    from codesign.solve.multistart import solve
    root = Path(__file__).resolve().parents[3] / "problems"
    for t in TECHS:
        if t in rep._solves:
            continue
        prob = load_problem(root / f"ur5e_per_joint_{t}.toml")
        prob = dataclasses.replace(prob, sample=rep.spec,
                                   solver=dataclasses.replace(prob.solver, multistart=rep.grid.multistart))
        out = rep.out / "solves" / prob.name
        from codesign.study.sweep import code_fingerprint
        from codesign.infra.provenance import code_fingerprint as fingerprint
        solver_code = fingerprint(("solve", "problem"))
        marker = {"sha256": prob.sha256, "sample": rep.spec.key(), "multistart": rep.grid.multistart,
                  "model_code": code_fingerprint(), "solver_code": solver_code}
        mfile = out / "report_key.json"
        res = None
        if mfile.exists() and (out / "result.json").exists():
            try:
                if json.loads(mfile.read_text()) == marker:
                    res = json.loads((out / "result.json").read_text())
            except json.JSONDecodeError:
                res = None
        if res is None:
            res = solve(prob, out, progress=(lambda *a: rep.log(" ".join(map(str, a)))) if rep.progress
                        else (lambda *a: None), sample=rep.sample())
            mfile.write_text(json.dumps(marker))
        rep._solves[t] = res
    return rep._solves


def per_joint(rep: Report) -> pd.DataFrame:
    """Tables 3 and 4: per-joint optimal ratios (IPOPT, problems/ur5e_per_joint_*.toml,
    multistart reduced) and R_100:1,HD with one global ratio against six ratios."""
    _need(rep, "optima", global_ratio)
    rows, t4 = [], []
    with rep.timed("per-joint ratios (Tables 3, 4)"):
        solves = per_joint_solves(rep)
        for t in TECHS:
            res = solves[t]
            row = {"technology": t, "status": res["status"],
                   "converged_starts": f"{res['solver']['n_converged']}/{res['solver']['multistart']}"}
            if res["status"] == "converged":
                rr = res["design"]["gear_ratios"]
                m = res["metrics"]
                row.update({f"ratio_j{j + 1}": rr[j] for j in range(6)})
                row.update({"M_gm_kg": m["M_gm_kg"], "M_gm_smooth_kg": m["M_gm_smooth_kg"], "R_100_HD": m["R_100_HD"],
                            "joints_at_bound": ",".join(f"{j + 1}{'L' if _at_bound(t, x) == 'lower' else 'U'}"
                                                        for j, x in enumerate(rr) if _at_bound(t, x))})
            rows.append(row)
            o = rep.optima.loc[t]
            t4.append({"technology": t, "ratio_global_opt": o.ratio_opt, "M_gm_global_kg": o.M_gm_opt_kg,
                       "R_global": o.R_100_HD_opt, "M_gm_six_ratios_kg": row.get("M_gm_kg", np.nan),
                       "R_six_ratios": row.get("R_100_HD", np.nan),
                       "gain_pp": 100 * (row.get("R_100_HD", np.nan) - o.R_100_HD_opt)})
        df = rep.table("table3_per_joint_ratios", pd.DataFrame(rows))
        rep.table("table4_R_one_vs_six", pd.DataFrame(t4))
    return df


def safe_speeds(rep: Report) -> pd.DataFrame:
    """ISO/TS 15066 safe speed at M_gm for every body region, for HD 100:1 and each technology at
    its optimum, under the ISO reduced-mass model and the paper's Eq 1 (transient contact).
    v_safe(M_gm) is the same function (collision.safe_speed) the sweep applies to M_gm."""
    from codesign.model.safety import safe_speed
    from codesign.records.catalogue import default_catalogue
    from codesign.records.readings import Readings
    _need(rep, "optima", global_ratio)
    with rep.timed("safe speed per body region"):
        designs = [("HD 100:1 (reference)", "hd", REFERENCE_RATIO, float(rep.reference.M_gm_kg))] + \
            [(f"{LABEL[t]} at optimum", t, float(rep.optima.loc[t].ratio_opt), float(rep.optima.loc[t].M_gm_opt_kg))
             for t in TECHS]
        rows = []
        for name, reg in default_catalogue().regions.items():
            for label, t, r, M in designs:
                row = {"region": name, "design": label, "technology": t, "ratio": r, "M_gm_kg": M,
                       "m_H_kg": reg.m_H, "k_N_per_m": reg.k,
                       "F_limit_transient_N": reg.force_limit("transient"),
                       "transient_limit_given": reg.F_transient is not None}
                for cm in ("iso_reduced_mass", "paper_eq1"):
                    row[f"safe_speed_{cm}_m_s"] = float(safe_speed(M, reg, Readings(collision_model=cm)))
                rows.append(row)
        df = rep.table("safe_speed_regions", pd.DataFrame(rows))
        rep.draw(_fig_safe, df, [d[0] for d in designs])
    return df


@_styled
def _fig_safe(rep, df, designs):
    plt = _plt()
    regions = list(dict.fromkeys(df.region))
    fig, axs = plt.subplots(1, 2, figsize=(11, 5.2), sharey=True)
    colors = ["#999999"] + [COLOR[t] for t in TECHS]
    h = 0.8 / len(designs)
    y = np.arange(len(regions))
    for ax, cm, title in zip(axs, ("iso_reduced_mass", "paper_eq1"),
                             ("ISO/TS 15066 reduced mass", "paper's Eq 1 (inelastic impact, grounded spring)")):
        for k, (dname, c) in enumerate(zip(designs, colors)):
            d = df[df.design == dname].set_index("region").loc[regions]
            ax.barh(y + (k - (len(designs) - 1) / 2) * h, d[f"safe_speed_{cm}_m_s"], height=h, color=c, label=dname)
        ax.set_xscale("log")
        _plain_log_axis(ax.xaxis, [0.05, 0.1, 0.2, 0.5, 1, 2, 5])
        ax.set_xlabel("safe speed at $M_{gm}$ (m/s), transient contact")
        ax.set_title(title)
    axs[0].set_yticks(y)
    axs[0].set_yticklabels([r.replace("_", " ") + ("*" if not df[df.region == r].transient_limit_given.iloc[0] else "")
                            for r in regions])
    axs[0].invert_yaxis()
    axs[1].legend(loc="upper right")
    fig.suptitle("Safe speed per ISO/TS 15066 body region at each technology's optimal global ratio "
                 "(* no transient limit in the standard: quasi-static limit used)", fontsize=9)
    rep.figure("safe_speed_regions", fig, "ISO/TS 15066 safe speed at M_gm per body region, for the UR5e "
               "(HD 100:1) and each technology at its optimal global ratio, under both collision models.")


def reachable(rep: Report) -> pd.DataFrame:
    """Fraction of poses where the ISO safe speed (hands) is reachable under the motor speed
    limits, against the global ratio (from the global-ratio sweep)."""
    _need(rep, "optima", global_ratio)
    with rep.timed("reachable safe speed"):
        g = rep.tables["global_ratio_sweep"]
        df = g[g.in_bounds][
            ["technology", "ratio", "reachable_fraction", "median_reachable_speed_m_s",
             "median_achievable_safe_speed_m_s", "safe_speed_m_s", "region"]].reset_index(drop=True)
        rep.table("reachable_fraction", df)
        rep.draw(_fig_reachable, df)
    return df


@_styled
def _fig_reachable(rep, df):
    plt = _plt()
    fig, axs = plt.subplots(1, 2, figsize=(10, 3.7))
    for t in TECHS:
        d = df[df.technology == t]
        axs[0].plot(d.ratio, 100 * d.reachable_fraction, color=COLOR[t], label=LABEL[t])
        axs[1].plot(d.ratio, d.median_achievable_safe_speed_m_s, color=COLOR[t], label=f"{LABEL[t]}: achievable")
        axs[1].plot(d.ratio, d.safe_speed_m_s, color=COLOR[t], ls=":", lw=0.9)
        o = rep.optima.loc[t]
        axs[0].plot(o.ratio_opt, 100 * o.reachable_fraction_opt, "*", ms=10, color=COLOR[t], mec="k", mew=0.5)
    axs[1].plot([], [], ":", color="0.3", label="ISO safe speed at $M_{gm}$")
    for ax in axs:
        _log_ratio_axis(ax)
    axs[0].set_ylabel("poses where the safe speed is reachable (%)")
    axs[1].set_ylabel("median over poses of min($v_{safe}$, $v_{reach}$) (m/s)")
    axs[0].legend()
    axs[1].legend(fontsize=6.5)
    axs[0].set_title("reachable fraction (stars: M_gm optima)")
    axs[1].set_title("median achievable safe speed")
    fig.suptitle("Motor speed limits (codesign/data/motors.toml) against the ISO/TS 15066 safe speed, "
                 "hands and fingers, transient", fontsize=9)
    rep.figure("reachable_fraction", fig, "Fraction of poses where the end effector can reach the ISO safe "
               "speed along the worst collision direction under the motors' speed limits, and the median "
               "achievable safe speed, against the global ratio.")


def distribution(rep: Report) -> pd.DataFrame:
    """The maximal reflected mass over the workspace: histogram and a map over joints 3 and 5,
    for HD 100:1 and each technology at its optimum, so that the median is seen in context."""
    from scipy.stats import binned_statistic_2d
    _need(rep, "optima", global_ratio)
    with rep.timed("distribution of the maximal reflected mass"):
        designs = [("HD 100:1 (reference)", "hd", REFERENCE_RATIO)] + \
            [(f"{LABEL[t]} at {rep.optima.loc[t].ratio_opt:.3g}:1", t, float(rep.optima.loc[t].ratio_opt)) for t in TECHS]
        data, rows = {}, []
        for label, t, r in designs:
            ev = rep.evaluator(t)
            m = np.array(ev.masses(ev.model.design(ratio=r)))
            data[label] = (t, m)
            q = np.quantile(m, [0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 0.99])
            rows.append({"design": label, "technology": t, "ratio": r, "n_poses": m.size, "min_kg": m.min(),
                         "p01_kg": q[0], "p05_kg": q[1], "p25_kg": q[2], "median_kg": q[3], "p75_kg": q[4],
                         "p95_kg": q[5], "p99_kg": q[6], "max_kg": m.max(), "mean_kg": m.mean(),
                         "mean_over_median": m.mean() / q[3], "fraction_above_2x_median": float(np.mean(m > 2 * q[3]))})
        df = rep.table("distribution_summary", pd.DataFrame(rows))
        rep.draw(_fig_distribution, designs, data)
    return df


@_styled
def _fig_distribution(rep, designs, data):
    from scipy.stats import binned_statistic_2d
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.8))
    allm = np.concatenate([m for _, m in data.values()])
    bins = np.geomspace(np.quantile(allm, 0.0005), np.quantile(allm, 0.999), 120)
    for (label, (t, m)), c in zip(data.items(), ["#999999"] + [COLOR[t] for t in TECHS]):
        ax.hist(m, bins=bins, histtype="step", color=c, lw=1.1, label=f"{label}: median {np.median(m):.2f} kg")
        ax.axvline(np.median(m), color=c, ls="--", lw=0.8)
    ax.set_xscale("log")
    _plain_log_axis(ax.xaxis, [2, 3, 5, 10, 20, 50, 100, 200])
    ax.set_xlabel("maximal reflected mass $m_{max}$ (kg), log scale")
    ax.set_ylabel("poses per bin")
    ax.legend(fontsize=6.5)
    ax.set_title(f"Distribution of $m_{{max}}$ over the {rep.sample().n:,} poses (dashed: medians = $M_{{gm}}$)")
    rep.figure("distribution_histogram", fig, "Histogram of the maximal reflected mass over the workspace "
               "sample (log-spaced bins, 0.05-99.9 % quantiles), medians dashed.")
    # map over q3 x q5
    q = rep.sample().q
    best = min(TECHS[1:], key=lambda t: rep.optima.loc[t].M_gm_opt_kg)
    show = [designs[0], next(d for d in designs if d[1] == best)]
    from matplotlib.colors import LogNorm
    fig, axs = plt.subplots(1, 2, figsize=(10, 4.1), sharey=True)
    stats = []
    for label, t, r in show:
        m = data[label][1]
        st, ex, ey, _ = binned_statistic_2d(np.degrees(q[:, 2]), np.degrees(q[:, 4]), m, "median", bins=48,
                                            range=[[-180, 180], [-180, 180]])
        stats.append((label, st, ex, ey, np.median(m)))
    finite = np.concatenate([s[1][np.isfinite(s[1])] for s in stats])
    norm = LogNorm(vmin=np.quantile(finite, 0.01), vmax=np.quantile(finite, 0.99))
    for ax, (label, st, ex, ey, med) in zip(axs, stats):
        pc = ax.pcolormesh(ex, ey, st.T, cmap="viridis", norm=norm)
        xc, yc = (ex[1:] + ex[:-1]) / 2, (ey[1:] + ey[:-1]) / 2
        ax.contour(xc, yc, np.nan_to_num(st.T, nan=0.0), levels=[med], colors="w", linewidths=0.8)
        ax.set_xlabel("joint 3 angle $q_3$ (deg)")
        ax.set_title(f"{label}: white = $M_{{gm}}$ = {med:.2f} kg")
        ax.set_xticks(range(-180, 181, 90))
    axs[0].set_ylabel("joint 5 angle $q_5$ (deg)")
    axs[0].set_yticks(range(-180, 181, 90))
    cb = fig.colorbar(pc, ax=axs)
    cb.set_label("median of $m_{max}$ in the cell (kg)")
    fig.suptitle("Maximal reflected mass over joints 3 and 5 (median over q2, q4 in each cell; blank: poses "
                 "removed by the |det J| filter)", fontsize=9)
    rep.figure("distribution_map", fig, f"Median maximal reflected mass per (q3, q5) cell, HD 100:1 and "
               f"{LABEL[best]} at its optimum (the lowest M_gm); the white contour is the M_gm level.")


# ---- sensitivity -----------------------------------------------------------------------------
def _model_signature(tech, readings: dict, reach=None):
    """Numbers that determine the reflected-mass model of one technology under some readings:
    the structure calibration (HD 100:1 housings), the actuator mass and output inertia laws
    at rated torques over ratios 1-400, the Lambda form and, off the arm's reach, the
    structure-mass exponent. Equal signatures give the same m_max at every pose."""
    from codesign.model import actuator_laws as act
    from codesign.records.arm import load_arm
    from codesign.model.arm_model import calibrate
    from codesign.records.readings import Readings
    R = Readings().replace(**readings)
    arm = load_arm(ARM)
    from codesign.records.catalogue import default_catalogue
    cat = default_catalogue()
    cal = calibrate(arm, R, cat)
    sig = [cal.masses, cal.coms, cal.reference_actuator_masses, R.lambda_form,
           R.structure_mass_exponent if reach is not None else None]
    tt = cat.get(tech)
    for T in sorted(set(arm.rated_torques)):
        Ti = act.indicated_torque(T, R)
        for i in np.geomspace(1.0, 400.0, 13):
            sig.append((float(act.actuator_mass(tt, float(i), Ti, R, cat.laws)),
                        float(act.output_inertia(tt, float(i), Ti, R, cat.laws))))
    return repr(sig)


SENS = GRIDS               # same folder: windows reuse grid points where they coincide


def _sensitivity_plan(rep):
    """Which (row, technology) pairs need a sweep, and their ratio windows (deterministic)."""
    g = rep.grid
    rows_def = sensitivity_rows(rep.spec, g.sensitivity_reach)
    rm = rep.tables["reach_map"]
    span = {}
    for row in rows_def:
        for t in TECHS:
            lo, hi = BOUNDS[t]
            if row.reach is None:           # around the refined default optimum
                c = float(rep.optima.loc[t].ratio_opt)
                span[row.name, t] = list(np.geomspace(max(lo, c / g.window_factor), min(hi, c * g.window_factor),
                                                      g.window_points))
            else:                           # the reach map's grid cell pair around its minimum at this reach
                d = rm[(rm.technology == t) & np.isclose(rm.reach, row.reach)].sort_values("ratio")
                if not len(d):
                    raise ValueError(f"sensitivity reach {row.reach} m is not one of the reach-map reaches")
                k = int(np.argmin(d.M_gm_kg.values))
                rr = [float(x) for x in d.ratio.values]
                base = rr[max(k - 1, 0):k + 2]              # the map's own points (reused at default readings)
                extra = list(np.geomspace(base[0], base[-1], g.window_points)[1:-1]) \
                    if g.window_points > len(base) else []
                span[row.name, t] = sorted(set(base + extra))
    base_sig = {t: _model_signature(t, {}) for t in TECHS}
    plan, windows = {}, {}
    for row in rows_def:
        for t in TECHS:
            same = (row.sample is None and row.reach is None and row.name != "default"
                    and _model_signature(t, dict(row.readings)) == base_sig[t])
            plan[row.name, t] = "unchanged" if same else "sweep"
            if not same:
                windows[row.name, t] = list(span[row.name, t])
    rowmap = {r.name: r for r in rows_def}
    spec_of = {r.name: (r.sample or rep.spec) for r in rows_def}
    return plan, windows, rowmap, spec_of


def sensitivity_points(rep):
    _, windows, rowmap, spec_of = _sensitivity_plan(rep)
    return [_pt(t, r, spec_of[n], reach=rowmap[n].reach, readings=rowmap[n].readings)
            for (n, t), rs in windows.items() for r in rs]


def sensitivity(rep: Report) -> pd.DataFrame:
    """Optimal global ratio, M_gm and R_100:1,HD at it (and the hands safe speed), per technology,
    under each reading and uncertain modelling choice (sensitivity_rows). A technology whose
    reflected-mass model and sample are unchanged by a row is not re-swept (its curve is the
    default one; R uses the row's reference). Otherwise a window of points around the default
    optimum is swept (extended while the minimum sits on a window edge inside the bounds) and
    the optimum is the parabolic refinement of the window minimum; the default row uses the
    same procedure, so rows compare like with like."""
    from codesign.model.safety import safe_speed
    from codesign.records.catalogue import default_catalogue
    from codesign.records.readings import Readings
    g = rep.grid
    rows_def = sensitivity_rows(rep.spec, g.sensitivity_reach)
    reg = default_catalogue().region(REGION)
    _need(rep, "optima", global_ratio)
    _need(rep, "reach_optima", reach_map)
    with rep.timed("sensitivity"):
        plan, windows, rowmap, spec_of = _sensitivity_plan(rep)

        def points():
            return [_pt(t, r, spec_of[n], reach=rowmap[n].reach, readings=rowmap[n].readings)
                    for (n, t), rs in windows.items() for r in rs]
        df = rep.sweep(SENS, points(), chunk=2 * g.window_points)
        for _ in range(g.max_extensions):
            grow = False
            for (n, t), rs in windows.items():
                d = _window_df(df, t, spec_of[n], rowmap[n])
                rr, M = d.ratio.values, d.M_gm_kg.values
                k = int(np.argmin(M))
                lo, hi = BOUNDS[t]
                s = (rr[-1] / rr[0]) ** (1 / max(len(rr) - 1, 1)) if len(rr) > 1 else g.window_factor
                if k == 0 and rr[0] > lo * (1 + 1e-9):
                    rs.extend(max(lo, rr[0] / s ** j) for j in (1, 2))
                    grow = True
                elif k == len(rr) - 1 and rr[-1] < hi * (1 - 1e-9):
                    rs.extend(min(hi, rr[-1] * s ** j) for j in (1, 2))
                    grow = True
            if not grow:
                break
            rep.log("sensitivity: extending windows whose minimum is on an edge")
            df = rep.sweep(SENS, points(), chunk=2 * g.window_points)
        # M_ref per row: from its points, else (no point swept) the default reference
        results = {}
        for (n, t), rs in windows.items():
            d = _window_df(df, t, spec_of[n], rowmap[n])
            r, M, where = _parabolic_min(d.ratio.values, d.M_gm_kg.values)
            results[n, t] = {"ratio_opt": r, "M_gm_opt_kg": M, "where": where, "n_points": len(d),
                             "M_ref": float(d.M_gm_reference_kg.iloc[0]), "n_poses": int(d.n_poses.iloc[0])}
        out = []
        for row in rows_def:
            refs = [results[row.name, t]["M_ref"] for t in TECHS if (row.name, t) in results]
            M_ref = refs[0] if refs else results["default", "hd"]["M_ref"]
            R = Readings().replace(**dict(row.readings))
            for t in TECHS:
                if plan[row.name, t] == "sweep":
                    res = results[row.name, t]
                    method = f"window sweep ({res['n_points']} points) + parabola"
                    if res["where"] != "interior":
                        bd = _at_bound(t, res["ratio_opt"])
                        method += (f"; optimum on the {bd} bound" if bd else
                                   f"; minimum still at the {res['where']} of the window (extension limit)")
                else:
                    res = dict(results["default", t])
                    method = "model and sample unchanged: default curve, reference of this row"
                lo, hi = BOUNDS[t]
                out.append({"row": row.name, "assumption": row.assumption, "technology": t,
                            "ratio_opt": res["ratio_opt"], "M_gm_opt_kg": res["M_gm_opt_kg"],
                            "R_100_HD_opt": 1 - res["M_gm_opt_kg"] / M_ref, "M_gm_reference_kg": M_ref,
                            "safe_speed_hands_m_s": float(safe_speed(res["M_gm_opt_kg"], reg, R)),
                            "at_bound": _at_bound(t, res["ratio_opt"]), "n_poses": res["n_poses"],
                            "baseline": "" if row.name == "default" else row.baseline, "method": method})
        sdf = pd.DataFrame(out)
        base = sdf.set_index(["row", "technology"])
        for c, how in (("ratio_opt", "rel"), ("M_gm_opt_kg", "rel"), ("R_100_HD_opt", "pp"),
                       ("safe_speed_hands_m_s", "rel")):
            vals = []
            for _, r in sdf.iterrows():
                b = base.loc[(r.baseline or "default", r.technology), c]
                vals.append(100 * (r[c] / b - 1) if how == "rel" else 100 * (r[c] - b))
            sdf[f"delta_{c}_{'pct' if how == 'rel' else 'pp'}"] = vals
        rep.table("sensitivity", sdf)
        rep.table("sensitivity_summary", _sensitivity_summary(sdf, rows_def))
        rep.draw(_fig_sensitivity, sdf, rows_def)
    return sdf


def _window_df(df, t, spec, row):
    d = df[(df.technology == t) & (df.n_raw == spec.n_raw) & (df.seed == spec.seed)
           & np.isclose(df.det_threshold, spec.det_threshold) & (df.joint_ranges == repr(spec.ranges))
           & (df.readings == (";".join(f"{k}={v}" for k, v in row.readings) or "default"))]
    d = d[d.reach.isna()] if row.reach is None else d[np.isclose(d.reach, row.reach)]
    return d.sort_values("ratio").drop_duplicates("ratio")


def _sensitivity_summary(sdf, rows_def):
    """Per row, which headline conclusions move (thresholds stated in the column names)."""
    out = []
    for row in rows_def:
        if row.name == "default":
            continue
        d = sdf[sdf.row == row.name].set_index("technology")
        b = sdf[sdf.row == row.baseline].set_index("technology")
        rank = lambda x: " < ".join(LABEL[t] for t in x.M_gm_opt_kg.sort_values().index)   # noqa: E731
        moved = []
        if rank(d) != rank(b):
            moved.append("ranking")
        big_r = [LABEL[t] for t in TECHS if abs(d.delta_ratio_opt_pct[t]) > 20]
        big_R = [LABEL[t] for t in TECHS if abs(d.delta_R_100_HD_opt_pp[t]) > 5]
        sign = [LABEL[t] for t in TECHS[1:] if (d.R_100_HD_opt[t] > 0) != (b.R_100_HD_opt[t] > 0)]
        bnd = [LABEL[t] for t in TECHS if d.at_bound[t] != b.at_bound[t]]
        if big_r:
            moved.append("optimal ratio >20 %: " + ",".join(big_r))
        if big_R:
            moved.append("R >5 pp: " + ",".join(big_R))
        if sign:
            moved.append("sign of R: " + ",".join(sign))
        if bnd:
            moved.append("bound status: " + ",".join(bnd))
        out.append({"row": row.name, "assumption": row.assumption, "compared_with": row.baseline,
                    "ranking_by_M_gm": rank(d), "baseline_ranking": rank(b),
                    "max_abs_delta_ratio_opt_pct": float(d.delta_ratio_opt_pct.abs().max()),
                    "max_abs_delta_M_gm_opt_pct": float(d.delta_M_gm_opt_kg_pct.abs().max()),
                    "max_abs_delta_R_pp": float(d.delta_R_100_HD_opt_pp.abs().max()),
                    "max_abs_delta_safe_speed_pct": float(d.delta_safe_speed_hands_m_s_pct.abs().max()),
                    "moves": "; ".join(moved) if moved else "nothing"})
    return pd.DataFrame(out)


@_styled
def _fig_sensitivity(rep, sdf, rows_def):
    plt = _plt()
    names = [r.name for r in rows_def]
    fig, axs = plt.subplots(1, 3, figsize=(12, 4.4), sharey=True)
    y = np.arange(len(names))
    off = {t: (k - 1.5) * 0.18 for k, t in enumerate(TECHS)}
    for t in TECHS:
        d = sdf[sdf.technology == t].set_index("row").loc[names]
        axs[0].plot(d.ratio_opt, y + off[t], "o", color=COLOR[t], ms=4, label=LABEL[t])
        axs[1].plot(d.M_gm_opt_kg, y + off[t], "o", color=COLOR[t], ms=4)
        axs[2].plot(100 * d.R_100_HD_opt, y + off[t], "o", color=COLOR[t], ms=4)
    _log_ratio_axis(axs[0])
    axs[0].set_xlabel("optimal global ratio (-)")
    axs[1].set_xscale("log")
    _plain_log_axis(axs[1].xaxis, [2, 5, 10, 20, 50, 100, 1000])
    axs[1].set_xlabel("$M_{gm}$ at the optimum (kg), log scale")
    axs[2].set_xlabel("$R_{100:1,HD}$ at the optimum (%)")
    axs[0].set_yticks(y)
    axs[0].set_yticklabels(names)
    axs[0].invert_yaxis()
    axs[0].legend(loc="center")
    for ax in axs:
        ax.axhspan(-0.5, 0.5, color="0.85", zorder=0)
    fig.suptitle("Sensitivity of the headline results (grey band: default)", fontsize=9)
    rep.figure("sensitivity", fig, "Optimal global ratio, M_gm and R_100:1,HD at it, per technology, under each "
               "reading and modelling choice of the sensitivity table.")


# ---- comparison with the paper ---------------------------------------------------------------
def paper_comparison(rep: Report) -> pd.DataFrame:
    """Each qualitative statement of the paper's abstract (and the bounds of section 2.7),
    checked against the numbers of this run: 'agrees' or 'differs', with the evidence."""
    _need(rep, "optima", global_ratio)
    _need(rep, "wrist_optima", wrist_at_elbow)
    _need(rep, "reach_optima", reach_map)
    with rep.timed("comparison with the paper"):
        g = rep.tables["global_ratio_sweep"]
        opt = rep.optima
        rows = []
        # (i) balance: structure-only falls with the ratio, actuator-only rises
        ev, ok = [], True
        for t in TECHS:
            d = g[(g.technology == t) & g.in_bounds].sort_values("ratio")
            s_dec = float(np.mean(np.diff(d.M_gm_structure_kg.values) < 0))
            a_inc = float(np.mean(np.diff(d.M_gm_actuator_kg.values) > 0))
            ok &= s_dec >= 0.9 and a_inc >= 0.9
            ev.append(f"{LABEL[t]}: structure-only {d.M_gm_structure_kg.iloc[0]:.3g} -> {d.M_gm_structure_kg.iloc[-1]:.3g} kg "
                      f"({100 * s_dec:.0f} % of steps falling), actuator-only {d.M_gm_actuator_kg.iloc[0]:.3g} -> "
                      f"{d.M_gm_actuator_kg.iloc[-1]:.3g} kg ({100 * a_inc:.0f} % rising) over "
                      f"{d.ratio.iloc[0]:g}-{d.ratio.iloc[-1]:g}:1; at the optimum {opt.loc[t].ratio_opt:.3g}:1 "
                      f"structure {opt.loc[t].M_gm_structure_opt_kg:.3g} kg, actuators {opt.loc[t].M_gm_actuator_opt_kg:.3g} kg")
        rows.append({"statement": "(i) safety is governed by the balance between the reflected mass of the structure "
                     "and of the actuators' rotational inertia (structure-only falls with the ratio, actuator-only rises)",
                     "verdict": "agrees" if ok else "differs",
                     "criterion": "each technology: >= 90 % of grid steps with falling structure-only and rising actuator-only M_gm",
                     "evidence": "; ".join(ev)})
        # (ii) MR: high ratios with lower reflected mass than HD 100:1
        ev, ok = [], True
        M_ref = float(rep.reference.M_gm_kg)
        for t in TECHS[1:]:
            d = g[(g.technology == t) & g.in_bounds].sort_values("ratio")
            hi = d[d.ratio >= 100]
            pos = d[d.R_100_HD > 0]
            ok &= bool(len(hi)) and bool((hi.R_100_HD > 0).all())
            ev.append(f"{LABEL[t]}: R > 0 for ratios {pos.ratio.min():.3g}-{pos.ratio.max():.3g}:1 "
                      f"(R at >= 100:1 between {100 * hi.R_100_HD.min():.1f} and {100 * hi.R_100_HD.max():.1f} %); "
                      f"optimum {opt.loc[t].ratio_opt:.3g}:1, R {100 * opt.loc[t].R_100_HD_opt:.1f} %"
                      if len(pos) else f"{LABEL[t]}: R <= 0 everywhere")
        rows.append({"statement": "(ii) MR actuators allow high gearing ratios while keeping a lower reflected mass "
                     "than the UR5e's HD 100:1", "verdict": "agrees" if ok else "differs",
                     "criterion": f"every MR technology has M_gm < M_gm(HD 100:1) = {M_ref:.3f} kg at every swept ratio >= 100:1",
                     "evidence": "; ".join(ev)})
        # (iii) shorter reach benefits proportionally more
        ro = rep.reach_optima
        r_lo, r_hi = min(rep.grid.reaches), max(rep.grid.reaches)
        ev, okB, okC = [], True, True
        for t in TECHS[1:]:
            a = ro[(ro.technology == t) & np.isclose(ro.reach_m, r_lo)].iloc[0]
            b = ro[(ro.technology == t) & np.isclose(ro.reach_m, r_hi)].iloc[0]
            okB &= a.benefit_vs_hd100_same_reach > b.benefit_vs_hd100_same_reach
            okC &= a.benefit_vs_hd_opt_same_reach > b.benefit_vs_hd_opt_same_reach
            ev.append(f"{LABEL[t]} at its optimal ratio ({a.ratio_opt:.3g}:1 at {r_lo:g} m, {b.ratio_opt:.3g}:1 at {r_hi:g} m): "
                      f"M_gm {a.M_gm_opt_kg:.3g} vs {b.M_gm_opt_kg:.3g} kg; reduction against HD 100:1 of the same reach "
                      f"{100 * a.benefit_vs_hd100_same_reach:.1f} % vs {100 * b.benefit_vs_hd100_same_reach:.1f} %, against HD "
                      f"at its own optimum of the same reach {100 * a.benefit_vs_hd_opt_same_reach:.1f} % vs "
                      f"{100 * b.benefit_vs_hd_opt_same_reach:.1f} %; R_100:1,HD {100 * a.R_100_HD_opt:.1f} vs "
                      f"{100 * b.R_100_HD_opt:.1f} %")
        h_lo = ro[(ro.technology == "hd") & np.isclose(ro.reach_m, r_lo)].iloc[0]
        h_hi = ro[(ro.technology == "hd") & np.isclose(ro.reach_m, r_hi)].iloc[0]
        ev.append(f"HD at its optimum: M_gm {h_lo.M_gm_opt_kg:.3g} kg at {r_lo:g} m vs {h_hi.M_gm_opt_kg:.3g} kg at {r_hi:g} m")
        rows.append({"statement": "(iii) smaller robots (shorter reach) benefit proportionally more from MR actuators",
                     "verdict": "agrees" if okB and okC else ("differs in part" if okB or okC else "differs"),
                     "criterion": f"each MR technology at its optimal ratio: its reduction of M_gm against an HD arm of the same "
                                  f"reach is larger at {r_lo:g} m than at {r_hi:g} m, both against HD 100:1 and against HD at "
                                  f"its own optimal ratio (R_100:1,HD uses the 0.85 m reference, so it favours short arms by "
                                  f"construction and is shown for information)",
                     "evidence": "; ".join(ev)})
        # (iv) wrist at the elbow: similar impact (reduces the reflected mass; MR benefits proportionally more)
        w = rep.wrist_optima
        ev, okA = [], True
        for t in TECHS:
            okA &= w.loc[t].M_gm_reduction_vs_baseline > 0
            ev.append(f"{LABEL[t]}: M_gm at the optimum {w.loc[t].baseline_M_gm_opt_kg:.3g} -> {w.loc[t].M_gm_opt_kg:.3g} kg "
                      f"(-{100 * w.loc[t].M_gm_reduction_vs_baseline:.1f} %; ratio {w.loc[t].baseline_ratio_opt:.3g} -> "
                      f"{w.loc[t].ratio_opt:.3g}:1), structure-only {opt.loc[t].M_gm_structure_opt_kg:.3g} -> "
                      f"{w.loc[t].M_gm_structure_opt_kg:.3g} kg")
        okB = all(w.loc[t].benefit_vs_hd100_same_arm > w.loc[t].baseline_benefit_vs_hd100 for t in TECHS[1:])
        okC = all(w.loc[t].benefit_vs_hd_opt_same_arm > w.loc[t].baseline_benefit_vs_hd_opt for t in TECHS[1:])
        ev.append("MR reduction against HD 100:1 of the same arm, baseline -> wrist at elbow: " + ", ".join(
            f"{LABEL[t]} {100 * w.loc[t].baseline_benefit_vs_hd100:.1f} -> {100 * w.loc[t].benefit_vs_hd100_same_arm:.1f} %"
            for t in TECHS[1:]))
        ev.append("against HD at its own optimum of the same arm: " + ", ".join(
            f"{LABEL[t]} {100 * w.loc[t].baseline_benefit_vs_hd_opt:.1f} -> {100 * w.loc[t].benefit_vs_hd_opt_same_arm:.1f} %"
            for t in TECHS[1:]))
        rows.append({"statement": "(iv) delocalising the wrist actuators to the elbow has a similar impact (it lowers "
                     "the structural reflected mass, so MR actuators benefit proportionally more)",
                     "verdict": "agrees" if okA and okB and okC else ("differs in part" if okA and (okB or okC) else "differs"),
                     "criterion": "(A) M_gm at the optimum lower with the wrist at the elbow for every technology [" +
                                  ("holds" if okA else "fails") + "]; (B) every MR technology's reduction against HD 100:1 "
                                  "of the same arm larger with the wrist at the elbow [" + ("holds" if okB else "fails") +
                                  "]; (C) the same against HD at its own optimum [" + ("holds" if okC else "fails") + "]",
                     "evidence": "; ".join(ev)})
        # (v) bounds
        ev, ok = [], True
        for t in TECHS:
            o = opt.loc[t]
            ok &= (not o.at_bound) and not o.beyond_bounds_improves
            ev.append(f"{LABEL[t]}: optimum {o.ratio_opt:.4g}:1 in [{o.lower_bound:g}, {o.upper_bound:g}]"
                      f"{' (on the ' + o.at_bound + ' bound)' if o.at_bound else ' (interior)'}; best outside the "
                      f"bounds {o.best_beyond_bounds_M_gm_kg:.4g} kg at {o.best_beyond_bounds_ratio:.3g}:1 vs "
                      f"{o.M_gm_opt_kg:.4g} kg{' (better)' if o.beyond_bounds_improves else ' (not better)'}")
        ev.append("wrist at elbow optima: " + ", ".join(
            f"{LABEL[t]} {w.loc[t].ratio_opt:.4g}:1{' (' + w.loc[t].at_bound + ' bound)' if w.loc[t].at_bound else ''}"
            for t in TECHS))
        t3 = rep.tables.get("table3_per_joint_ratios")
        if t3 is not None and "joints_at_bound" in t3:
            ev.append("per-joint optima on a bound (joint, L/U): " + ", ".join(
                f"{LABEL[r.technology]} {r.joints_at_bound or 'none'}" for r in t3.itertuples()))
        rows.append({"statement": "(v) the bounds [5, 200] (MR) and [50, 160] (HD) are practical limits; values "
                     "beyond them gave no improvement", "verdict": "agrees" if ok else "differs",
                     "criterion": "every global optimum interior (> 0.5 % from a bound) and no swept ratio outside the "
                                  "bounds with a lower M_gm",
                     "evidence": "; ".join(ev)})
        df = rep.table("paper_comparison", pd.DataFrame(rows))
    return df


# ---- the page --------------------------------------------------------------------------------
def _fmt(v, f):
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return ""
    if callable(f):
        return f(v)
    if f is None:
        return str(v)
    return format(v, f)


def md_table(df, cols=None, formats=None, headers=None):
    """A markdown table of df (cols: columns; formats: column -> format spec or callable)."""
    cols = cols or list(df.columns)
    formats = formats or {}
    headers = headers or {}
    lines = ["| " + " | ".join(headers.get(c, c).replace("|", "\\|") for c in cols) + " |",
             "|" + "|".join("---" for _ in cols) + "|"]
    for _, r in df.iterrows():
        lines.append("| " + " | ".join(_fmt(r[c], formats.get(c, LABEL.get if c == "technology" else None))
                                       .replace("|", "\\|") for c in cols) + " |")
    return "\n".join(lines)


PCT = lambda v: f"{100 * v:.2f}"            # noqa: E731
PCT1 = lambda v: f"{100 * v:.1f}"           # noqa: E731


def _versions():
    from codesign.infra.provenance import versions
    return versions()


def write_page(rep: Report, command: str, docs_page=None) -> str:
    """The markdown results page (OUT/results.md and, if docs_page, that file with its PNGs in
    docs_page's folder/figures)."""
    T = rep.tables
    s = rep.sample()
    opt = T["global_ratio_optima"]
    L = []
    a = L.append
    a("# Results (generated)")
    a("")
    a(f"This page is written by `codesign report` (codesign/report.py); do not edit it by hand. "
      f"Generated {_dt.datetime.now().strftime('%Y-%m-%d %H:%M')} by")
    a("")
    a("```")
    a(command)
    a("```")
    a("")
    v = _versions()
    a(f"**Sample.** Latin hypercube n_raw = {s.n_raw:,}, seed {s.spec.seed}, |det J| >= {s.spec.det_threshold} m^3: "
      f"**{s.n:,} poses** kept ({100 * s.filtered_fraction:.2f} % filtered); joint ranges (deg) "
      + ", ".join(f"q{j + 2} [{np.degrees(lo):.0f}, {np.degrees(hi):.0f}]" for j, (lo, hi) in enumerate(s.spec.ranges))
      + f". Default readings of docs/model.md; safe speeds for `{REGION}` unless a table says otherwise; "
      f"reference M_gm(HD 100:1, 0.85 m) = {rep.reference.M_gm_kg:.4f} kg.")
    a("")
    a("**Versions.** " + ", ".join(f"{k} {x}" for k, x in v.items()) + f"; {platform.machine()}, "
      f"{os.cpu_count()} CPUs.")
    a("")
    g = rep.grid
    a(f"**Grids** (`ReportGrid`): global ratio {g.n_global} log-spaced points per technology over its bounds plus "
      f"{len(g.beyond_factors)} outside; wrist at elbow {g.n_wrist}; reach map {len(g.reaches)} reaches x "
      f"{g.n_reach_ratios} ratios (HD also 100:1); sensitivity windows of {g.window_points} points over "
      f"[r/{g.window_factor:g}, r x {g.window_factor:g}] around the default optimum r; per-joint solves with "
      f"{g.multistart} IPOPT starts. Every grid ran through `codesign.sweep.run_sweep` (checkpoints in "
      f"`OUT/sweeps/`). Tables: `OUT/tables/*.csv`; figures: `OUT/figures/*.png|pdf`.")
    a("")
    a("Contents: [1 Global ratio](#1-global-gearing-ratio-figures-8-and-9) · [2 Reach](#2-reach-figure-10) · "
      "[3 Wrist at the elbow](#3-wrist-actuators-at-the-elbow-figure-11) · [4 Per-joint ratios]"
      "(#4-per-joint-ratios-tables-3-and-4) · [5 Safe speed per body region](#5-safe-speed-per-body-region) · "
      "[6 Reachable safe speed](#6-reachable-safe-speed) · [7 Distribution](#7-distribution-of-the-maximal-reflected-mass) · "
      "[8 Sensitivity](#8-sensitivity) · [9 Comparison with the paper](#9-comparison-with-the-papers-qualitative-statements) · "
      "[10 Timing](#10-timing)")
    a("")

    def fig(name):
        a(f"![{name}](figures/{name}.png)")
        a("")
        a(f"*{name}: {rep.figures[name]}*")
        a("")

    a("## 1 Global gearing ratio (Figures 8 and 9)")
    a("")
    a("One ratio on all six joints of the UR5e; the optimum is the sweep's grid minimum refined by bounded Brent "
      "on the exact median (`refine_source`: which one won). Table `global_ratio_optima`:")
    a("")
    a(md_table(opt, ["technology", "ratio_opt", "M_gm_opt_kg", "M_gm_structure_opt_kg", "M_gm_actuator_opt_kg",
                     "R_100_HD_opt", "safe_speed_opt_m_s", "reachable_fraction_opt", "at_bound", "refine_source",
                     "ratio_grid_min", "M_gm_grid_min_kg", "ratio_within_0.5pct_lo", "ratio_within_0.5pct_hi"],
              {"ratio_opt": ".4g", "M_gm_opt_kg": ".4f", "M_gm_structure_opt_kg": ".4f", "M_gm_actuator_opt_kg": ".4g",
               "R_100_HD_opt": PCT, "safe_speed_opt_m_s": ".4f", "reachable_fraction_opt": PCT1,
               "ratio_grid_min": ".4g", "M_gm_grid_min_kg": ".4f", "ratio_within_0.5pct_lo": ".3g",
               "ratio_within_0.5pct_hi": ".3g"},
              {"ratio_opt": "optimal ratio", "M_gm_opt_kg": "M_gm (kg)", "M_gm_structure_opt_kg": "structure only (kg)",
               "M_gm_actuator_opt_kg": "actuators only (kg)", "R_100_HD_opt": "R_100:1,HD (%)",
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

    a("## 2 Reach (Figure 10)")
    a("")
    ro = T["reach_optima"]
    a("Optimal global ratio at each reach (grid minimum + parabola in log ratio) and R_100:1,HD there (reference: "
      "HD 100:1 at 0.85 m, so R includes the effect of the reach itself); the last columns give the reduction against "
      "HD 100:1, and against HD at its own optimal ratio, at the *same* reach. Table `reach_optima`:")
    a("")
    wide = ro.pivot(index="reach_m", columns="technology", values="ratio_opt")[list(TECHS)]
    wideR = ro.pivot(index="reach_m", columns="technology", values="R_100_HD_opt")[list(TECHS)]
    wideB = ro.pivot(index="reach_m", columns="technology", values="benefit_vs_hd100_same_reach")[list(TECHS[1:])]
    wideC = ro.pivot(index="reach_m", columns="technology", values="benefit_vs_hd_opt_same_reach")[list(TECHS[1:])]
    tab = pd.DataFrame({"reach (m)": wide.index})
    for t in TECHS:
        tab[f"{LABEL[t]} ratio"] = wide[t].values
    for t in TECHS:
        tab[f"{LABEL[t]} R (%)"] = wideR[t].values
    for t in TECHS[1:]:
        tab[f"{LABEL[t]} vs HD 100:1 same reach (%)"] = wideB[t].values
    for t in TECHS[1:]:
        tab[f"{LABEL[t]} vs HD opt. same reach (%)"] = wideC[t].values
    fm = {c: (".3g" if "ratio" in c else PCT1) for c in tab.columns if c != "reach (m)"}
    fm["reach (m)"] = ".2f"
    a(md_table(tab, formats=fm))
    a("")
    fig("fig10_reach_map")

    a("## 3 Wrist actuators at the elbow (Figure 11)")
    a("")
    w = T["wrist_optima"]
    a("Wrist actuators at the elbow (`wrist_position` = 1, docs/model.md section 2), optimum by grid + Brent as in "
      "section 1; `baseline` is the UR5e of section 1. The `vs HD` columns are 1 - M_gm/M_gm(HD) on the same arm "
      "(HD at 100:1, or HD at its own optimum). Table `wrist_optima`:")
    a("")
    a(md_table(w, ["technology", "ratio_opt", "M_gm_opt_kg", "M_gm_structure_opt_kg", "M_gm_actuator_opt_kg",
                   "R_100_HD_opt", "baseline_ratio_opt", "baseline_M_gm_opt_kg", "M_gm_reduction_vs_baseline",
                   "benefit_vs_hd100_same_arm", "baseline_benefit_vs_hd100", "benefit_vs_hd_opt_same_arm",
                   "baseline_benefit_vs_hd_opt", "at_bound"],
              {"ratio_opt": ".4g", "M_gm_opt_kg": ".4f", "M_gm_structure_opt_kg": ".4f", "M_gm_actuator_opt_kg": ".4g",
               "R_100_HD_opt": PCT, "baseline_ratio_opt": ".4g", "baseline_M_gm_opt_kg": ".4f",
               "M_gm_reduction_vs_baseline": PCT, "benefit_vs_hd100_same_arm": PCT, "baseline_benefit_vs_hd100": PCT,
               "benefit_vs_hd_opt_same_arm": PCT, "baseline_benefit_vs_hd_opt": PCT},
              {"ratio_opt": "optimal ratio", "M_gm_opt_kg": "M_gm (kg)", "M_gm_structure_opt_kg": "structure only (kg)",
               "M_gm_actuator_opt_kg": "actuators only (kg)", "R_100_HD_opt": "R_100:1,HD (%)",
               "baseline_ratio_opt": "baseline ratio", "baseline_M_gm_opt_kg": "baseline M_gm (kg)",
               "M_gm_reduction_vs_baseline": "M_gm reduction (%)",
               "benefit_vs_hd100_same_arm": "vs HD 100:1, wrist at elbow (%)",
               "baseline_benefit_vs_hd100": "vs HD 100:1, baseline (%)",
               "benefit_vs_hd_opt_same_arm": "vs HD opt., wrist at elbow (%)",
               "baseline_benefit_vs_hd_opt": "vs HD opt., baseline (%)"}))
    a("")
    fig("fig11_wrist_at_elbow")

    a("## 4 Per-joint ratios (Tables 3 and 4)")
    a("")
    a(f"`problems/ur5e_per_joint_{{tech}}.toml` solved with `codesign.solve.solve` (objective M_gm_smooth, "
      f"{g.multistart} starts) on this sample; M_gm and R are the exact median at the solution. `joints_at_bound`: "
      f"joints whose ratio is on the lower (L) or upper (U) bound. Table 3 (`table3_per_joint_ratios`):")
    a("")
    t3 = T["table3_per_joint_ratios"]
    a(md_table(t3, [c for c in ["technology", "ratio_j1", "ratio_j2", "ratio_j3", "ratio_j4", "ratio_j5", "ratio_j6",
                                "M_gm_kg", "R_100_HD", "joints_at_bound", "status", "converged_starts"] if c in t3],
              {**{f"ratio_j{j}": ".4g" for j in range(1, 7)}, "M_gm_kg": ".4f", "R_100_HD": PCT},
              {"R_100_HD": "R_100:1,HD (%)", "M_gm_kg": "M_gm (kg)"}))
    a("")
    a("Table 4 (`table4_R_one_vs_six`): R_100:1,HD with the optimal global ratio against the six per-joint ratios.")
    a("")
    a(md_table(T["table4_R_one_vs_six"], formats={"ratio_global_opt": ".4g", "M_gm_global_kg": ".4f", "R_global": PCT,
                                                   "M_gm_six_ratios_kg": ".4f", "R_six_ratios": PCT, "gain_pp": ".2f"},
               headers={"R_global": "R one ratio (%)", "R_six_ratios": "R six ratios (%)", "gain_pp": "gain (pp)"}))
    a("")

    a("## 5 Safe speed per body region")
    a("")
    a("ISO/TS 15066 safe speed v = F_lim / sqrt(k m_eff) at M_gm, transient contact, for the UR5e and each "
      "technology at its optimal global ratio; m_eff is the ISO reduced mass (default) or the paper's Eq 1 term "
      "(docs/model.md reading (e)). Skull/forehead and face have no transient limit in the standard: quasi-static used. "
      "Table `safe_speed_regions` (m/s):")
    a("")
    ss = T["safe_speed_regions"]
    wide = pd.DataFrame({"region": list(dict.fromkeys(ss.region))})
    for dname in dict.fromkeys(ss.design):
        d = ss[ss.design == dname].set_index("region")
        short = dname.replace(" (reference)", "").replace(" at optimum", " opt")
        wide[f"{short} ISO"] = d.loc[wide.region, "safe_speed_iso_reduced_mass_m_s"].values
        wide[f"{short} Eq1"] = d.loc[wide.region, "safe_speed_paper_eq1_m_s"].values
    a(md_table(wide, formats={c: ".3f" for c in wide.columns if c != "region"}))
    a("")
    fig("safe_speed_regions")

    a("## 6 Reachable safe speed")
    a("")
    rf = T["reachable_fraction"]
    a("Fraction of poses where the hands-and-fingers ISO safe speed can be reached along the worst collision "
      "direction under the motor speed limits (docs/solving.md), at a few ratios of the global sweep "
      "(full curve: `reachable_fraction.csv`) and at each optimum:")
    a("")
    sel = []
    for t in TECHS:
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
                                   for r in opt.itertuples()) + ".")
    a("")
    fig("reachable_fraction")

    a("## 7 Distribution of the maximal reflected mass")
    a("")
    a("M_gm is the median of the per-pose maximal reflected mass; the table shows where it sits in the distribution "
      "(`distribution_summary`, kg):")
    a("")
    a(md_table(T["distribution_summary"], ["design", "n_poses", "min_kg", "p05_kg", "p25_kg", "median_kg", "p75_kg",
                                           "p95_kg", "p99_kg", "max_kg", "mean_kg", "fraction_above_2x_median"],
               {**{c: ".3f" for c in ["min_kg", "p05_kg", "p25_kg", "median_kg", "p75_kg", "p95_kg", "p99_kg", "mean_kg"]},
                "max_kg": ".4g", "fraction_above_2x_median": PCT1},
               {"fraction_above_2x_median": "> 2 x median (%)"}))
    a("")
    fig("distribution_histogram")
    fig("distribution_map")

    a("## 8 Sensitivity")
    a("")
    a("Headline results per technology under each reading (docs/model.md section 2) and uncertain modelling choice. "
      "Deltas are against the `default` row (the reach exponent-3 row against the exponent-1 row at the same reach). "
      "`method` says how each value was obtained. The safe speed is hands and fingers at M_gm, with the row's "
      "collision model and contact type. Not varied: reading (d) `lambda_form` (its as-printed form J A^-1 A J^T = "
      "J J^T contains no inertia, so the metric is no longer a mass), and `speed_cap`/`motion`, which change only "
      "the reachable speed of section 6, not M_gm, R or the safe speed. Table `sensitivity`:")
    a("")
    sd = T["sensitivity"]
    a(md_table(sd, ["row", "technology", "ratio_opt", "M_gm_opt_kg", "R_100_HD_opt", "safe_speed_hands_m_s",
                    "delta_ratio_opt_pct", "delta_M_gm_opt_kg_pct", "delta_R_100_HD_opt_pp",
                    "delta_safe_speed_hands_m_s_pct", "at_bound", "n_poses", "method"],
               {"ratio_opt": ".4g", "M_gm_opt_kg": ".4f", "R_100_HD_opt": PCT, "safe_speed_hands_m_s": ".4f",
                "delta_ratio_opt_pct": "+.1f", "delta_M_gm_opt_kg_pct": "+.2f", "delta_R_100_HD_opt_pp": "+.2f",
                "delta_safe_speed_hands_m_s_pct": "+.2f", "technology": lambda t: LABEL[t]},
               {"ratio_opt": "optimal ratio", "M_gm_opt_kg": "M_gm (kg)", "R_100_HD_opt": "R (%)",
                "safe_speed_hands_m_s": "safe speed (m/s)", "delta_ratio_opt_pct": "Δratio (%)",
                "delta_M_gm_opt_kg_pct": "ΔM_gm (%)", "delta_R_100_HD_opt_pp": "ΔR (pp)",
                "delta_safe_speed_hands_m_s_pct": "Δspeed (%)"}))
    a("")
    a("Which assumptions move the conclusions (`sensitivity_summary`): `moves` lists a change of the ranking of "
      "the technologies by M_gm at their optima, an optimal ratio moving by more than 20 %, an R moving by more "
      "than 5 percentage points, an MR technology's R changing sign, or an optimum reaching or leaving a bound.")
    a("")
    a(md_table(T["sensitivity_summary"], ["row", "assumption", "ranking_by_M_gm", "max_abs_delta_ratio_opt_pct",
                                          "max_abs_delta_M_gm_opt_pct", "max_abs_delta_R_pp",
                                          "max_abs_delta_safe_speed_pct", "moves"],
               {"max_abs_delta_ratio_opt_pct": ".1f", "max_abs_delta_M_gm_opt_pct": ".2f", "max_abs_delta_R_pp": ".2f",
                "max_abs_delta_safe_speed_pct": ".2f"},
               {"ranking_by_M_gm": "M_gm at the optima, ascending", "max_abs_delta_ratio_opt_pct": "max |Δratio| (%)",
                "max_abs_delta_M_gm_opt_pct": "max |ΔM_gm| (%)", "max_abs_delta_R_pp": "max |ΔR| (pp)",
                "max_abs_delta_safe_speed_pct": "max |Δspeed| (%)"}))
    a("")
    fig("sensitivity")

    a("## 9 Comparison with the paper's qualitative statements")
    a("")
    a("The paper's Results section is not in the reference text; the statements are those of its abstract and "
      "section 2.7, checked against the numbers above with the stated criterion. `differs` means the numbers of "
      "this model do not support the statement as worded.")
    a("")
    pc = T["paper_comparison"]
    a("Summary: " + "; ".join(f"{r.statement.split(')')[0]}) **{r.verdict}**" for r in pc.itertuples()) + ".")
    a("")
    for r in pc.itertuples():
        a(f"- **{r.statement}** — **{r.verdict}**. Criterion: {r.criterion}. Numbers: {r.evidence}.")
    a("")

    a("## 10 Timing")
    a("")
    tm = T["timing"]
    a(f"Wall time of this run, per step (sweep points computed in this run / resumed from checkpoints). The two "
      f"background sweeps run in worker processes while this process does the steps listed after them, so their "
      f"times overlap those rows; the total is the wall time. {rep.compiled} compiled libraries were built during "
      f"the run (0 = warm compile cache).")
    a("")
    a(md_table(tm, formats={"time_s": ".1f"}, headers={"time_s": "wall time (s)"}))
    a("")
    text = "\n".join(L) + "\n"
    _write(rep.out / "results.md", text)
    if docs_page is not None:
        dp = Path(docs_page)
        dp.parent.mkdir(parents=True, exist_ok=True)
        (dp.parent / "figures").mkdir(exist_ok=True)
        for name in rep.figures:
            shutil.copyfile(rep.out / "figures" / f"{name}.png", dp.parent / "figures" / f"{name}.png")
        _write(dp, text)
    return text


def _write(path: Path, text: str):
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _cache_entries():
    from codesign.codegen.build import cache_root
    root = cache_root()
    return {p.name for p in root.iterdir()} if root.exists() else set()


# ---- entry point -----------------------------------------------------------------------------
def build_report(out_dir, sample: SampleSpec = SampleSpec(), docs_page=None, scheduler=None, workers=None,
                 progress=True, grid: ReportGrid = ReportGrid(), command=None) -> dict:
    """Run every analysis, write figures, tables and the results page; return the tables.

    out_dir: output folder (figures/, tables/, sweeps/, solves/, results.md); sample: the pose
    sample of every analysis; docs_page: also write the page there (PNGs to its figures/ folder);
    scheduler/workers: as codesign.sweep.run_sweep; grid: grid sizes; command: the command line
    recorded on the page.

    Order: the grids of the global-ratio, wrist and reach analyses run as one background sweep
    while this process builds its evaluators and solves the per-joint problems; the
    sensitivity windows (which need the optima) run as a second background sweep while this
    process draws the figures and does the analytic analyses.
    """
    t0 = time.perf_counter()
    before = _cache_entries()
    rep = Report(out_dir, sample, grid, scheduler, workers, progress)
    rep.defer_figures = True
    with _one_thread_per_worker(scheduler is None):
        with rep.timed("setup: pose sample"):
            s = rep.sample()
            rep.log(f"sample: {s.n:,} poses of {s.n_raw:,} ({100 * s.filtered_fraction:.2f} % filtered)")
        # one task per model configuration: each worker builds a configuration once
        bg = rep.sweep_background(GRIDS, global_points(rep) + wrist_points(rep) + reach_points(rep), chunk=10 ** 6,
                                  label="global ratio, wrist and reach grids")
        with _serial_openmp_in_this_thread():       # the workers have both cores
            with rep.timed("setup: evaluators of this process (8 configurations)"):
                for t in TECHS:
                    rep.evaluator(t)
                    rep.evaluator(t, wrist=True)
            with rep.timed("per-joint IPOPT solves (Table 3)"):
                per_joint_solves(rep)
            bg.result()
        global_ratio(rep)
        wrist_at_elbow(rep)
        reach_map(rep)
        bg = rep.sweep_background(SENS, sensitivity_points(rep), chunk=2 * grid.window_points,
                                  label="sensitivity windows")
        with _serial_openmp_in_this_thread():
            per_joint(rep)
            safe_speeds(rep)
            reachable(rep)
            distribution(rep)
            with rep.timed("figures (PNG + PDF)"):
                rep.draw_deferred()
            bg.result()
        rep.defer_figures = False
        sensitivity(rep)
        paper_comparison(rep)
    rep.compiled = len(_cache_entries() - before)
    total = time.perf_counter() - t0
    tm = pd.DataFrame(rep.timings + [
        {"analysis": "total (wall, before writing the page)", "time_s": total,
         "points_computed": len(rep._computed_keys),
         "points_resumed": len(rep._found_keys - rep._computed_keys)}])
    rep.table("timing", tm)
    if command is None:
        command = (f"python -c \"from codesign.report import build_report; from codesign.sampling import SampleSpec; "
                   f"build_report({str(out_dir)!r}, SampleSpec(n_raw={sample.n_raw}, seed={sample.seed})"
                   f"{', docs_page=' + repr(str(docs_page)) if docs_page else ''})\"")
    t_page = time.perf_counter()
    write_page(rep, command, docs_page)
    t_page = time.perf_counter() - t_page
    if progress:
        print("\ntiming breakdown (wall s; background sweeps overlap the rows after them):")
        for r in tm.itertuples():
            print(f"  {r.analysis:<72s} {r.time_s:7.1f}   sweep points computed {r.points_computed:4d}, "
                  f"resumed {r.points_resumed:4d}")
        print(f"  {'page (markdown, figure copies)':<72s} {t_page:7.1f}")
        print(f"  compiled libraries built during the run: {rep.compiled}")
        print(f"wrote {rep.out}/results.md" + (f" and {docs_page}" if docs_page else ""))
    return rep.tables
