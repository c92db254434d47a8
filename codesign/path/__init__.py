"""Safe cycle time: the fastest ISO/TS 15066-safe motion along a task path (docs/path.md).

spec.py      the `[path]` section of a problem file (waypoints, segments, regions, payload)
geometry.py  the path q(s) and its derivatives q'(s), q''(s) on a grid (spline, straight-line IK)
pointwise.py CasADi functions of (q, q', q'', p): torque coefficients, m_u, permissible speed, limits
topp.py      the time-optimal profile: the transcription in the path speed and its IPOPT solve
profile.py   the profile's per-point table and limiting constraints
cycle.py     entry points: cycle time at a design, per technology, the cycle-time objective
outputs.py   profile.csv, the figure and path.json, written as one transaction
"""
