"""The figure of a solved design: distributions of reflected mass and speeds over the sample."""
from __future__ import annotations

import numpy as np

from codesign.infra.atomic import atomic_savefig


def distribution_figure(out, nlp, x, result):
    """Write out/distribution.png for the design at variables x of nlp."""
    # lazy: matplotlib ~0.2 s, only for figures
    import matplotlib
    matplotlib.use("Agg")
    # lazy: matplotlib.pyplot ~0.5 s, only for figures
    import matplotlib.pyplot as plt
    p = nlp.p_of_x(x)
    m = nlp.ev.masses(p)
    sp = nlp.ev.speeds(p)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    ax[0].hist(m, bins=np.linspace(0, np.quantile(m, 0.99), 120), color="0.4")
    ax[0].axvline(np.median(m), color="C3", label=f"M_gm = {np.median(m):.3f} kg")
    ax[0].set_xlabel("maximal reflected mass (kg)")
    ax[0].set_ylabel("poses per bin")
    ax[0].legend()
    vb = np.linspace(0, np.quantile(sp["v_safe"], 0.99), 120)
    ax[1].hist(sp["v_safe"], bins=vb, alpha=0.6, label="ISO safe speed")
    ax[1].hist(sp["achievable"], bins=vb, alpha=0.6, label="achievable (motor limits)")
    ax[1].set_xlabel(f"speed (m/s), {nlp.region.name}")
    ax[1].set_ylabel("poses per bin")
    ax[1].legend()
    fig.suptitle(f"{nlp.problem.name}: optimum over {nlp.sample.n} poses")
    fig.tight_layout()
    atomic_savefig(fig, out / "distribution.png", dpi=120)
    plt.close(fig)
