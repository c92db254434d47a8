"""How much each end joint of the Panda changes the maximal reflected mass (HD 100:1): relative
spread of m_max over 7 turns of joint 1 and of joint 7 in [-2.8, 2.8] rad, at 200 random poses of
the other joints (URDF limits). Needs example-robot-data.

    python benchmarks/fixed_joints.py
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from codesign.model import ArmModel

PANDA = str(Path(__file__).resolve().parents[1] / "examples" / "panda.placement.toml")


def main():
    model = ArmModel(PANDA, "hd")
    p = model.design(ratio=100.0)
    joints = model.arm.joints
    rng = np.random.default_rng(0)
    turns = np.linspace(-2.8, 2.8, 7)
    spread = {0: [], 6: []}
    for _ in range(200):
        q = np.array([rng.uniform(j.lower, j.upper) for j in joints])
        for k in spread:
            m = [float(model.f_m_max(np.r_[q[:k], t, q[k + 1:]], p)) for t in turns]
            spread[k].append((max(m) - min(m)) / min(m))
    for k, v in spread.items():
        print(f"joint {k + 1}: m_max relative spread median {np.median(v):.3g}, max {np.max(v):.3g}")


if __name__ == "__main__":
    main()
