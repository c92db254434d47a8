"""The staged multistart: every start on a sub-sample, the best refined on the full sample.

Each IPOPT iteration of a workspace metric costs one compiled pass over the poses, so a
start on 2,000 poses is some 50 times cheaper than on the default ~115,000. The sub-sample
optimum is within the sub-sample's sampling error of the full-sample optimum; the refine
step (IPOPT warm-started from the sub-sample optimum and its multipliers) removes that
error, so the result is the optimum of the full-sample problem, as without staging
(benchmarks/bench_joint_solve.py compares the two). The sub-sample is the first poses of
the full sample: the Latin hypercube's rows are in random order, so they are a random
subset, and the compiled evaluator is reused (`for_sample`).

The sub-sample follows the sample (`presolve_plan`): a share of its poses with the
problem's `presolve_poses` as the floor, at most a quarter of the sample; only a sample of fewer
than 4 x MIN_POSES poses is solved whole. A small sample gains too (7 to 10x, against 15 to 20x at
the default sample): the sub-sample starts stop at a loose tolerance after 30 to 60 iterations, where a start on
the whole sample at the refine's tolerance takes 100 to 250 (codesign_gen2_speed at 4,993
poses: 13.9 s whole, 1.9 s staged, docs/solving.md). No start runs on fewer than 1,000 poses:
on sub-samples of 525 poses (samples of 2,100) the refines of three of the test suite's problems
landed on other local optima than the whole sample's multistart. The sub-sample's smoothing band
widens as it shrinks, as a kernel quantile estimator's bandwidth does (n^(-1/3)), so the
sub-sample's smooth median is as smooth as the full sample's and its starts end by
IPOPT's convergence test instead of the iteration cap. A start whose objective, feasible
and past DROP_AFTER iterations, trails the best finished start by more than DROP_MARGIN is
stopped there (`dropped`): it cannot be the one refined. On a sample at least MIDDLE_RATIO times
the sub-sample (the default sample: 50 times), the refine first runs on a middle sample (the
geometric mean of the two sizes), so that the full-sample refine starts closer (8 full-sample
iterations instead of 27 on codesign_gen2_speed).
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np

from codesign.metric.sampling import PoseSample
from codesign.solve.ipopt import ACCEPTABLE, converged, StartOutput, iteration_reporter, run_start
from codesign.solve.nlp import DesignNLP

PRESOLVE_FRACTION = 0.02   # the sub-sample: this share of the sample's poses, at least [solver] presolve_poses ...
MIN_RATIO = 4              # ... and at most a quarter of the sample ...
MIN_POSES = 1000           # ... staged whenever a quarter of the sample is at least this many poses
BAND_EXPONENT = 1.0 / 3.0  # sub-sample band = problem's band * (full poses / sub-sample poses)^BAND_EXPONENT
REFINE_MAX = 1          # refine until this many distinct sub-sample optima converged on the full sample ...
REFINE_TRIES = 3        # ... trying at most this many, best first ...
REFINE_WITHIN = 0.01    # ... among those whose sub-sample objective is within this relative distance of the best
DISTINCT = 1e-2         # normalised distance (max over variables) below which two optima are the same
DROP_AFTER = 30         # a presolve start past this many iterations, feasible (DROP_VIOLATION) ...
DROP_MARGIN = 0.03      # ... and this relative distance worse than the best finished start is dropped
DROP_VIOLATION = 1e-6
# The sub-sample solve only has to land near the optimum (its own sampling error is some
# 4e-4 of the objective at 2,000 poses): tol 3e-3 on the scaled objective (~1), with IPOPT's
# acceptable-level test (the objective changing by < 1e-5 over 5 iterations) for a start that
# creeps along a flat valley. mu_strategy monotone: the adaptive barrier update that IPOPT
# uses with the limited-memory Hessian by default raises and lowers the barrier along the
# way on these problems, and the starts then wander instead of converging.
# History: IPOPT keeps 6 L-BFGS pairs by default, fewer than the joint co-design's 14
# variables; with 20 its quasi-Newton Hessian spans them all, and a refine of
# codesign_gen2_speed takes 22 full-sample iterations instead of 76 (same optimum).
HISTORY = {"ipopt.limited_memory_max_history": 20}
# limited_memory_aug_solver extended: the quasi-Newton update enters IPOPT's linear system as extra
# rows, one factorisation per iteration, instead of 2 x 20 extra back-solves (Sherman-Morrison):
# at 2,000 poses those back-solves cost IPOPT 1.6 ms of an 8 ms iteration of ur5e_task_gen2, the
# extended system 0.5 ms (print_timing_statistics; AMD EPYC). The steps are the same in exact
# arithmetic; the starts of codesign_gen2_speed take 28 to 56 iterations against 28 to 46, those of
# ur5e_task_gen2 46 to 60 against 46 to 56, to the same optima. Whole solves take about as long
# either way (which sub-sample optimum the refine starts from decides its length: 17 or 27
# iterations on codesign_gen2_speed's full sample). The refine keeps Sherman-Morrison: there the
# pass over all the poses is most of an iteration.
# max_soc 0: no second-order corrections. Where a full step raised the constraint violation, IPOPT
# tried a corrected step first: one more evaluation of every row and of the objective (a pass over
# the poses) that these starts then mostly rejected. Without them the six starts of codesign_gen2_speed
# take 208 iterations instead of 243, ur5e_task_gen2's 298 instead of 312, codesign_gen3_speed's 152
# instead of 171, the same optima after the refine (their sub-sample ends move within the stage's
# tol); at 2,000 poses an iteration evaluates the objective 1.29 times instead of 1.53. The other
# shipped problems never tried one: the same iterations either way (docs/solving.md, "Cost of an iteration").
PRESOLVE_OPTIONS = {**HISTORY, "ipopt.tol": 3e-3, "ipopt.constr_viol_tol": 1e-6, "ipopt.max_iter": 200,
                    "ipopt.mu_strategy": "monotone", "ipopt.acceptable_tol": 1e-2,
                    "ipopt.acceptable_obj_change_tol": 1e-5, "ipopt.acceptable_iter": 5,
                    "ipopt.limited_memory_aug_solver": "extended", "ipopt.max_soc": 0}
# The refine: tol 1e-4 on the scaled objective (~1) with the constraints held to 1e-8;
# the objective then agrees with that of tol 1e-6 well within the metric's sampling error
# (benchmarks/bench_joint_solve.py), at about half the full-sample iterations. IPOPT's own
# barrier update here: started at mu_init = 1e-6 (WARM_START_OPTIONS), a monotone one waits
# out a whole barrier subproblem at that mu.
# mu_max = mu_init: the adaptive update may lower the barrier but not raise it above the warm start's. A
# warm start sits near its optimum, and a raised barrier walked it away and back: codesign_gen3_speed's
# middle stage raised mu from 1e-11 to 1e-4 after 12 iterations and took 38 (20 with the cap). Staged
# solves with and without the cap alternating in one process, three each: codesign_gen3_speed 3.78 s
# against 4.46 s, codesign_gen2_speed 4.54 against 6.03 s, ur5e_task_gen2 4.68 against 5.29 s, the same
# optima within 1e-6 (docs/solving.md, "A middle stage").
REFINE_OPTIONS = {**HISTORY, "ipopt.tol": 1e-4, "ipopt.constr_viol_tol": 1e-8, "ipopt.mu_max": 1e-6}
# A sub-sample stage warm from a nearby problem's optimum (solve_staged's warm: the next point of a
# front): the sub-sample's tolerances, the warm start's barrier held small (as REFINE_OPTIONS)
WARM_PRESOLVE_OPTIONS = {**PRESOLVE_OPTIONS, "ipopt.mu_max": 1e-6}
# A middle stage: with the full sample at least MIDDLE_RATIO times the sub-sample, a refine first
# runs on the geometric mean of the two sizes (its band widened as the sub-sample's), warm from the
# sub-sample optimum, and the full-sample refine then warm from its optimum. Its iterations cost a
# seventh of a full-sample one at the default sample, and the full-sample refine then starts within
# the middle sample's sampling error: codesign_gen2_speed (115,232 poses; sub-sample 2,305, middle
# 16,298) took 20 middle and 8 full-sample iterations against 27 full-sample ones, its staged solve
# 5.0 to 5.2 s against 7.6 to 8.0 s, the same optimum within 1e-6 m/s (docs/solving.md,
# benchmarks/bench_joint_solve.py).
# Not with a [path]: there an iteration costs the speed profile's work more than the poses'.
MIDDLE_RATIO = 16
# With a [path] the NLP has an exact Hessian, and a metric's part of it is the forward differences of
# its gradient (codesign.path.joint._FDHessian): n + 1 passes over the poses per iteration. In the
# refine they run on the sub-sample: its curvature is the full sample's within sampling error, the
# refine's values and gradients stay the full sample's (so its optimum and its KKT test are), and a
# refine of ur5e_cycle_pareto_gen2 (12 variables, 115,232 poses) took 1.65 to 2.0 s instead of 5.1 to
# 6.5 s, 13 iterations instead of 12, the same M_gm within 2e-10 kg (docs/path.md,
# benchmarks/bench_refine_curvature.py). A [path] NLP solved whole on
# a sample of at least MIN_RATIO x the sub-sample takes its objective's curvature from such a
# sub-sample too (subsample_curvature): PRESOLVE_FRACTION of its poses, at least CURVATURE_POSES
# (the shipped problems' presolve_poses).
CURVATURE_FROM_SUBSAMPLE = True
CURVATURE_POSES = 2000
# A [path] NLP warm from a nearby problem's optimum (the next point of a front) starts on the full
# sample, from that problem's full-sample optimum (SolveResult.warm_state), its curvature from the
# sub-sample (subsample_curvature): its iterations cost the profile's work on any sample, so the
# sub-sample stage before the refine bought nothing but a second NLP to build and a second chain of
# iterations. If it does not converge, the staged cold starts run as without it.
# It starts in the scales its warm state was solved in (Start.solution "profile_scales", the NLP's
# parameters, DesignNLP.solve_from): the report's cycle-time front's first warm point took 88 iterations
# in its own start design's scales, steps of 1e-11 at first, against 27 in the last point's. Its
# options: the refine's, with the warm point pushed 1e-6 inside its bounds instead of 1e-9: the front's
# three warm points 23, 14 and 14 iterations against 27, 14 and 14, the optima the same to 1e-7 kg
# (benchmarks/bench_path.py --warm-front, docs/path.md).
WARM_PATH_ON_FULL_SAMPLE = True
WARM_REFINE_OPTIONS = {**REFINE_OPTIONS, "ipopt.warm_start_bound_push": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6,
                       "ipopt.warm_start_slack_bound_push": 1e-6}


def presolve_plan(problem, n_poses: int, presolve_poses: int | None = None) -> tuple[int, str]:
    """(poses of the sub-sample, 0 for a plain full-sample multistart; why, one line).

    presolve_poses: the floor of the sub-sample (default the problem's `[solver]
    presolve_poses`; 0 turns staging off). The sub-sample is PRESOLVE_FRACTION of the sample,
    at least that floor, at most a quarter of the sample."""
    k = int(getattr(problem.solver, "presolve_poses", 0) or 0) if presolve_poses is None else int(presolve_poses)
    if k <= 0:
        return 0, "presolve_poses = 0"
    cap = n_poses // MIN_RATIO
    if cap < MIN_POSES:
        return 0, (f"the sample's {n_poses} poses are fewer than {MIN_RATIO} x {MIN_POSES}: "
                   f"every start runs on all of them")
    share = int(round(PRESOLVE_FRACTION * n_poses))
    n_sub = min(max(k, share), cap)
    if n_sub == cap and cap < max(k, share):
        why = f"a quarter of the sample (presolve_poses = {k} needs {MIN_RATIO * k} poses)"
    elif share > k:
        why = f"{100 * PRESOLVE_FRACTION:g} % of the sample (above presolve_poses = {k})"
    else:
        why = f"presolve_poses = {k} (above {100 * PRESOLVE_FRACTION:g} % of the sample)"
    return n_sub, why


def presolve_size(problem, n_poses: int, presolve_poses: int | None = None) -> int:
    """Poses of the sub-sample of a staged solve, or 0 for a plain full-sample multistart."""
    return presolve_plan(problem, n_poses, presolve_poses)[0]


def subsample_curvature(nlp, n_sub=None) -> dict | None:
    """{"objective": gradient in z of nlp's objective metric on a sub-sample of its poses}, the
    `curvature_from` of DesignNLP.build for a [path] NLP solved whole (not staged, or a staged solve's
    warm start on the full sample): the sub-sample and band of a staged solve (n_sub poses, default
    PRESOLVE_FRACTION of the poses, at least CURVATURE_POSES; the band widened by presolve_band).
    None where that is more than a quarter of the sample, where the problem has no [path] or its
    objective is the cycle time, or with CURVATURE_FROM_SUBSAMPLE off."""
    n = nlp.sample.n
    n_c = max(CURVATURE_POSES, int(round(PRESOLVE_FRACTION * n))) if n_sub is None else int(n_sub)
    if (not CURVATURE_FROM_SUBSAMPLE or nlp.problem.task_path is None or nlp.metric == "cycle_time"
            or n < MIN_RATIO * n_c):
        return None
    ev, eps = nlp.ev.for_sample(subsample(nlp.sample, n_c)), presolve_band(nlp.eps, n, n_c)
    return {"objective": lambda z: nlp.objective_gradient(z, eps=eps, evaluator=ev)}


def _stage_record(nlp, presolve: dict, middle, n_refined: int, message: str) -> dict:
    """solve_staged's solver-record entries: presolve (the sub-sample stage's poses, band, how its
    starts ended, the refined starts, its objective evaluations), middle (the middle stage's, or
    None), the refines converged, the stage the next warm start takes (warm_from_stage), the message."""
    return {"presolve": presolve, "middle": middle, "n_converged": presolve["n_converged"],
            "refine_converged": n_refined, "warm_from_stage": warm_from_stage(nlp), "message": message}


def _warm_refine_record(nlp, st, n_sub) -> dict:
    """_stage_record of a [path] NLP's warm start converged on the full sample
    (WARM_PATH_ON_FULL_SAMPLE): no sub-sample start ran."""
    presolve = {"poses": n_sub, "smoothing": presolve_band(nlp.eps, nlp.sample.n, n_sub), "n_converged": 0,
                "n_acceptable": 0, "n_dropped": 0, "n_iteration_limit": 0, "refined": [st.index],
                "objective_evaluations": 0, "warm_on_full_sample": True}
    return _stage_record(nlp, presolve, None, 1,
                         f"the warm start converged on all {nlp.sample.n} poses (a [path] NLP: no sub-sample stage)")


def warm_from_stage(nlp) -> str:
    """The stage whose primal-dual point a staged solve of nlp hands the next point of a front
    (SolveResult.warm_state): the full-sample refine's for a [path] NLP, which the next point starts
    on the full sample (WARM_PATH_ON_FULL_SAMPLE), else the sub-sample start's."""
    return "refine" if WARM_PATH_ON_FULL_SAMPLE and nlp.problem.task_path is not None else "presolve"


def middle_size(problem, n_poses: int, n_sub: int) -> int:
    """Poses of the middle stage (MIDDLE_RATIO), or 0 for none: the geometric mean of the
    sub-sample's and the sample's sizes."""
    if problem.task_path is not None or n_sub <= 0 or n_poses < MIDDLE_RATIO * n_sub:
        return 0
    return int(round((n_sub * n_poses) ** 0.5))


def presolve_band(eps: float, n_poses: int, n_sub: int) -> float:
    """The smoothing band of the sub-sample's metrics (relative band, or the smoothed
    fraction's): the problem's band eps widened as (n_poses / n_sub)^BAND_EXPONENT."""
    return eps * (n_poses / n_sub) ** BAND_EXPONENT


def subsample(sample: PoseSample, n: int) -> PoseSample:
    """The first n poses of a sample (a random subset: the sample's rows are in random order)."""
    n_raw = max(n, int(round(sample.n_raw * n / sample.n)))
    return PoseSample(q=sample.q[:n], spec=sample.spec, n_raw=n_raw, det=sample.det[:n])


def _usable(st) -> bool:
    """A sub-sample end worth refining: converged, or feasible at IPOPT's acceptable level or
    at the iteration limit (a good warm start all the same)."""
    return converged(st) or (st.return_status in (ACCEPTABLE, "Maximum_Iterations_Exceeded")
                             and st.constraint_violation <= DROP_VIOLATION)


def _pick(nlp, presolved):
    """The sub-sample optima to refine, best first: the best, and up to REFINE_TRIES - 1 more
    that are distinct and within REFINE_WITHIN of it."""
    conv = [(st, sol) for st, sol in presolved if _usable(st)]
    if not conv:
        return []
    sign = nlp.sign
    conv.sort(key=lambda t: sign * t[0].objective)
    best = conv[0][0].objective
    picked = []
    for st, sol in conv:
        if len(picked) == REFINE_TRIES:
            break
        if abs(st.objective - best) > REFINE_WITHIN * max(abs(best), 1e-12):
            break
        if all(np.max(np.abs(sol["x"] - other["x"])) > DISTINCT for _, other in picked):
            picked.append((st, sol))
    return picked


class _Dominance:
    """Stops a presolve start (IPOPT's iteration callback returns True) once it trails the
    best finished start clearly: past DROP_AFTER iterations, feasible, and its scaled
    objective (minimised) more than DROP_MARGIN worse, relatively."""

    def __init__(self):
        self.best = None          # best scaled objective of the finished usable starts

    def finished(self, f_scaled):
        self.best = f_scaled if self.best is None else min(self.best, f_scaled)

    def __call__(self, it, f_scaled, viol) -> bool:
        return (self.best is not None and it >= DROP_AFTER and viol <= DROP_VIOLATION
                and f_scaled > self.best + DROP_MARGIN * abs(self.best))


def warm_fits(nlp, warm) -> bool:
    """True if warm (an earlier solve's SolveResult.warm_state) is a primal-dual point of the built
    nlp's layout: the same variables (the profile's with a [path]) and rows."""
    joint = nlp.joint
    nx = nlp.nx + (0 if joint is None else len(joint.lbx))
    x = warm.get("x_with_profile" if joint is not None else "x")
    lam_x = warm.get("lam_x_with_profile" if joint is not None else "lam_x")
    return (x is not None and lam_x is not None and np.size(x) == nx and np.size(lam_x) == nx
            and np.size(warm.get("lam_g")) == len(nlp.lbg))


def warm_start(nlp, z0, warm, label, output, clock, usable, stage="full", **build):
    """(Start, log text) of nlp's start z0 from warm's primal-dual point (its multipliers and, with a
    [path], its profile), nlp built for it (IPOPT's warm-start options; build: DesignNLP.build's
    options and curvature_from); None if warm does not fit nlp's layout (warm_fits). Where the
    starts then run cold (warm does not fit, or its start is not usable(start)), it says so."""
    nlp.build(output.ipopt_log, progress=iteration_reporter(output.progress, stage), warm=True, **build)
    if not warm_fits(nlp, warm):
        output.progress("  the warm start does not fit this problem's NLP (another layout): cold starts")
        return None
    kw = {"lam_x0": warm["lam_x"], "lam_g0": warm["lam_g"]}
    if nlp.joint is not None:
        kw = {"lam_x0": warm["lam_x_with_profile"], "lam_g0": warm["lam_g"],
              "profile0": np.asarray(warm["x_with_profile"])[nlp.nx:],
              "profile_scales0": warm.get("profile_scales") if WARM_PATH_ON_FULL_SAMPLE else None}
    st, text = run_start(nlp, 0, z0, label, output, clock=clock, stage=stage, **kw)
    if not usable(st):
        output.progress(f"  the warm start ended {st.status}: cold starts")
    return st, text


def solve_staged(nlp, zs, n_sub, ipopt_log, progress, on_start, warm=None):
    """Run the starts zs (normalised variables) of nlp on its first n_sub poses and refine the best
    on all. Returns (starts, log texts, converged refine starts, extra solver-record entries:
    n_converged counts the starts converged on the sub-sample, refine_converged the refines).
    warm: a primal-dual point of the same layout (SolveResult.warm_state of a nearby problem, e.g.
    the last point of a front) for the first start, zs[0]: its sub-sample stage then starts from
    it (a few iterations, not a cold start's tens); if that start does not converge, or warm does
    not fit the layout, every start of zs runs cold as without it."""
    starts, logs, presolved = [], [], []

    def on_fewer(n):
        # the NLP on the sample's first n poses: one objective scale, so the multipliers carry over;
        # the smaller sample's wider band
        return DesignNLP(nlp.problem, evaluator=nlp.ev.for_sample(subsample(nlp.sample, n)), f_scale=nlp.f_scale,
                         eps=presolve_band(nlp.eps, nlp.sample.n, n))

    def record(st, text):
        starts.append(st)
        logs.append(text)
        if on_start is not None:
            on_start(st, text)

    output = StartOutput(ipopt_log, progress)    # on_start is called here, after a start is marked dropped
    t_stage = time.perf_counter()            # the start lines' elapsed time and time left count from here
    if warm is not None and WARM_PATH_ON_FULL_SAMPLE and nlp.problem.task_path is not None:
        st_text = warm_start(nlp, zs[0], warm, f"warm start 1/{len(zs)} ({nlp.sample.n} poses)", output,
                             (t_stage, 1, len(zs)), converged, stage="refine", options=WARM_REFINE_OPTIONS,
                             curvature_from=subsample_curvature(nlp, n_sub))
        if st_text is not None:
            record(*st_text)
            if converged(st_text[0]):
                return starts, logs, [st_text[0]], _warm_refine_record(nlp, st_text[0], n_sub)
        warm = None                          # tried (or not of this layout): the staged cold starts
    sub = on_fewer(n_sub)
    if warm is not None:
        st_text = warm_start(sub, zs[0], warm, f"warm start 1/{len(zs)} ({n_sub} poses)", output,
                             (t_stage, 1, len(zs)), _usable, stage="presolve", options=WARM_PRESOLVE_OPTIONS)
        if st_text is not None:
            record(*st_text)
            if _usable(st_text[0]):
                presolved.append((st_text[0], st_text[0].solution))
                zs = []                      # the warm start stands for the starts
    dominance = _Dominance()
    if zs:
        sub.build(ipopt_log, progress=iteration_reporter(progress, "presolve"), options=PRESOLVE_OPTIONS,
                  stop=dominance)
    for k, z0 in enumerate(zs):
        st, text = run_start(sub, k, z0, f"start {k + 1}/{len(zs)} ({n_sub} poses)", output,
                             clock=(t_stage, k + 1, len(zs)), stage="presolve")
        if st.return_status == "User_Requested_Stop":   # (a signal raised in run_start)
            st = dataclasses.replace(st, status="dropped")   # trailing the best finished start: not refined
        presolved.append((st, st.solution))
        if _usable(st):
            dominance.finished(nlp.sign * nlp.f_scale * st.objective)
        record(st, text)
    picked = _pick(nlp, presolved)
    n_mid = middle_size(nlp.problem, nlp.sample.n, n_sub)
    mid = None
    if n_mid and picked:
        mid = on_fewer(n_mid)
        mid.build(ipopt_log, progress=iteration_reporter(progress, "middle"), warm=True, options=REFINE_OPTIONS)
    # with a [path] (exact Hessian), the metrics' curvature from the sub-sample (CURVATURE_FROM_SUBSAMPLE)
    nlp.build(ipopt_log, progress=iteration_reporter(progress, "refine"), warm=True, options=REFINE_OPTIONS,
              curvature_from=sub.metric_gradients if CURVATURE_FROM_SUBSAMPLE else None)
    refined, tried, middles = [], [], []
    for st0, sol in picked:
        if len(refined) == REFINE_MAX:
            break
        tried.append(st0.index)
        if mid is not None:        # the middle stage; the refine from its optimum, else from the sub-sample's
            st, text = run_start(mid, st0.index, sol["x"], f"middle start {st0.index + 1} ({n_mid} poses)", output,
                                 clock=(t_stage, 1, 1), lam_x0=sol["lam_x"], lam_g0=sol["lam_g"], stage="middle",
                                 x0_reported=st0.x0)
            record(st, text)
            middles.append(st)
            if converged(st):
                sol = st.solution
        label = f"refine start {st0.index + 1} ({nlp.sample.n} poses)"
        # the start point reported is the whole chain's
        st, text = run_start(nlp, st0.index, sol["x"], label, output, clock=(t_stage, 1, 1),
                             lam_x0=sol["lam_x"], lam_g0=sol["lam_g"], stage="refine", x0_reported=st0.x0)
        record(st, text)
        if converged(st):
            refined.append(st)
    pre = [s for s, _ in presolved]
    n_pre = sum(converged(s) for s in pre)
    n_acc = sum(s.return_status == ACCEPTABLE for s in pre)
    n_drop = sum(s.status == "dropped" for s in pre)
    n_cap = sum(s.return_status == "Maximum_Iterations_Exceeded" for s in pre)
    ended = f"{n_pre}/{len(zs)} starts converged on {n_sub} poses"
    ended += "".join(f", {n} {what}" for n, what in ((n_acc, "at the acceptable level"), (n_drop, "dropped"),
                                                      (n_cap, "at the iteration limit")) if n)
    if picked:
        message = f"{ended}; {len(refined)}/{len(tried)} refined on {nlp.sample.n} poses converged"
        if refined:
            best = min(refined, key=lambda s: nlp.sign * s.objective)
            message += f"; best is start {best.index + 1}"
    else:
        message = f"no start converged on the {n_sub}-pose sub-sample"
    # each stage's IPOPT options (the solver record's own "options" are the full-sample refine's)
    presolve = {"poses": n_sub, "smoothing": sub.eps, "n_converged": n_pre, "n_acceptable": n_acc,
                "n_dropped": n_drop, "n_iteration_limit": n_cap, "refined": tried,
                "objective_evaluations": sub.objective_evaluations, "options": sub.options}
    middle = None if mid is None else {"poses": n_mid, "smoothing": mid.eps,
                                       "n_converged": sum(converged(s) for s in middles),
                                       "objective_evaluations": mid.objective_evaluations, "options": mid.options}
    return starts, logs, refined, _stage_record(nlp, presolve, middle, len(refined), message)

