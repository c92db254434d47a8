"""C drivers around CasADi-generated functions, assembled from the sources in codegen/c/.

The .c sources are real C (no escaping); `@F@`/`@G@` in a template stand for a generated
function's name. Every driver shares one work-buffer helper (c/cs_work.h), inlined so that
a cache entry or an exported folder holds self-contained sources.
"""
from __future__ import annotations

from functools import lru_cache
from importlib import resources

HEAD = "#include <stdlib.h>\n#include <string.h>\n#ifdef _OPENMP\n#include <omp.h>\n#endif\n"


@lru_cache(maxsize=None)
def _source(name: str) -> str:
    return resources.files("codesign.codegen").joinpath("c", name).read_text()


def driver(header: str, maps=(), programs=(), metric: bool = False, batches=(), blocks=None) -> str:
    """The driver source for a library whose generated header is `header`.h.

    maps: functions f(x) -> y to apply row by row (cs_<f>_map);
    programs: (f, g) pairs of a per-pose program f(y, c) -> o and its vector-Jacobian product
    g(y, c, w) -> w . do/dc (cs_<f>_batch, cs_<g>_wsum);
    batches: per-pose programs f(y, c) -> o without a gradient (cs_<f>_batch only);
    metric: add codesign_metric, the sample median/mean driver of `codesign codegen`;
    blocks: {name: ca.Function} of the programs and batches whose cs_<f>_batch / cs_<g>_wsum run
    simd.LANES poses a call (codesign.codegen.simd: the same values, bit for bit); the others (and
    any whose instructions simd does not write) call the generated function pose by pose."""
    blocks = dict(blocks or {})
    if blocks:
        from codesign.codegen import simd      # here: CasADi only for the libraries that have blocks
        blocks = blocks if simd.enabled() else {}
    parts = [HEAD, f'#include "{header}.h"\n', _source("cs_work.h")]
    parts += [_source("map.c.in").replace("@F@", f) for f in maps]
    lanes = []

    def one(name, kind):
        """cs_<name>_batch (kind "batch") or cs_<name>_wsum ("wsum"): over blocks if it can be."""
        if name in blocks:
            make = simd.batch_driver if kind == "batch" else simd.wsum_driver
            try:
                lanes.append(make(blocks[name], _source(f"{kind}_simd.c.in")))
                return
            except simd.Unsupported:
                pass
        parts.append(_source(f"{kind}.c.in").replace("@F@" if kind == "batch" else "@G@", name))
    for f, g in programs:
        one(f, "batch")
        one(g, "wsum")
    for f in batches:
        one(f, "batch")
    if metric:
        parts.append(_source("metric.c"))
    if lanes:                     # last: cs_lanes.h's optimisation pragma holds to the end of the file
        parts.append(simd.header(_source("cs_lanes.h")))
        parts += lanes
    return "\n".join(parts)


def block_templates() -> str:
    """The sources a block driver is made of (for a cache key that is computed before the
    functions exist: with the functions' content, they decide the driver's text)."""
    from codesign.codegen.simd import enabled, target     # here: CasADi only for the libraries that have blocks
    if not enabled():
        return "blocks off"
    return "\0".join([_source(n) for n in ("cs_lanes.h", "batch_simd.c.in", "wsum_simd.c.in")] + [target()])


def standalone(name: str) -> str:
    """The C source codegen/c/<name> of a library without generated functions (it includes no
    generated header): e.g. quantile.c, the compiled smooth quantiles."""
    return _source(name)
