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


def driver(header: str, maps=(), programs=(), metric: bool = False, batches=()) -> str:
    """The driver source for a library whose generated header is `header`.h.

    maps: functions f(x) -> y to apply row by row (cs_<f>_map);
    programs: (f, g) pairs of a per-pose program f(y, c) -> o and its vector-Jacobian product
    g(y, c, w) -> w . do/dc (cs_<f>_batch, cs_<g>_wsum);
    batches: per-pose programs f(y, c) -> o without a gradient (cs_<f>_batch only);
    metric: add codesign_metric, the sample median/mean driver of `codesign codegen`."""
    parts = [HEAD, f'#include "{header}.h"\n', _source("cs_work.h")]
    parts += [_source("map.c.in").replace("@F@", f) for f in maps]
    parts += [_source("batch.c.in").replace("@F@", f) + _source("wsum.c.in").replace("@G@", g) for f, g in programs]
    parts += [_source("batch.c.in").replace("@F@", f) for f in batches]
    if metric:
        parts.append(_source("metric.c"))
    return "\n".join(parts)


def standalone(name: str) -> str:
    """The C source codegen/c/<name> of a library without generated functions (it includes no
    generated header): e.g. quantile.c, the compiled smooth quantiles."""
    return _source(name)
