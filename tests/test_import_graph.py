"""The import graph of codesign/: no cycles between modules and the stage layering that
docs/architecture.md states. The graph is read with `ast` (no import runs), counting every
import, at the top of a module or inside a function: a function-level import hides a cycle
from Python, not from this test. A function-level import is deliberate or it is a mistake:
each one says why it is there (a comment on its line, or on the line above its block of
consecutive imports: "# lazy: pandas ~0.5 s", "# here: X imports this module"), and none
imports a light stdlib module (LIGHT_STDLIB), which belongs at the top."""
from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / "codesign"

# stage -> the stages it may import (docs/architecture.md, "Dependencies")
ALLOWED = {
    "errors": set(),
    "infra": {"errors", "codesign"},                       # codesign: the package's __version__
    "records": {"errors", "infra"},
    "model": {"errors", "infra", "records"},
    "codegen": {"errors", "infra", "model", "path"},         # path: `codesign codegen` of a [path]
    "metric": {"errors", "infra", "records", "model", "codegen"},
    "path": {"errors", "infra", "records", "model", "codegen", "solve", "cli"},
    "problem": {"errors", "infra", "records", "model", "metric", "path"},
    "solve": {"errors", "infra", "records", "model", "metric", "path", "problem", "codegen"},
    "calibrate": {"errors", "infra", "records", "model", "metric", "problem", "solve"},
    "study": {"errors", "infra", "records", "model", "metric", "codegen", "path", "problem", "solve"},
    "cli": None,                                            # the commands: anything
    "codesign": {"errors"},                                 # the package's lazy public names
}


# stdlib modules too light to be worth a function-level import (issue 18, item 4)
LIGHT_STDLIB = {"dataclasses", "json", "os", "re", "time", "math", "pathlib", "sys", "subprocess", "textwrap",
                "hashlib", "itertools"}


def _modules() -> dict:
    out = {}
    for p in PKG.rglob("*.py"):
        parts = list(p.relative_to(PKG.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _targets(mod: str, is_pkg: bool, node, mods) -> list:
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        if node.level:
            base = mod.split(".") if is_pkg else mod.split(".")[:-1]
            base = base[:len(base) - node.level + 1]
            pre = ".".join(base + ([node.module] if node.module else []))
        else:
            pre = node.module or ""
        subs = [f"{pre}.{a.name}" for a in node.names if f"{pre}.{a.name}" in mods]
        names = subs + ([pre] if len(subs) < len(node.names) else [])
    out = []
    for n in names:
        while n and n not in mods:
            n = n.rpartition(".")[0]
        if n.startswith("codesign"):
            out.append(n)
    return out


def import_graph() -> dict:
    """module -> the codesign modules it imports (anywhere in its body)."""
    mods = _modules()
    graph = {m: set() for m in mods}
    for m, p in mods.items():
        for node in ast.walk(ast.parse(p.read_text(), str(p))):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                graph[m].update(t for t in _targets(m, p.name == "__init__.py", node, mods) if t != m)
    return graph


def cycles(graph) -> list:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = set()
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.add(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(comp)
    return out


def _stage(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else "codesign"


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [{"a", "b", "c"}]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_inside_the_package():
    found = cycles(import_graph())
    assert found == [], f"import cycles: {[sorted(c) for c in found]}"


def test_the_stages_import_only_the_stages_before_them():
    bad = sorted(f"{m} imports {t}" for m, ts in import_graph().items() for t in ts
                 if _stage(m) != _stage(t) and ALLOWED[_stage(m)] is not None
                 and _stage(t) not in ALLOWED[_stage(m)])
    assert bad == [], "\n".join(bad)


def test_every_stage_is_declared():
    assert {_stage(m) for m in import_graph()} <= set(ALLOWED)


def function_imports(tree) -> list:
    """The Import/ImportFrom nodes inside a function (at any depth), in source order."""
    found = []

    def visit(node, in_function):
        for ch in ast.iter_child_nodes(node):
            if in_function and isinstance(ch, (ast.Import, ast.ImportFrom)):
                found.append(ch)
            visit(ch, in_function or isinstance(ch, (ast.FunctionDef, ast.AsyncFunctionDef)))
    visit(tree, False)
    return sorted(found, key=lambda n: n.lineno)


def _has_comment(line: str) -> bool:
    code, hash_, text = line.partition("#")      # an import line holds no string with a '#'
    return bool(hash_) and bool(text.strip())


def unexplained_imports(source: str) -> list:
    """Line numbers of the function-level imports of `source` with no reason: no comment on
    the import's own lines and none on the line directly above its block of consecutive imports."""
    lines = source.splitlines()
    bad, block_ok, prev_end = [], False, None
    for n in function_imports(ast.parse(source)):
        if n.lineno != (prev_end or 0) + 1:     # a new block: is the line above it a comment?
            block_ok = n.lineno >= 2 and lines[n.lineno - 2].strip().startswith("#") \
                and _has_comment(lines[n.lineno - 2])
        own = any(_has_comment(lines[i - 1]) for i in range(n.lineno, n.end_lineno + 1))
        if not (own or block_ok):
            bad.append(n.lineno)
        prev_end = n.end_lineno
    return bad


def light_stdlib_imports(source: str) -> list:
    """Line numbers of the function-level imports of a LIGHT_STDLIB module in `source`."""
    out = []
    for n in function_imports(ast.parse(source)):
        names = [a.name for a in n.names] if isinstance(n, ast.Import) else [n.module or ""]
        if not getattr(n, "level", 0) and any(m.split(".")[0] in LIGHT_STDLIB for m in names):
            out.append(n.lineno)
    return out


def test_the_checks_find_unexplained_and_light_imports():
    src = (
        "import json\n"                                      # module level: not counted
        "def f():\n"
        "    import numpy as np\n"                           # 3: no reason
        "    # lazy: scipy ~1 s\n"
        "    import scipy\n"                                 # 5, 6: one comment for the block
        "    from scipy import stats\n"
        "    x = 1\n"
        "    import pandas as pd  # lazy: pandas ~0.5 s\n"   # 8: its own comment
        "    from pandas import (DataFrame,\n"               # 9: a new block, no reason
        "                        Series)\n"
        "    import os\n"                                    # 11: light stdlib (and no reason)
        "    from os import path  #\n"                       # 12: an empty comment is no reason
        "    return np, scipy, stats, x, pd, DataFrame, Series, os, path\n")
    assert unexplained_imports(src) == [3, 9, 11, 12]
    assert light_stdlib_imports(src) == [11, 12]


def test_every_function_level_import_says_why():
    bad = [f"{p.relative_to(PKG.parent)}:{line}" for p in sorted(PKG.rglob("*.py"))
           for line in unexplained_imports(p.read_text())]
    assert bad == [], ("function-level imports without a reason comment (\"# lazy: ...\" or \"# here: ...\" on the "
                       "line or above the block; or move them to the top):\n" + "\n".join(bad))


def test_no_function_level_import_of_a_light_stdlib_module():
    bad = [f"{p.relative_to(PKG.parent)}:{line}" for p in sorted(PKG.rglob("*.py"))
           for line in light_stdlib_imports(p.read_text())]
    assert bad == [], "light stdlib modules imported inside a function (import them at the top):\n" + "\n".join(bad)
