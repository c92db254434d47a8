"""Files of a path evaluation: path.json, profile.csv and profile.png, written as one transaction.

`write_path_result(out, result, table)` replaces the folder `out` whole or not at all
(codesign.infra.transaction); an interrupted or failed write leaves an earlier result as it was.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from codesign.infra.atomic import atomic_savefig, atomic_write
from codesign.infra.jsonio import dumps
from codesign.infra.provenance import versions
from codesign.infra.transaction import output_transaction

PATH_FILES = ("path.json", "profile.csv", "profile.png")


def profile_figure(file, table, title=""):
    """Tool speed against the permissible speed along the path, above the torque and motor-speed
    margins (1 - |tau|/limit, 1 - |q_dot|/limit; the smallest over the joints) at each point."""
    # lazy: matplotlib ~0.2 s, only for figures
    import matplotlib
    matplotlib.use("Agg")
    # lazy: matplotlib.pyplot ~0.5 s, only for figures
    import matplotlib.pyplot as plt
    n = sum(1 for c in table.columns if c.startswith("tau") and c.endswith("_limit_N_m"))
    fig, ax = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for i, (_, seg) in enumerate(table.groupby("segment")):      # one line per segment: dwells stay blank
        t = seg["t_s"].to_numpy()
        first = i == 0
        ax[0].plot(t, seg["tool_speed_m_s"], color="C0", label="tool-point speed" if first else None)
        ax[0].plot(t, seg["permissible_speed_m_s"], "--", color="C1",
                   label="permissible speed (ISO/TS 15066, m_u)" if first else None)
        ax[0].plot(t, seg["permissible_speed_other_model_m_s"], ":", color="0.5",
                   label="permissible, other collision model" if first else None)
        tau = np.abs(seg[[f"tau{j}_N_m" for j in range(1, n + 1)]].to_numpy())
        lim = seg[[f"tau{j}_limit_N_m" for j in range(1, n + 1)]].to_numpy()
        qd = np.abs(seg[[f"qd{j}_rad_s" for j in range(1, n + 1)]].to_numpy())
        wl = seg[[f"qd{j}_limit_rad_s" for j in range(1, n + 1)]].to_numpy()
        ax[1].plot(t, np.min(1 - tau / np.maximum(lim, 1e-12), axis=1), color="C0",
                   label="torque margin (worst joint)" if first else None)
        ax[1].plot(t, np.min(1 - qd / wl, axis=1), color="C2", label="motor-speed margin (worst joint)" if first else None)
        for a in ax:
            a.axvline(t[0], color="0.85", lw=0.8, zorder=0)
    ax[0].set_ylabel("speed (m/s)")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[1].set_ylim(-0.05, 1.05)
    ax[1].set_xlabel("time (s)")
    ax[1].set_ylabel("margin (-)")
    ax[1].legend(loc="upper right", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    atomic_savefig(fig, file, dpi=120)
    plt.close(fig)


def write_path_result(out, result, table, title=""):
    """Write out/path.json, out/profile.csv and out/profile.png (the folder replaced whole)."""
    result = dict(result, versions=versions())
    with output_transaction(out, owned=PATH_FILES) as stage:
        stage = Path(stage)
        atomic_write(stage / "path.json", dumps(result, indent=2, default=float))
        atomic_write(stage / "profile.csv", table.to_csv(index=False, float_format="%.9g"))
        profile_figure(stage / "profile.png", table, title)
    return Path(out)
