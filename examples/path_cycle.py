"""The safe cycle time of a pick-and-place path at two designs: Gen2 MR actuators at 40:1 and
the UR5e's harmonic drives at 100:1 (docs/path.md).

Run: python examples/path_cycle.py [PATH_FILE]
"""
import sys
from pathlib import Path

import codesign

path = sys.argv[1] if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "problems" / "ur5e_cycle_gen2.toml"
# 20 grid intervals per segment keep this example quick (the file asks for 50); the HD 100:1 cycle
# is computed on the same grid, so the comparison is like for like
res, profile = codesign.evaluate_path(path, "gen2", ratio=40, grid_points=20, convergence=False)
print(f"Gen2 40:1: cycle {res['cycle_time_s']:.3f} s, HD 100:1: {res['hd_100_cycle_time_s']:.3f} s "
      f"({100 * res['shorter_cycle_than_hd_100']:.1f} % shorter cycle)")
for seg in res["segments"]:
    top = next(iter(seg["limiting_shares"]))
    print(f"  segment {seg['segment']} ({seg['region']}): {seg['time_s']:.3f} s, mostly limited by {top}")
fastest = profile.loc[profile["tool_speed_m_s"].idxmax()]
print(f"fastest point: {fastest['tool_speed_m_s']:.3f} m/s of {fastest['permissible_speed_m_s']:.3f} m/s permissible "
      f"(m_u = {fastest['m_u_kg']:.2f} kg)")
assert (profile["tool_speed_m_s"] <= profile["permissible_speed_m_s"] * (1 + 1e-6)).all()
