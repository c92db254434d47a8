"""The typed result of a solve, in the spirit of scipy's OptimizeResult and rockit's solution.

`SolveResult` answers the questions a caller asks (`success`, `x`, `fun`, `design`,
`metrics`, `value(key)`, every start) and turns into the JSON record `result.json` holds
(`as_dict()`); `result["key"]` reads that record, so code written against the JSON works
on the object too. Writing files is codesign.solve.outputs' job, not this module's.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from codesign.solve.ipopt import converged


@dataclass
class Start:
    """One IPOPT run of a multistart (solve and calibrate alike). The record written to files
    is `record()`; `solution` (IPOPT's raw solution, for explain() and a warm start) is not in it."""
    index: int                 # 0-based position among the starts (printed and written as index + 1)
    x0: list                   # variables at the start (SI)
    status: str                # converged | infeasible | IPOPT's return status
    return_status: str         # IPOPT's own word
    objective: float | None    # in the objective's unit
    x: list                    # variables at the end (SI)
    iterations: int
    time_s: float
    constraint_violation: float
    stage: str = "full"        # full: on the full sample; presolve: on the sub-sample; middle: a presolve
                               # optimum refined on a middle sample; refine: refined on the full sample
                               # (codesign.solve.staged)
    solution: dict | None = field(default=None, repr=False, compare=False)

    def record(self) -> dict:
        """The start as JSON: `start` numbered from 1 (as starts.csv and the console) for the 0-based index."""
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "solution"}
        d["start"] = d.pop("index") + 1
        return {"start": d.pop("start"), **d}


@dataclass
class SolveResult:
    problem: str
    status: str                       # converged | infeasible | failed: ... | interrupted
    success: bool                     # True only if at least one start converged
    message: str                      # one line for a person
    objective_kind: str
    objective_sense: str              # minimise | maximise
    objective_unit: str
    x: np.ndarray | None              # best converged variables (SI), None if none converged
    fun: float | None                 # objective at x
    design: dict | None               # x by variable name
    metrics: dict | None              # exact metrics at x (codesign.metric.workspace.design_metrics)
    best_start: int | None            # numbered from 1, as starts.csv and the console
    starts: list = field(default_factory=list)
    nit: int = 0                      # IPOPT iterations of the best start
    nfev: int = 0                     # objective evaluations over all starts
    maxcv: float = 0.0                # constraint violation at x (or at the least-violating start)
    last_iterate: dict | None = None  # when nothing converged: the least-violating start's end
    solver: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)
    problem_file: str = ""
    description: str = ""
    log: str = ""                     # IPOPT's output, start by start
    explanation: dict | None = None   # active bounds and constraints with multipliers, masses (solve.explain)
    warnings: list = field(default_factory=list)   # what the design cannot do that its numbers suggest
    baseline: dict | None = None      # the arm's reference design on the same sample, compared (metric.baseline)
    region_effect: dict | None = None # what the body region leaves to the design (metric.baseline.region_effect)
    overrides: dict = field(default_factory=dict)  # what the command line changed over the problem file
    nlp: object = field(default=None, repr=False, compare=False)   # the DesignNLP (for figures); not saved

    def value(self, key: str):
        """A reported metric at the optimum by its result key (e.g. 'M_gm_kg')."""
        if self.metrics is None:
            raise ValueError(f"{self.problem}: no optimum ({self.status}); no value of {key!r}")
        return self.metrics[key]

    def warm_state(self) -> dict | None:
        """IPOPT's primal-dual solution (Start.solution) that a solve of a nearby problem of the same NLP
        layout warm-starts from (multistart.solve's `warm`: the next point of a front): the first-stage
        start of the best chain (its sub-sample optimum in a staged solve), or the start of the stage
        its solver record names (`warm_from_stage`: a staged [path] solve's full-sample refine), None
        if none converged."""
        if self.best_start is None:
            return None
        k = self.best_start - 1
        # the stage the solve names (a staged solve: codesign.solve.staged), else the first one
        stage = (self.solver or {}).get("warm_from_stage") or (
            "presolve" if any(s.stage == "presolve" for s in self.starts) else "full")
        # the last such start: a warm start that did not converge is followed by cold ones, numbered anew
        first = [s for s in self.starts if s.index == k and s.stage == stage and s.solution is not None]
        return first[-1].solution if first and converged(first[-1], acceptable=True) else None

    def as_dict(self) -> dict:
        """The JSON record written to result.json."""
        out = {"problem": self.problem, "problem_file": self.problem_file, "description": self.description,
               "objective_kind": self.objective_kind, "objective_sense": self.objective_sense,
               "objective_unit": self.objective_unit, "status": self.status, "success": self.success,
               "message": self.message, "objective": self.fun, "design": self.design, "metrics": self.metrics}
        if self.best_start is not None:
            out["best_start"] = self.best_start
        if self.last_iterate is not None:
            out["last_iterate"] = self.last_iterate
        out["nit"], out["nfev"], out["maxcv"] = self.nit, self.nfev, self.maxcv
        out["solver"] = dict(self.solver, starts=[s.record() for s in self.starts])
        out["provenance"] = self.provenance
        if self.explanation is not None:
            out["explanation"] = self.explanation
        if self.baseline is not None:
            out["baseline"] = self.baseline
        if self.region_effect is not None:
            out["region_effect"] = self.region_effect
        if self.overrides:
            out["overrides"] = self.overrides
        out["warnings"] = list(self.warnings)
        return out

    def __getitem__(self, key):
        return self.as_dict()[key]

    def __contains__(self, key):
        return key in self.as_dict()
