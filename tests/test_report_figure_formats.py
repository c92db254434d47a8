"""A report figure's PNG and PDF: both written, with the same layout (the PDF is not laid out anew)."""
import numpy as np

import codesign.study.report.context as context
from codesign.metric.sampling import SampleSpec
from codesign.study.report.context import ReportContext
from codesign.study.report.grids import ReportGrid
from codesign.study.report.style import plt, styled


def test_png_and_pdf_have_the_same_layout(tmp_path, monkeypatch):
    boxes = []
    save = context.atomic_savefig

    def recording(fig, path, **kw):
        save(fig, path, **kw)
        boxes.append(np.array([ax.get_position().bounds for ax in fig.axes]))
    monkeypatch.setattr(context, "atomic_savefig", recording)
    ctx = ReportContext(tmp_path / "out", SampleSpec(n_raw=3000), ReportGrid(), None, 1, False, {})

    @styled                         # the report's style: constrained layout
    def draw(ctx):
        fig, axs = plt().subplots(1, 3, figsize=(11, 3.4))
        for ax in axs:
            ax.set_xscale("log")
            ax.plot([5, 50, 200], [3.0, 2.0, 4.0])
            ax.set_xlabel("global gearing ratio i (-)")
            ax.set_ylabel("$M_{gm}$ (kg)")
            ax.set_title("a panel's title, long enough to shape the margins")
        ctx.figure("layout", fig, "a caption")
    draw(ctx)
    png, pdf = (tmp_path / "out" / "figures" / f"layout.{ext}" for ext in ("png", "pdf"))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and pdf.read_bytes()[:5] == b"%PDF-"
    assert len(boxes) == 2
    # laid out by the first save: the panels stand where constrained layout put them (not the
    # figure's initial grid) and the PDF shows them there too (laid out anew they move by ~0.007)
    assert np.abs(boxes[0][:, 0] - np.array([0.125, 0.398, 0.671])).max() > 1e-3
    assert np.array_equal(boxes[0], boxes[1])
    assert ctx.figures == {"layout": "a caption"}


def test_cell_medians_are_scipys_binned_medians():
    """The distribution map's per-cell medians against scipy.stats.binned_statistic_2d (the baseline):
    empty cells NaN, points on the upper edge in the last cell, points outside the range in none."""
    from scipy.stats import binned_statistic_2d
    from codesign.study.report.distribution import cell_medians
    rng = np.random.default_rng(3)
    x, y = rng.uniform(-200, 200, 20000), rng.uniform(-150, 180, 20000)
    x[:5], y[:5] = 180.0, 180.0                        # on the upper edges
    v = rng.lognormal(size=x.size)
    ref, ex, ey, _ = binned_statistic_2d(x, y, v, "median", bins=12, range=[[-180, 180], [-180, 180]])
    got, gx, gy = cell_medians(x, y, v, bins=12, lo=-180.0, hi=180.0)
    assert np.array_equal(np.isnan(got), np.isnan(ref)) and np.isnan(ref).any()
    assert np.allclose(got[~np.isnan(ref)], ref[~np.isnan(ref)], rtol=0, atol=1e-12)
    assert np.allclose(gx, ex) and np.allclose(gy, ey)
