"""Benchmark: a problem's [task] rows with their Jacobian, the former way and the batched way, in one process.

"per_row" (the structure of the NLP before issue 17): one callback for the per-pose margins over
the task poses and their Jacobian, reshaped in the MX graph, then one callback per requirement and
joint (24 for the shipped task problems), each a one-row smooth quantile
(codesign.metric.smoothing.smooth_quantile) with its own gradient, the margins in CasADi's SX
virtual machine; "batched" (what the NLP does now): one callback
(codesign.solve.task_constraints.TaskRequirement.rows) that runs one pass of the compiled margins
and their Jacobian in p over the task poses (TaskRequirement.compiled_rows; the SX virtual machine
without a C compiler), and the smooth quantiles of every row at once (smooth_quantile_rows). The script checks that both give the same rows and Jacobian and prints
the time per design (rows and Jacobian at a new design, as IPOPT asks for them), the ratio, the
CPU model and the load average. Then the smooth quantiles alone on the problem's margins at
--repeat designs near the initial guess: the numpy search (smoothing.smooth_quantile_rows) against the
compiled one the rows use (codesign.metric.compiled_quantiles), their agreement and ratio.

    python benchmarks/bench_task_rows.py [PROBLEM] [--repeat 20]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_joint_solve import load, machine  # noqa: E402


def per_row_rows(tr, p, poses, p_init):
    """The former share rows (MX in p): one callback for the margins at the task poses and their
    Jacobian (a vector callback, reshaped in the MX graph), then one smooth-quantile callback per
    requirement and joint, each with its own gradient."""
    from codesign.metric.smoothing import smooth_quantile
    from codesign.solve.callbacks import MetricCallback, VectorCallback
    from codesign.solve.task_constraints import SHARE_BANDWIDTH
    R, K, npar, share = tr.n_margin, len(poses), tr.model.n_design, tr.task.share
    Q, inv_ref = ca.DM(np.asarray(poses, dtype=float).T), ca.DM(tr.inv_reference(p_init))
    fmap = tr._margin_jac().map(K)

    def margins(pv):
        M, J = fmap(Q, pv, inv_ref)
        return np.array(M).ravel(order="F"), np.array(J).reshape(R, K, npar).transpose(1, 0, 2).reshape(K * R, npar)
    vcb = VectorCallback("margins", margins, npar, R * K)
    M = ca.reshape(vcb(p), R, K)
    out, keep = [], [vcb]
    for r in range(R):
        def fun(y):
            t, g = smooth_quantile(y, 1.0 - share, SHARE_BANDWIDTH)
            return t - SHARE_BANDWIDTH, g
        cb = MetricCallback(f"row{r}", fun, K)
        keep.append(cb)
        out.append(cb(M[r, :].T))
    return ca.vertcat(*out), keep


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("problem", nargs="?", default=str(ROOT / "problems" / "ur5e_task_gen2.toml"))
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    import dataclasses
    from codesign.problem.loader import load_problem
    from codesign.solve.nlp import DesignNLP
    prob = load_problem(args.problem)
    prob = dataclasses.replace(prob, sample=dataclasses.replace(prob.sample, n_raw=2000))   # the rows do not use it
    nlp = DesignNLP(prob)
    tr, m, poses = nlp.task_requirement, nlp.model, nlp.task_poses
    if not tr.task.share < 1:
        raise SystemExit(f"{args.problem}: task.share = 1 has no smooth-quantile rows to compare")
    p = ca.MX.sym("p", m.n_design)
    p_init = nlp.p_of_x(nlp.x_init)
    n_task = tr.n_margin                                  # the share rows (the stretched poses' rows follow)
    rows_expr, _, _keep = tr.rows(p, poses, p_init)      # its callbacks must outlive the Function
    batched = rows_expr[:n_task]
    old, _alive = per_row_rows(tr, p, poses, p_init)        # its callbacks must outlive the Function
    print(f"{machine()}; {load()}")
    print(f"{Path(args.problem).name}: {len(poses)} task poses, {m.n_design} design variables, {n_task} share rows")
    p0 = np.asarray(p_init, dtype=float)
    times, res = {}, {}
    for name, expr in {"per_row": old, "batched": batched}.items():
        F = ca.Function(f"rows_{name}", [p], [expr, ca.jacobian(expr, p)])
        F(p0)                                             # warm-up (builds derivative functions)
        t0 = time.perf_counter()
        for k in range(args.repeat):
            out = F(p0 * (1 + 1e-9 * (k + 1)))            # a new design each time: no cached value
        times[name] = (time.perf_counter() - t0) / args.repeat
        res[name] = [np.array(o) for o in out]
        print(f"  {name:8s} {1e3 * times[name]:8.2f} ms per design (rows and Jacobian)  ({load()})")
    dv = np.max(np.abs(res["per_row"][0] - res["batched"][0]))
    dj = np.max(np.abs(res["per_row"][1] - res["batched"][1])) / max(1.0, np.max(np.abs(res["per_row"][1])))
    print(f"  ratio per_row / batched: {times['per_row'] / times['batched']:.2f}  "
          f"(rows equal to {dv:.1e}, Jacobians to {dj:.1e})")
    quantiles(tr, poses, p0, p_init, max(args.repeat, 50))


def quantiles(tr, poses, p0, p_init, repeat):
    """The share rows' smooth quantiles at `repeat` designs: numpy's search against the compiled one."""
    from codesign.metric import compiled_quantiles
    from codesign.metric.smoothing import smooth_quantile_rows
    from codesign.solve.task_constraints import SHARE_BANDWIDTH, _TaskRowsCallback
    if not compiled_quantiles.available():
        print("  smooth quantiles: no C compiler, the numpy search only")
        return
    rows = _TaskRowsCallback(tr, poses, p_init)
    rng = np.random.default_rng(0)
    Ms = [rows.margins_and_jacobian(p0 * (1 + 0.01 * rng.normal(size=p0.size)))[0] for _ in range(repeat)]
    share = 1.0 - tr.task.share
    times, worst = {}, 0.0
    for name, fn in {"numpy": lambda M: smooth_quantile_rows(M, share, SHARE_BANDWIDTH),
                     "compiled": lambda M: compiled_quantiles.smooth_quantile_rows(M, share, SHARE_BANDWIDTH,
                                                                                  compiled=True)}.items():
        fn(Ms[0])
        t0 = time.perf_counter()
        out = [fn(M) for M in Ms]
        times[name] = (time.perf_counter() - t0) / repeat
        if name == "numpy":
            ref = out
        else:
            worst = max(float(np.max(np.abs(a[0] - b[0]))) for a, b in zip(out, ref))
    print(f"  smooth quantiles of {Ms[0].shape[0]} rows x {Ms[0].shape[1]} task poses: numpy {1e3 * times['numpy']:.3f} ms, "
          f"compiled {1e3 * times['compiled']:.3f} ms per design; ratio {times['numpy'] / times['compiled']:.1f} "
          f"(roots equal to {worst:.1e}; {load()})")


if __name__ == "__main__":
    main()
