"""Measured agreement of the model with its independent baselines (the figures of the
model-core closing note). Uses the Pinocchio model builder of the tests.

    python benchmarks/baseline_agreement.py [--poses 200]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import pinocchio as pin  # noqa: E402
from test_pinocchio_baseline import build_pinocchio  # noqa: E402

from codesign.model import ArmModel  # noqa: E402

CASES = [dict(technologies=t) for t in ("hd", "gen1", "gen2", "gen3")] + [
    dict(technologies="gen2", reach_scale=0.7), dict(technologies="hd", reach_scale=1.4),
    dict(technologies=("hd", "gen2", "gen3", "gen1", "gen2", "hd")),
    dict(technologies="gen3", wrist_delocalised=True, wrist_position=0.0),
    dict(technologies="gen3", wrist_delocalised=True, wrist_position=0.5),
    dict(technologies="hd", wrist_delocalised=True, wrist_position=1.0)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--poses", type=int, default=200)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    worst = {k: 0.0 for k in ("A vs pin.crba", "Jv vs pin", "J vs pin", "Jv vs FD (abs, m/rad)",
                              "m_max vs eigvalsh", "m_u vs numpy")}
    for case in CASES:
        case = dict(case)
        s = case.pop("reach_scale", 1.0)
        lam = case.pop("wrist_position", None)
        model = ArmModel(**case)
        p = model.design(ratios=rng.uniform(5, 200, 6), torques=np.array(model.arm.rated_torques) * rng.uniform(0.5, 2, 6),
                         reach_scale=s, wrist_position=lam)
        pm, fid = build_pinocchio(model, p)
        data = pm.createData()
        fpos = ca.Function("pos", [model.q, model.p], [model.frames[6][:3, 3]])
        for _ in range(args.poses):
            q = rng.uniform(-np.pi, np.pi, 6)
            M = pin.crba(pm, data, q)
            M = np.triu(M) + np.triu(M, 1).T
            Jp = pin.computeFrameJacobian(pm, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            A, Jv, J = (np.array(f(q, p)) for f in (model.f_A, model.f_Jv, model.f_J))
            rel = lambda a, b: np.linalg.norm(a - b) / np.linalg.norm(b)
            worst["A vs pin.crba"] = max(worst["A vs pin.crba"], rel(A, M))
            worst["Jv vs pin"] = max(worst["Jv vs pin"], rel(Jv, Jp[:3]))
            worst["J vs pin"] = max(worst["J vs pin"], rel(J, Jp))
            h = 1e-5
            fd = np.column_stack([(np.array(fpos(q + h * e, p)) - np.array(fpos(q - h * e, p))).ravel() / (2 * h)
                                  for e in np.eye(6)])
            worst["Jv vs FD (abs, m/rad)"] = max(worst["Jv vs FD (abs, m/rad)"], np.abs(fd - Jv).max())
            if np.linalg.svd(Jv, compute_uv=False)[-1] < 1e-2:
                continue                       # near-singular: the eigenvalue test is ill-posed
            W = Jv @ np.linalg.solve(A, Jv.T)
            m_np = 1.0 / np.linalg.eigvalsh(W)[0]
            worst["m_max vs eigvalsh"] = max(worst["m_max vs eigvalsh"], abs(float(model.f_m_max(q, p)) - m_np) / m_np)
            u = rng.normal(size=3)
            mu = 1.0 / (u @ W @ u / (u @ u))
            worst["m_u vs numpy"] = max(worst["m_u vs numpy"], abs(float(model.f_m_dir(q, p, u)) - mu) / mu)
    print(f"{len(CASES)} configurations x {args.poses} random poses (technologies, reach 0.7/1.4, mixed, wrist 0/0.5/1)")
    for k, v in worst.items():
        print(f"  {k:<24s} worst {'relative' if 'abs' not in k else ''} error {v:.2e}")


if __name__ == "__main__":
    main()
