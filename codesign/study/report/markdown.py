"""Markdown tables of DataFrames for the results page."""
from __future__ import annotations

import numpy as np

from codesign.study.report.grids import LABEL

PCT = lambda v: f"{100 * v:.2f}"            # noqa: E731
PCT1 = lambda v: f"{100 * v:.1f}"           # noqa: E731
# R_100:1,HD and the other improvement factors M_gm,ref / M_gm (paper Eq 54: "~2X")
FACTOR = lambda v: f"{v:.2f}×"            # noqa: E731


def _fmt(v, f):
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return ""
    if callable(f):
        return f(v)
    if f is None:
        return str(v)
    return format(v, f)


def md_table(df, cols=None, formats=None, headers=None):
    """A markdown table of df (cols: columns; formats: column -> format spec or callable;
    technology columns show their label unless formatted otherwise)."""
    cols = cols or list(df.columns)
    formats = formats or {}
    headers = headers or {}
    lines = ["| " + " | ".join(headers.get(c, c).replace("|", "\\|") for c in cols) + " |",
             "|" + "|".join("---" for _ in cols) + "|"]
    for _, r in df.iterrows():
        lines.append("| " + " | ".join(_fmt(r[c], formats.get(c, LABEL.get if c == "technology" else None))
                                       .replace("|", "\\|") for c in cols) + " |")
    return "\n".join(lines)
