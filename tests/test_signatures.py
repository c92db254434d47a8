"""Small parameter lists (issue 18, item 6): no function of codesign/ takes more than
MAX_PARAMETERS named parameters (positional and keyword-only, not self or cls; **fields of a
parameter object's keywords not counted). A function that needs more takes a small frozen
dataclass (codesign.records.design_point, codesign.solve.ipopt.StartOutput, ...). Read with
`ast`: nothing is imported."""
from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / "codesign"
MAX_PARAMETERS = 8


def named_parameters(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> list:
    a = fn.args
    return [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs if x.arg not in ("self", "cls")]


def long_signatures(tree: ast.AST, where: str, limit: int = MAX_PARAMETERS) -> list:
    return [f"{where}:{n.lineno} {n.name}() takes {len(named_parameters(n))} parameters"
            for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
            and len(named_parameters(n)) > limit]


def test_the_check_counts_positional_and_keyword_only_parameters():
    src = ("class C:\n    def m(self, a, b, /, c, *, d, e=1, **kw): pass\n"
           "def f(a, b, c, d, e, f, g, h, i): pass\n")
    tree = ast.parse(src)
    found = long_signatures(tree, "x.py")
    assert found == ["x.py:3 f() takes 9 parameters"]
    assert sorted(long_signatures(tree, "x.py", limit=4)) == ["x.py:2 m() takes 5 parameters", "x.py:3 f() takes 9 parameters"]


def test_no_function_takes_a_long_parameter_list():
    found = []
    for path in sorted(PKG.rglob("*.py")):
        found += long_signatures(ast.parse(path.read_text()), str(path.relative_to(PKG.parent)))
    assert not found, "give these a parameter object:\n  " + "\n  ".join(found)
