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
    # filled steps of np.histogram's counts: what ax.hist draws, as one artist instead of 120 bars
    # (a third of the figure's time, drawn for every solve)
    _histogram(ax[0], m, np.linspace(0, np.quantile(m, 0.99), 120), color="0.4")
    M_gm = np.median(m)
    ax[0].axvline(M_gm, color="C3", label=f"M_gm = {M_gm:.3f} kg")
    ax[0].set_xlabel("maximal reflected mass (kg)")
    ax[0].set_ylabel("poses per bin")
    ax[0].legend()
    vb = np.linspace(0, np.quantile(sp["v_safe"], 0.99), 120)
    _histogram(ax[1], sp["v_safe"], vb, alpha=0.6, label="ISO safe speed")
    _histogram(ax[1], sp["achievable"], vb, alpha=0.6, label="achievable (motor limits)")
    ax[1].set_xlabel(f"speed (m/s), {nlp.region.name}")
    ax[1].set_ylabel("poses per bin")
    ax[1].legend()
    fig.suptitle(f"{nlp.problem.name}: optimum over {nlp.sample.n} poses")
    fig.tight_layout()
    atomic_savefig(fig, out / "distribution.png", dpi=120)
    plt.close(fig)


def _histogram(ax, values, edges, **style):
    """Counts of values per bin of edges, drawn as filled steps (as ax.hist's bars)."""
    counts, _ = np.histogram(values, bins=edges)
    ax.stairs(counts, edges, fill=True, **style)
