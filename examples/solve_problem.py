"""Solve a declared design problem and read its typed result.

Run: python examples/solve_problem.py [PROBLEM] [OUT_DIR]   (default: problems/default.toml)
"""
import dataclasses
import sys
import tempfile
from pathlib import Path

import codesign

here = Path(__file__).resolve().parent
path = sys.argv[1] if len(sys.argv) > 1 else here.parent / "problems" / "default.toml"
problem = codesign.load_problem(path)
# A reduced sample for the example; drop this line for the problem's own sample.
problem = dataclasses.replace(problem, sample=codesign.SampleSpec(n_raw=4000))
result = codesign.solve(problem, progress=lambda line: None)
print(f"{result.problem}: {result.status} ({result.message})")
if result.success:
    print(f"  {result.objective_kind} = {result.fun:.4f} {result.objective_unit} at {result.design}")
    print(f"  M_gm {result.value('M_gm_kg'):.3f} kg, {result.nit} iterations, {result.nfev} evaluations")
out = sys.argv[2] if len(sys.argv) > 2 else tempfile.mkdtemp(prefix="codesign-solve-")
codesign.write_result(result, out)
print(f"  files in {out}: {', '.join(sorted(p.name for p in Path(out).iterdir()))}")
