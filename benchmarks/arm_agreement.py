"""Pinocchio agreement of every packaged arm: worst relative error of A(q), J_v(q) and J(q)
over random poses and designs (HD and Gen2 actuators, unit and 0.6 reach scale). Uses the
Pinocchio model builder of the tests (the same bodies assembled by Pinocchio's CRBA).

    python benchmarks/arm_agreement.py [--designs 5]

The URDF arms (the Panda and the UR5 of example-robot-data) are compared with Pinocchio
loading the same URDF files.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import test_pinocchio_baseline as base  # noqa: E402

from codesign.model import ArmModel  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--designs", type=int, default=5, help="random designs per arm and technology")
    args = ap.parse_args()
    print("| arm | DOF | poses | A(q) vs pin.crba | J_v vs pin | J vs pin |\n|---|---|---|---|---|---|")
    for arm in base.PACKAGED_ARMS:
        rng = np.random.default_rng(0)
        worst, n = np.zeros(3), 0
        for tech in ("hd", "gen2"):
            model = ArmModel(arm, tech)
            for k in range(args.designs):
                p = base.random_design(model, rng, reach_scale=(1.0, 0.6)[k % 2])
                worst = np.maximum(worst, base.compare(model, p, rng))
                n += base.N_POSES
        print(f"| {arm} | {model.n} | {n} | {worst[0]:.1e} | {worst[1]:.1e} | {worst[2]:.1e} |")
    urdf_arms(args.designs)


def urdf_arms(designs):
    """The URDF arms (Panda, UR5) against Pinocchio loading the same URDF (tests/test_urdf_arms.py)."""
    try:
        import test_urdf_arms as ua
    except BaseException:            # pytest.skip without example-robot-data / yourdfpy
        print("(URDF arms skipped: pip install example-robot-data)")
        return
    import tempfile
    tmp = Path(tempfile.mkdtemp()) / "ur5.placement.toml"
    tmp.write_text(ua.UR5_PLACEMENT)
    cases = [("panda (URDF)", ua.PANDA, ua.PANDA_URDF, "panda_link8"),
             ("ur5 (URDF)", ua.arm_id(ua.UR5_URDF, tmp), ua.UR5_URDF, "tool0")]
    for label, arm, urdf, tool in cases:
        rng = np.random.default_rng(0)
        worst, n = np.zeros(3), 0
        for tech in ("hd", "gen2"):
            model = ArmModel(arm, tech)
            for k in range(designs):
                p = ua.random_design(model, rng, reach_scale=(1.0, 0.6)[k % 2])
                worst = np.maximum(worst, ua.worst_errors(model, urdf, tool, p, rng))
                n += 20
        print(f"| {label} | {model.n} | {n} | {worst[0]:.1e} | {worst[1]:.1e} | {worst[2]:.1e} |")


if __name__ == "__main__":
    main()
