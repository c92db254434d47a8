"""A per-pose CasADi SX function as C that evaluates LANES poses at once (lanes of a block).

CasADi generates one pose per call: straight-line scalar code, which the compiler cannot
spread over the vector unit. block_source writes the same instructions (Function.instruction_*)
as loops over the lanes that the compiler vectorises (codegen/c/cs_lanes.h: -O1 with the loop
vectoriser, no FP-trap semantics, no FMA contraction and no fast-math, so every lane is the
scalar code's IEEE operation and the values are the scalar library's bit for bit): each run of
arithmetic one loop whose work variables are locals (registers to the vectoriser), a work slot a
row w[slot * LANES + lane] only where a value crosses into a later loop. Transcendental functions
(cos, acos, pow, exp, ...) are the C library's own, in scalar loops over the lanes between the
vectorised ones, for the same reason: a vector math library would round differently.

The block function: cs_<name>_blk(Yt, c, Wt, Ot, w): Yt[k * LANES + b] is input 0's entry k
at lane b, c input 1 (one vector, shared by the lanes), Wt input 2 laid out as Yt (or NULL),
Ot[j * LANES + b] output 0's entry j, w the work rows (block_source's count * LANES doubles).
"""
from __future__ import annotations

import functools
import math
import os

import casadi as ca

LANES = 4
# instructions per loop at most (a loop's compile time grows faster than its length)
STRETCH = 1000

_BINARY = {ca.OP_ADD: "{a}+{b}", ca.OP_SUB: "{a}-{b}", ca.OP_MUL: "{a}*{b}", ca.OP_DIV: "{a}/{b}",
           ca.OP_LT: "(double)({a}<{b})", ca.OP_LE: "(double)({a}<={b})", ca.OP_EQ: "(double)({a}=={b})",
           ca.OP_NE: "(double)({a}!={b})", ca.OP_AND: "(double)({a}&&{b})", ca.OP_OR: "(double)({a}||{b})",
           ca.OP_IF_ELSE_ZERO: "({a}?{b}:0.)",
           # glibc's fmax/fmin, as expressions the vectoriser takes: a NaN loses to a number
           ca.OP_FMAX: "(({a}>={b}||{b}!={b})?{a}:{b})", ca.OP_FMIN: "(({a}<={b}||{b}!={b})?{a}:{b})",
           ca.OP_COPYSIGN: "copysign({a},{b})"}
_UNARY = {ca.OP_ASSIGN: "{a}", ca.OP_NEG: "(-{a})", ca.OP_SQ: "{a}*{a}", ca.OP_TWICE: "2.*{a}",
          ca.OP_INV: "1./{a}", ca.OP_SQRT: "sqrt({a})", ca.OP_FABS: "fabs({a})", ca.OP_NOT: "(double)(!{a})",
          ca.OP_SIGN: "({a}<0.?-1.:({a}>0.?1.:{a}))"}
# the C library's functions: each in a scalar loop of its own (bit-identical to the scalar code)
_LIBM_UNARY = {ca.OP_EXP: "exp", ca.OP_LOG: "log", ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_TAN: "tan",
               ca.OP_ASIN: "asin", ca.OP_ACOS: "acos", ca.OP_ATAN: "atan", ca.OP_FLOOR: "floor",
               ca.OP_CEIL: "ceil", ca.OP_ERF: "erf", ca.OP_SINH: "sinh", ca.OP_COSH: "cosh", ca.OP_TANH: "tanh",
               ca.OP_ASINH: "asinh", ca.OP_ACOSH: "acosh", ca.OP_ATANH: "atanh"}
_LIBM_BINARY = {ca.OP_POW: "pow", ca.OP_CONSTPOW: "pow", ca.OP_ATAN2: "atan2", ca.OP_FMOD: "fmod"}


def enabled() -> bool:
    """False if the environment sets CODESIGN_BLOCKS=0: every program then calls its generated
    function pose by pose (the values are the same; benchmarks/bench_blocks.py compares the two)."""
    return os.environ.get("CODESIGN_BLOCKS", "1").strip() != "0"


class Unsupported(ValueError):
    """The function has an instruction block_source does not write (the scalar driver serves it)."""


def _constant(v: float) -> str:
    """A double constant as C (repr round-trips a finite double exactly; math.h names the rest)."""
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    return repr(v)


def _instructions(f: ca.Function):
    """(vector?, C expression with {0}, {1} for the operands' slots, operand slots, result slot or
    None, output entry or None) per instruction of f; Unsupported for one it does not write."""
    for k in range(f.n_instructions()):
        op, out, ins = f.instruction_id(k), f.instruction_output(k), f.instruction_input(k)
        if op == ca.OP_CONST:
            yield True, _constant(float(f.instruction_constant(k))), (), out[0], None
        elif op == ca.OP_INPUT:
            i, nz = ins
            yield True, {0: f"Yt[{nz * LANES}+b]", 1: f"c[{nz}]", 2: f"Wt[{nz * LANES}+b]"}[i], (), out[0], None
        elif op == ca.OP_OUTPUT:
            yield True, "{0}", (ins[0],), None, out[1]
        elif op in _BINARY:
            yield True, _BINARY[op].format(a="{0}", b="{1}"), tuple(ins[:2]), out[0], None
        elif op in _UNARY:
            yield True, _UNARY[op].format(a="{0}"), (ins[0],), out[0], None
        elif op in _LIBM_UNARY:
            yield False, f"{_LIBM_UNARY[op]}({{0}})", (ins[0],), out[0], None
        elif op in _LIBM_BINARY:
            yield False, f"{_LIBM_BINARY[op]}({{0}},{{1}})", tuple(ins[:2]), out[0], None
        else:
            raise Unsupported(f"{f.name()}: instruction {op} at {k}")


