"""The speed profile of a solved path, point by point, and the constraint that limits each point.

Every grid point's rows (codesign.path.topp) are relative margins <= 0 (0: active). A point's
limiting constraint is the row closest to active there: `safety` (the tool-point speed at the
permissible speed), `torque j` (peak torque of joint j at full torque), `torque_speed j` (the
same row where the motor envelope's voltage-limited line has lowered the torque), `motor_speed j` (the joint speed limit through the gearing), `rest` at
the ends of a segment (s_dot = 0 by definition), or `rms j` where no row of the point is within
ACTIVE_TOL of its limit and the cycle's RMS torque of joint j is active (it limits the whole
cycle, not one point).
"""
from __future__ import annotations

from collections import Counter

import numpy as np

from types import SimpleNamespace

from codesign.model.motor_envelope import torque_fraction
from codesign.path.topp import FAMILIES

ACTIVE_TOL = 1e-3       # relative margin below which a row counts as active


def point_limits(nlp, sol, on_line=None):
    """Per grid point: (label, relative margin >= 0) of its closest-to-active row; on_line (n, K)
    bool: where the envelope's line lowers joint j's torque (the torque row is then torque_speed)."""
    best = np.full(nlp.K, -np.inf)
    label = [""] * nlp.K
    for f in FAMILIES:
        vals = sol.g[nlp.family_slices[f]]
        for (j, k), v in zip(nlp.index[f], vals):
            if v > best[k]:
                best[k] = v
                name = "torque_speed" if f == "torque" and on_line is not None and on_line[j, k] else f
                label[k] = name if j < 0 else f"{name} {j + 1}"
    rms = sol.g[nlp.family_slices["rms"]]
    j_rms = int(np.argmax(rms))
    for sl in nlp.segment_slices:
        label[sl.start] = label[sl.stop - 1] = "rest"
        best[sl.start] = best[sl.stop - 1] = 0.0
    for k in range(nlp.K):
        if best[k] < -ACTIVE_TOL and rms[j_rms] > -ACTIVE_TOL:
            label[k] = f"rms {j_rms + 1}"
    return label, np.maximum(-best, 0.0)


def profile_table(cycle, sol, Y, D):
    """The profile as a pandas DataFrame (one row per grid point; SI units in the column names)."""
    # lazy: pandas ~0.5 s
    import pandas as pd
    nlp, prog, n = cycle.nlp, cycle.program, cycle.model.n
    c = sol.c
    b = c * c
    a = np.zeros(nlp.K)
    t = np.zeros(nlp.K)
    s_glob = np.zeros(nlp.K)
    seg_of = np.zeros(nlp.K, dtype=int)
    elapsed = 0.0
    for si, (sl, N) in enumerate(zip(nlp.segment_slices, nlp.sizes)):
        ds = 1.0 / N
        bs, cs = b[sl], c[sl]
        acc = (bs[1:] - bs[:-1]) / (2 * ds)
        a[sl] = np.concatenate([acc, acc[-1:]])          # a point's interval: the one it starts (last: ends)
        dt = 2 * ds / (cs[:-1] + cs[1:])
        t[sl] = elapsed + np.concatenate([[0.0], np.cumsum(dt)])
        elapsed = t[sl.stop - 1] + nlp.dwells[si]
        s_glob[sl] = si + np.linspace(0.0, 1.0, N + 1)
        seg_of[sl] = si
    M, C, G = Y[0:n], Y[n:2 * n], Y[2 * n:3 * n]
    tau = M * a + C * b + G
    T, w_lim, w0, wb = D[0:n], D[2 * n:3 * n], D[3 * n:4 * n], D[4 * n:5 * n]
    qd = prog.dQ * c
    envelope = SimpleNamespace(max_speed=w0[:, None], base_speed=wb[:, None])     # in joint rates, as topp.py
    lim = T[:, None] * np.array(torque_fraction(envelope, np.abs(qd)))
    label, margin = point_limits(nlp, sol, lim < T[:, None] * (1 - 1e-9))
    cols = {"segment": seg_of + 1, "s": s_glob, "t_s": t}
    for j in range(n):
        cols[f"q{j + 1}_rad"] = prog.Q[j]
    for j in range(n):
        cols[f"qd{j + 1}_rad_s"] = qd[j]
    cols["tool_speed_m_s"] = Y[3 * n] * c
    cols["permissible_speed_m_s"] = Y[3 * n + 2]
    cols["permissible_speed_other_model_m_s"] = Y[3 * n + 3]
    cols["m_u_kg"] = Y[3 * n + 1]
    for j in range(n):
        cols[f"tau{j + 1}_N_m"] = tau[j]
        cols[f"tau{j + 1}_limit_N_m"] = lim[j]
    for j in range(n):
        cols[f"qd{j + 1}_limit_rad_s"] = np.full(nlp.K, w_lim[j])
    cols["limiting"] = label
    cols["limiting_margin"] = margin
    return pd.DataFrame(cols)


def segment_summary(table, regions):
    """Per segment: its region, time (s) and the share of its points each constraint limits."""
    out = []
    for si, grp in table.groupby("segment"):
        inner = grp["limiting"].iloc[1:-1]
        shares = Counter(inner)
        total = max(len(inner), 1)
        out.append({"segment": int(si), "region": regions[si - 1],
                    "time_s": float(grp["t_s"].iloc[-1] - grp["t_s"].iloc[0]),
                    "limiting_shares": {k: round(v / total, 4) for k, v in shares.most_common()}})
    return out
