"""Stored evaluations: `codesign evaluate` answers an evaluation it has made before from the cache.

A warm evaluate of a new design still reads the pose data (~150 MiB at the default sample) and
makes a pass over the poses; the same evaluation asked again (a script, a notebook, a document
rerun) needs neither. The record (KIND = "evaluations") is the command's whole result, keyed by
everything that decides it: the command's options, the content of the arm's files, of the
catalogue and of the readings, the sample, the package's code, the numerical packages' versions
and the compiler with its flags (which decide the compiled library's last bits). It carries a
content hash like every cache entry: a damaged record is quarantined and the evaluation made
anew. A result with a non-finite value is never stored.
"""
from __future__ import annotations

import json

KIND = "evaluations"
# options that do not decide the result: how it is printed, whether to read the store, the handler
_NOT_IN_KEY = frozenset({"func", "json", "recompute"})


class StoredEvaluation:
    """The stored result of one evaluate command (read() -> dict or None; write(result))."""

    def __init__(self, key: str):
        self.key = key

    def read(self) -> dict | None:
        # lazy: numpy, only when a record is read
        from codesign.infra.cache import read_record
        return read_record(KIND, self.key, valid=lambda r: isinstance(r.get("M_gm_kg"), float))

    def write(self, result: dict):
        """Keep result (JSON-able; numpy numbers allowed) unless a value in it is not finite."""
        # lazy: numpy, only when a record is written
        from codesign.infra.cache import store_record
        from codesign.infra.jsonio import dumps
        nulled = []
        plain = json.loads(dumps(result, nulled))
        if not nulled:
            store_record(KIND, self.key, plain)


def stored_evaluation(args, arm, catalogue, readings, spec) -> StoredEvaluation:
    """The store of the evaluation `args` asks for (argparse namespace of `codesign evaluate`)
    of arm (ArmData), catalogue, readings (Readings) and spec (SampleSpec)."""
    # lazy: numpy and the compiler probe, not for --help
    from codesign.codegen import compiler
    from codesign.infra.cache import digest
    from codesign.infra.provenance import code_fingerprint, versions
    from codesign.metric.sampling import arm_key
    options = sorted((k, repr(v)) for k, v in vars(args).items() if k not in _NOT_IN_KEY)
    key = digest(KIND, options, arm_key(arm), catalogue.key, repr(readings), spec.key(), code_fingerprint(None),
                 versions(), compiler.compiler_identity(compiler.find_compiler()), compiler.DEFAULT_FLAGS)
    return StoredEvaluation(key)
