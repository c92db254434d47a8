"""Sweep the global gearing ratio of two technologies into a pandas DataFrame.

Run: python examples/sweep_ratios.py [OUT_DIR]
Each point is checkpointed in OUT_DIR/points; rerunning resumes without recomputation.
"""
import sys
import tempfile

import numpy as np

import codesign


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="codesign-sweep-")
    points = codesign.grid(["hd", "gen2"], np.geomspace(20, 200, 6), sample=codesign.SampleSpec(n_raw=3000))
    df = codesign.run_sweep(points, out, workers=1, progress=False)
    best = df.loc[df.groupby("technology")["M_gm_kg"].idxmin(), ["technology", "ratio", "M_gm_kg", "R_100_HD"]]
    print(best.to_string(index=False))
    print(f"table: {out}/sweep.csv")


if __name__ == "__main__":      # worker processes are spawned: they re-import this file
    main()
