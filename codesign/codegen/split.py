"""Cut the long straight-line bodies of CasADi's generated C into chunk functions.

CasADi writes an SX function as one C function: some thousand local doubles (a0000, a0001,
...) and a straight line of assignments to them, then the outputs. An optimising compiler's
register allocation grows faster than linearly with such a body: gcc -Og spent 44 of its 51 s
on the cycle's per-point Hessian (2.1 MB of C, 92,000 statements) in register allocation
(`-ftime-report`), so the per-point functions were compiled at -O0, three times slower to run.

`split_source` keeps every statement, in order, and moves consecutive runs of them into
functions of their own (never inlined), which pass the values that later chunks read through
one array on the stack: each chunk loads the values it reads before writing and stores the ones
that a later chunk reads. The arithmetic is the same expressions on the same doubles (a double
stored and loaded is unchanged), so the output equals the unsplit function's bit for bit, with
the flags that keep floating-point contraction off (compiler.py). A body of another shape
(another CasADi version's codegen) is left as it is.
"""
from __future__ import annotations

import re

# Chosen by hand on the cycle's per-point Jacobian (81,000 statements) at -Og in one translation unit
# (AMD EPYC, load about 1; the whole body and the package's cut: benchmarks/bench_compile_flags.py
# --path): 400-statement chunks compiled it in 7.0 to 7.9 s and ran it in 10 to 12 ms, 2,000-statement
# ones in 11.6 s and 11 ms, 8,000 in 17.5 s and 20 ms, the whole body in 16.8 s and 16.6 ms. A body's values held across a cut are stored and loaded again, which costs more than it
# saves in a body gcc handles whole in seconds: the per-point values (27,000 statements) ran in 2.4 ms
# unsplit and 6.3 ms cut, so only longer bodies are cut.
CHUNK_STATEMENTS = 400
SPLIT_ABOVE = 40_000

_HEAD = re.compile(r"^static int (casadi_f\d+)\(const casadi_real\*\* arg, casadi_real\*\* res, "
                   r"casadi_int\* iw, casadi_real\* w, int mem\) \{$")
_DECL = re.compile(r"^  casadi_real a\d+(?:, a\d+)*;$")
_ASSIGN = re.compile(r"^  (a\d+)=(.*);$")
_OUTPUT = re.compile(r"^  if \(res\[\d+\]!=0\) res\[\d+\]\[\d+\]=(a\d+);$")
_VAR = re.compile(r"\ba(\d+)\b")

# a chunk function: never inlined back into one body; not exported from the library (a part of
# another translation unit, split_units, is linked in, not looked up)
_NOINLINE = ("#if defined(__GNUC__) || defined(__clang__)\n"
             "#define CODESIGN_NOINLINE __attribute__((noinline, visibility(\"hidden\")))\n"
             "#else\n#define CODESIGN_NOINLINE\n#endif\n")
_PART_HEAD = re.compile(r"^static CODESIGN_NOINLINE void (casadi_f\d+_part\d+)\(")
_HELPER = re.compile(r"^(casadi_real|casadi_int|int|void) (casadi_\w+)\((.*)\) \{")


def _statements(lines, start):
    """(declaration end, body statements, index of the closing `return 0;`) of the function whose
    head is lines[start], or None if its body is not declarations then assignments and outputs."""
    i = start + 1
    while i < len(lines) and _DECL.match(lines[i]):
        i += 1
    body_start = i
    while i < len(lines) and lines[i] != "  return 0;":
        if not (_ASSIGN.match(lines[i]) or _OUTPUT.match(lines[i])):
            return None
        i += 1
    if i + 1 >= len(lines) or lines[i + 1] != "}":
        return None
    return body_start, lines[body_start:i], i


def _uses(stmt):
    """(variables read, variable written or None) of one statement, by name (a0012)."""
    m = _ASSIGN.match(stmt)
    if m:
        return ["a" + v for v in _VAR.findall(m.group(2))], m.group(1)
    return [_OUTPUT.match(stmt).group(1)], None


