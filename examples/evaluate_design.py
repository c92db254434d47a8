"""Evaluate one design: a UR5e-like arm with Gen3 MR actuators at a global 120:1 ratio.

Run: python examples/evaluate_design.py
"""
import codesign

# A small sample keeps this example quick; the default (~115,000 poses) is SampleSpec().
spec = codesign.SampleSpec(n_raw=4000, seed=0)
res = codesign.evaluate("gen3", ratio=120, spec=spec)
print(f"{res['n_poses']} poses: M_gm = {res['M_gm_kg']:.3f} kg, "
      f"R_100:1,HD = {res['R_100_HD']:.3f}, safe speed {res['safe_speed_m_s']:.3f} m/s ({res['region']})")

# The same design with the wrist actuators delocalised half way to the elbow.
moved = codesign.evaluate("gen3", ratio=120, wrist_position=0.5, spec=spec)
print(f"wrist actuators half way to the elbow: M_gm = {moved['M_gm_kg']:.3f} kg")
assert moved["M_gm_kg"] < res["M_gm_kg"], "moving wrist mass towards the elbow should reduce M_gm"
