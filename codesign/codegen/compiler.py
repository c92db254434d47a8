"""The C compiler: which one (CC), who it is (its --version line), and the flags of each kind of
library (CODESIGN_CFLAGS). Apart from build.py so that a key naming the compiler (a stored
evaluation's, codesign.cli.stored_evaluations) is made without loading CasADi."""
from __future__ import annotations

import os
import shutil
import subprocess
from functools import lru_cache

from codesign.errors import CodesignError


class CompilerError(CodesignError):
    """No usable C compiler, or compilation failed."""


def _default_flags() -> tuple:
    """The compiler flags of every library: -O1 and the rest, or the whitespace-separated
    CODESIGN_CFLAGS (e.g. "-O3 -fPIC -shared -fopenmp -fno-math-errno"). -O1, not -O3: on the
    pose programs -O3 buys nothing and costs compile time (gen2 with a region, 115,232 poses:
    an objective and a report pass 408 ms at -O3, 411 ms at -O1, bit-identical values and
    gradients; compile and load 8.6 s against 6.4 s; AMD EPYC, load 2.2;
    `python benchmarks/bench_compile_flags.py`). The flags are part of every cache key, so
    libraries of other flags are never mixed up."""
    env = os.environ.get("CODESIGN_CFLAGS")
    if env is None:
        return ("-O1", "-fPIC", "-shared", "-fopenmp", "-fno-math-errno")
    flags = tuple(env.split())
    if not {"-fPIC", "-shared"} <= set(flags):
        raise CompilerError(f"CODESIGN_CFLAGS: expected compiler flags that include -fPIC and -shared (a shared "
                            f"library is loaded), got {env!r}")
    return flags


DEFAULT_FLAGS = _default_flags()
# A few-row function of one long expression (the [task] rows of problems/default.toml: 2 MB of C,
# called on 32 poses): compiled at -O1 in 62 s, at -Og in 10 s and at -O0 in 7 s, for 2.1, 2.0 and
# 5.5 ms per pass with the same output (AMD EPYC, load 1.7-2.5; benchmarks/bench_compile_flags.py). -Og
# unless CODESIGN_CFLAGS says otherwise: a cold solve of a [task] problem waited most of a minute
# for -O1. codegen.batch.BatchFunction adds -fopenmp (its rows shared among threads).
SERIAL_FLAGS = DEFAULT_FLAGS if "CODESIGN_CFLAGS" in os.environ else ("-Og", "-fPIC", "-shared", "-fno-math-errno")
# The per-point functions of a path (codesign.path.pointwise: the model's per-point values, their
# Jacobian and weighted Hessian in p, 0.6 to 2.1 MB of C each for the UR5e), one mapped call over the
# shipped cycle's 306 points: in CasADi's SX virtual machine 51.7, 148 and 164 ms; at -O0 8.2, 23.4
# and 32.3 ms, compiled in 1.0, 3.2 and 3.4 s; at -Og 2.4, 6.2 and 10.5 ms, compiled in 3.2, 14.4 and
# 42 s, most of it register allocation in the long bodies (-ftime-report). With the Jacobian's and the
# Hessian's bodies cut into chunk functions (codegen.split, the path's compile asks for it) and
# compiled as two units side by side, -Og built them in 6.5 and 6.9 s and ran them in 10 to 12 and
# 12.5 ms (AMD EPYC, load 0.9 to 1.3); the same output bit for bit (benchmarks/bench_compile_flags.py
# --path, benchmarks/bench_path.py --flags). -ffp-contract=off: no fused
# multiply-add where the target has one, so that the libraries' output stays the SX virtual
# machine's on every machine. Serial, so no -fopenmp. The values with their exact Jacobian of every
# input, which CasADi needs to build the cycle co-design's NLP (PATH_AD_FLAGS; the Jacobian is 280,000
# statements), stay at -O0: 13.1 s to build cut in two units, 16.2 s whole.
PATH_FLAGS = DEFAULT_FLAGS if "CODESIGN_CFLAGS" in os.environ else ("-Og", "-fPIC", "-shared", "-fno-math-errno",
                                                                   "-ffp-contract=off")
PATH_AD_FLAGS = DEFAULT_FLAGS if "CODESIGN_CFLAGS" in os.environ else ("-O0", "-fPIC", "-shared", "-fno-math-errno",
                                                                      "-ffp-contract=off")


def find_compiler() -> str:
    cc = os.environ.get("CC", "gcc")
    path = shutil.which(cc)
    if path is None:
        raise CompilerError(f"no C compiler: '{cc}' is not on PATH (set CC to a C compiler such as gcc)")
    return path


@lru_cache(maxsize=8)          # one probe per compiler and process: every cache key names it
def compiler_identity(cc: str) -> str:
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, check=True, timeout=60).stdout
    except (OSError, subprocess.SubprocessError) as exc:
        raise CompilerError(f"C compiler '{cc}' does not run: {exc} (set CC to a C compiler such as gcc)") from None
    if not out.strip():
        raise CompilerError(f"'{cc}' is not a C compiler: '{cc} --version' printed nothing "
                            f"(set CC to a C compiler such as gcc)")
    return out.splitlines()[0]
