"""Files of a solve: result.json, design.csv, starts.csv, solve.log and distribution.png."""
from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from codesign.infra.atomic import atomic_write
from codesign.infra.jsonio import dumps
from codesign.solve.result import SolveResult

OUTPUT_FILES = ("result.json", "design.csv", "starts.csv", "solve.log", "distribution.png")


def _csv(rows) -> str:
    buf = io.StringIO()
    csv.writer(buf).writerows(rows)
    return buf.getvalue()


def _start_header(names):
    return (["start", "status", "objective", "iterations", "time_s", "constraint_violation"]
            + [f"x0_{n}" for n in names] + [f"x_{n}" for n in names] + ["stage"])


def _start_row(s):
    return ([s.index + 1, s.status, s.objective, s.iterations, f"{s.time_s:.3f}", s.constraint_violation]
            + s.x0 + s.x + [s.stage])


def append_start(out_dir, start, names, log_text=""):
    """Append one finished start to out_dir/starts.csv (header first if new) and its IPOPT
    output to out_dir/solve.log, so both grow while a solve runs; write_result rewrites
    them whole at the end."""
    out = Path(out_dir)
    path = out / "starts.csv"
    rows = ([] if path.exists() else [_start_header(names)]) + [_start_row(start)]
    with open(path, "a", newline="") as fh:
        fh.write(_csv(rows))
    if log_text:
        with open(out / "solve.log", "a") as fh:
            fh.write(log_text + "\n")


def write_result(result: SolveResult, out_dir, nlp=None, figure=True):
    """Write the result's files into out_dir (created). The figure needs the NLP (its sample
    and evaluator: result.nlp unless given); without it, or with figure=False, it is skipped. Files of an
    earlier run that this run does not produce are removed, so a folder never mixes two runs."""
    nlp = nlp if nlp is not None else result.nlp
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name in OUTPUT_FILES:
        (out / name).unlink(missing_ok=True)
    atomic_write(out / "result.json", dumps(result.as_dict(), indent=2, default=float))
    units = {v.name: v.unit for v in nlp.problem.variables} if nlp is not None else {}
    rows = [["variable", "value", "unit"]]
    for name, val in (result.design or {}).items():
        for k, a in enumerate(val if isinstance(val, list) else [val]):
            rows.append([name if not isinstance(val, list) else f"{name}[{k + 1}]", repr(float(a)), units.get(name, "")])
    atomic_write(out / "design.csv", _csv(rows))
    names = nlp.names if nlp is not None else [f"x{k}" for k in range(len(result.starts[0].x))] if result.starts else []
    rows = [_start_header(names)] + [_start_row(s) for s in result.starts]
    atomic_write(out / "starts.csv", _csv(rows))
    atomic_write(out / "solve.log", result.log)
    if figure and result.success and nlp is not None:
        # here: solve.figures imports solve.outputs (a cycle)
        from codesign.solve.figures import distribution_figure
        distribution_figure(out, nlp, np.asarray(result.x), result.as_dict())