def block_source(f: ca.Function) -> tuple[str, int]:
    """(body of f's block function cs_<f>_blk, its work rows) for the SX function f (inputs: y, c and
    optionally w; one output). Raises Unsupported for an MX function, a call, or an instruction it does not know.

    The instructions are cut into stretches: runs of arithmetic (a loop over the lanes whose work
    variables are locals, so the vectoriser sees registers, not memory) and runs of the C library's
    functions (a scalar loop over the lanes). A work slot is a row w[slot][lane] only where a
    value crosses from one stretch to a later one."""
    if not f.is_a("SXFunction"):
        raise Unsupported(f"{f.name()}: not an SX function")
    if f.n_out() != 1 or not 2 <= f.n_in() <= 3 or not dense(f):
        raise Unsupported(f"{f.name()}: expected dense vector inputs (y, c[, w]) and one dense output")
    stretches = []
    for ins in _instructions(f):
        if not stretches or stretches[-1][0] != ins[0] or len(stretches[-1][1]) >= STRETCH:
            stretches.append((ins[0], []))
        stretches[-1][1].append(ins[1:])
    # live_in[s]: the slots stretch s reads before it writes them (set by an earlier stretch)
    live_in, written = [], []
    for vec, instrs in stretches:
        seen, need = set(), set()
        for _, args, res, _ in instrs:
            need.update(a for a in args if a not in seen)
            if res is not None:
                seen.add(res)
        live_in.append(need)
        written.append(seen)
    body, rows = [], {0}          # rows: every slot that is a row of w (the buffer's size)
    for s, (vec, instrs) in enumerate(stretches):
        later = set().union(*live_in[s + 1:]) if s + 1 < len(stretches) else set()
        # a vector stretch loads its live-in slots and stores what a later stretch reads; a C
        # library stretch reads and writes its slots in w directly
        rows |= (live_in[s] | (written[s] & later)) if vec else (live_in[s] | written[s])
        if vec:
            local = sorted(written[s] | live_in[s])
            lines = [f"double {', '.join(f'a{j}' for j in local[i:i + 16])};" for i in range(0, len(local), 16)]
            lines += [f"a{j}=w[{j * LANES}+b];" for j in sorted(live_in[s])]

            def slot(j):
                return f"a{j}"
        else:
            lines = []

            def slot(j):
                return f"w[{j * LANES}+b]"
        for expr, args, res, out in instrs:
            value = expr.format(*(slot(a) for a in args))
            lines.append(f"Ot[{out * LANES}+b]={value};" if out is not None else f"{slot(res)}={value};")
        if vec:
            lines += [f"w[{j * LANES}+b]=a{j};" for j in sorted(written[s] & later)]
        body.append(("  CS_SIMD\n" if vec else "") + "  for (int b = 0; b < CS_LANES; ++b) {")
        body.extend("    " + ln for ln in lines)
        body.append("  }")
    return "\n".join(body), 1 + max(rows)


def _definitions(f: ca.Function) -> tuple[str, int]:
    """(cs_<f>_blk, work rows)."""
    body, n_work = block_source(f)
    return (f"/* {f.name()} at CS_LANES poses a call (codesign.codegen.simd) */\n"
            f"static void cs_{f.name()}_blk(const double* restrict Yt, const double* restrict c, "
            f"const double* restrict Wt, double* restrict Ot, double* restrict w) {{\n  (void)Wt;\n{body}\n}}\n"), n_work


@functools.lru_cache(maxsize=None)
def target() -> str:
    """The vector extension the block functions are compiled for: "avx2" on an x86-64 Linux
    machine whose CPU has it (/proc/cpuinfo), else "" (the compiler's default: SSE2 on x86-64).
    Part of the evaluators' cache key, so a cache shared with a machine without AVX2 is never
    handed a library it cannot run. Read once a process (every evaluator's cache key asks)."""
    import platform      # here: only when a driver with blocks is written
    if platform.machine() not in ("x86_64", "AMD64"):
        return ""
    try:
        with open("/proc/cpuinfo") as fh:
            flags = next((ln for ln in fh if ln.startswith("flags")), "")
    except OSError:
        return ""
    return "avx2" if " avx2" in flags else ""


def header(template: str) -> str:
    """codegen/c/cs_lanes.h (template) for this machine's target()."""
    t = target()
    return (template.replace("@LANES@", str(LANES))
            .replace("@TARGET@", f'#pragma GCC target ("{t}")' if t else "")
            .replace("@TARGET_NOTE@", f"here {t}" if t else "here the compiler's default"))


def batch_driver(f: ca.Function, template: str) -> str:
    """cs_<f>_batch over blocks (template: codegen/c/batch_simd.c.in) with f's block functions."""
    defs, n_work = _definitions(f)
    return defs + (template.replace("@F@", f.name()).replace("@NY@", str(f.nnz_in(0)))
                   .replace("@NO@", str(f.nnz_out(0))).replace("@NW@", str(n_work)))


def wsum_driver(g: ca.Function, template: str) -> str:
    """cs_<g>_wsum over blocks (template: codegen/c/wsum_simd.c.in) with g's block functions;
    g(y, c, w) -> w . do/dc."""
    defs, n_work = _definitions(g)
    return defs + (template.replace("@G@", g.name()).replace("@NY@", str(g.nnz_in(0)))
                   .replace("@NWT@", str(g.nnz_in(2))).replace("@NO@", str(g.nnz_out(0)))
                   .replace("@NW@", str(n_work)))


def dense(f: ca.Function) -> bool:
    """True if every input and the output of f are dense column vectors (the block layout's)."""
    sps = [f.sparsity_in(i) for i in range(f.n_in())] + [f.sparsity_out(0)]
    return all(sp.is_dense() and sp.size2() == 1 for sp in sps)