def _chunked(name, body, size):
    """The chunk functions and the new body (lines) of function `name`'s statements."""
    chunks = [body[k:k + size] for k in range(0, len(body), size)]
    reads, writes, used = [], [], []
    for chunk in chunks:
        r, w, u = [], set(), set()
        for stmt in chunk:
            rd, wr = _uses(stmt)
            r.extend(v for v in rd if v not in w and v not in r)
            u.update(rd)
            if wr is not None:
                w.add(wr)
                u.add(wr)
        reads.append(r)
        writes.append(w)
        used.append(u)
    # live after chunk k: read by a later chunk before that chunk (or one between) writes it
    live_after = [set() for _ in chunks]
    live = set()
    for k in range(len(chunks) - 1, -1, -1):
        live_after[k] = set(live)
        live = set(reads[k]) | (live - writes[k])
    slot = {v: int(v[1:]) for u in used for v in u}        # a0012 lives in s[12] between chunks
    out, calls = [], []
    for k, chunk in enumerate(chunks):
        part = f"{name}_part{k}"
        calls.append(f"  {part}(arg, res, s);")
        names = sorted(used[k], key=slot.get)
        out.append(f"static CODESIGN_NOINLINE void {part}(const casadi_real** arg, casadi_real** res, casadi_real* s) {{")
        for j in range(0, len(names), 12):
            out.append("  casadi_real " + ", ".join(names[j:j + 12]) + ";")
        out.extend(f"  {v}=s[{slot[v]}];" for v in reads[k])
        out.extend(chunk)
        out.extend(f"  s[{slot[v]}]={v};" for v in sorted(writes[k] & live_after[k], key=slot.get))
        out.append("}")
        out.append("")
    return out, [f"  casadi_real s[{1 + max(slot.values())}];"] + calls


def split_source(src: str, size: int = CHUNK_STATEMENTS, above: int = SPLIT_ABOVE) -> str:
    """src with each generated function of more than `above` statements cut into chunks of
    `size` statements (see the module docstring); src itself when there is none."""
    lines = src.split("\n")
    out, i, changed = [], 0, False
    while i < len(lines):
        m = _HEAD.match(lines[i])
        parsed = _statements(lines, i) if m else None
        if parsed is None or len(parsed[1]) <= max(above, size):
            out.append(lines[i])
            i += 1
            continue
        _, body, ret = parsed
        chunks, new_body = _chunked(m.group(1), body, size)
        if not changed:
            out.append(_NOINLINE)
            changed = True
        out.extend(chunks)
        out.append(lines[i])
        out.extend(new_body)
        out.extend(lines[ret:ret + 2])       # return 0; }
        i = ret + 2
    return "\n".join(out) if changed else src


def split_units(src: str, units: int, size: int = CHUNK_STATEMENTS, above: int = SPLIT_ABOVE) -> list[str]:
    """split_source(src) as C translation units to compile side by side and link into one library:
    the first is the whole file but the chunk functions, which it declares; `units` more share the
    chunks out, each after the file's preprocessor lines and the declarations of its helper
    functions (casadi_sq, ...). [cut source] alone when nothing is cut, or when a chunk calls a
    function (or reads an array) of the file that the others could not reach."""
    cut = split_source(src, size, above)
    if cut == src or units < 1:
        return [cut]
    lines = cut.split("\n")
    first_def = next(i for i, ln in enumerate(lines) if ln.startswith(("static ", "CASADI_SYMBOL_EXPORT")))
    head = lines[:first_def]
    helpers = [m for m in map(_HELPER.match, head) if m]
    prelude = [ln for ln in head if ln.lstrip().startswith("#")]
    prelude += [f"{m.group(1)} {m.group(2)}({m.group(3)});" for m in helpers]
    # the chunk functions: each from its head to its closing brace
    parts, main, i = [], [], 0
    while i < len(lines):
        m = _PART_HEAD.match(lines[i])
        if m is None:
            main.append(lines[i])
            i += 1
            continue
        j = lines.index("}", i)
        body = lines[i:j + 1]
        body[0] = body[0][len("static "):]
        parts.append(body)
        main.append(body[0].rstrip(" {") + ";")          # its declaration where it stood
        i = j + 1
    # every function a chunk calls by a casadi_ name must be a helper declared in the prelude (not a
    # static one, which another unit cannot call), and no statement reads one of the file's arrays
    declared = {m.group(2) for m in helpers}
    used = {name for body in parts for ln in body[1:] for name in re.findall(r"\b(casadi_\w+)\s*[(\[]", ln)}
    if not used <= declared:
        return [cut]
    units = min(units, len(parts))
    per = -(-len(parts) // units)
    out = ["\n".join(main)]
    for k in range(units):
        chunk_lines = [ln for body in parts[k * per:(k + 1) * per] for ln in body + [""]]
        out.append("\n".join(prelude + [_NOINLINE] + chunk_lines))
    return out
