"""The staged multistart: every start on a small sub-sample, the best refined on the full sample.

Each IPOPT iteration of a workspace metric costs one compiled pass over the poses, so a
start on 4,000 poses is some 30 times cheaper than on the default ~115,000. The sub-sample
optimum is within the sub-sample's sampling error of the full-sample optimum; the refine
step (IPOPT warm-started from the sub-sample optimum and its multipliers) removes that
error, so the result is the optimum of the full-sample problem, as without staging
(benchmarks/bench_joint_solve.py compares the two). The sub-sample is the first
`presolve_poses` poses of the full sample: the Latin hypercube's rows are in random order,
so they are a random subset, and the compiled evaluator is reused (`for_sample`).
"""
from __future__ import annotations

import numpy as np

from codesign.metric.sampling import PoseSample

MIN_RATIO = 4           # stage only when the full sample has at least this many times the sub-sample's poses
REFINE_MAX = 1          # refine until this many distinct sub-sample optima converged on the full sample ...
REFINE_TRIES = 3        # ... trying at most this many, best first ...
REFINE_WITHIN = 0.01    # ... among those whose sub-sample objective is within this relative distance of the best
DISTINCT = 1e-2         # normalised distance (max over variables) below which two optima are the same
# The sub-sample solve only has to land near the optimum: a looser tolerance, and a wider
# smoothing band (a smooth median over fewer poses is rougher; the refine uses the problem's own).
PRESOLVE_OPTIONS = {"ipopt.tol": 1e-5, "ipopt.max_iter": 200}
PRESOLVE_SMOOTHING_FACTOR = 2.0
# The refine stops at a relative tolerance of 1e-6 of the scaled objective (~1), far below
# the metric's sampling error (benchmarks/bench_joint_solve.py).
REFINE_OPTIONS = {"ipopt.tol": 1e-6}


def presolve_size(problem, n_poses: int) -> int:
    """Poses of the sub-sample of a staged solve, or 0 for a plain full-sample multistart."""
    k = int(getattr(problem.solver, "presolve_poses", 0) or 0)
    return k if k > 0 and n_poses >= MIN_RATIO * k else 0


def subsample(sample: PoseSample, n: int) -> PoseSample:
    """The first n poses of a sample (a random subset: the sample's rows are in random order)."""
    n_raw = max(n, int(round(sample.n_raw * n / sample.n)))
    return PoseSample(q=sample.q[:n], spec=sample.spec, n_raw=n_raw, det=sample.det[:n])


def _pick(nlp, presolved):
    """The sub-sample optima to refine, best first: the best, and up to REFINE_TRIES - 1 more
    that are distinct and within REFINE_WITHIN of it."""
    # a start stopped by the iteration limit of the presolve is still a good warm start if feasible
    conv = [(st, sol) for st, sol in presolved
            if st.status == "converged" or (st.return_status == "Maximum_Iterations_Exceeded"
                                           and st.constraint_violation <= 1e-6)]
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


def solve_staged(nlp, zs, n_sub, ipopt_log, progress, on_start):
    """Run the starts zs (normalised variables) of nlp on its first n_sub poses and refine the best
    on all. Returns (starts, log texts, converged refine starts, extra solver-record entries:
    n_converged counts the starts converged on the sub-sample, refine_converged the refines)."""
    from codesign.solve.multistart import iteration_reporter, run_start
    from codesign.solve.nlp import DesignNLP
    sub = DesignNLP(nlp.problem, evaluator=nlp.ev.for_sample(subsample(nlp.sample, n_sub)))
    sub.f_scale = nlp.f_scale               # one objective scale: the multipliers carry over
    sub.eps = nlp.eps * PRESOLVE_SMOOTHING_FACTOR
    sub.build(ipopt_log, progress=iteration_reporter(progress, "presolve"), options=PRESOLVE_OPTIONS)
    starts, logs, presolved = [], [], []
    for k, z0 in enumerate(zs):
        st, text = run_start(sub, k, z0, ipopt_log, f"start {k + 1}/{len(zs)} ({n_sub} poses)", progress, None)
        st.stage = "presolve"
        presolved.append((st, sub.last_solution))
        starts.append(st)
        logs.append(text)
        if on_start is not None:
            on_start(st, text)
    picked = _pick(nlp, presolved)
    nlp.build(ipopt_log, progress=iteration_reporter(progress, "refine"), warm=True, options=REFINE_OPTIONS)
    converged, tried = [], []
    for st0, sol in picked:
        if len(converged) == REFINE_MAX:
            break
        tried.append(st0.index)
        label = f"refine start {st0.index + 1} ({nlp.sample.n} poses)"
        st, text = run_start(nlp, st0.index, sol["x"], ipopt_log, label, progress, None,
                             lam_x0=sol["lam_x"], lam_g0=sol["lam_g"])
        st.x0 = st0.x0                       # the start point of the whole chain
        st.stage = "refine"
        starts.append(st)
        logs.append(text)
        if on_start is not None:
            on_start(st, text)
        if st.status == "converged":
            converged.append(st)
    n_pre = sum(s.status == "converged" for s, _ in presolved)
    if picked:
        message = (f"{n_pre}/{len(zs)} starts converged on {n_sub} poses; {len(converged)}/{len(tried)} "
                   f"refined on {nlp.sample.n} poses converged")
        if converged:
            best = min(converged, key=lambda s: nlp.sign * s.objective)
            message += f"; best is start {best.index}"
    else:
        message = f"no start converged on the {n_sub}-pose sub-sample"
    extra = {"presolve": {"poses": n_sub, "n_converged": n_pre, "refined": tried,
                          "objective_evaluations": sub._obj.cached.calls},
             "n_converged": n_pre, "refine_converged": len(converged), "message": message}
    return starts, logs, converged, extra
