"""C code generation of CasADi functions, compilation with the system compiler, and a cache.

`build_library` writes the CasADi-generated C source of some functions, plus an
optional driver (batched loops over poses, OpenMP-parallel), into one directory and
compiles a shared library. Compiled artefacts live under a cache key that hashes the
generated source, the driver, the compiler's identity and the flags, so a changed
model, option or flag can never reuse a stale artefact.
"""
from __future__ import annotations

import ctypes
import hashlib
import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from codesign.errors import CodesignError
from codesign.infra.cache import cache_root

DEFAULT_FLAGS = ("-O3", "-fPIC", "-shared", "-fopenmp", "-fno-math-errno")


class CompilerError(CodesignError):
    """No usable C compiler, or compilation failed."""


def find_compiler() -> str:
    cc = os.environ.get("CC", "gcc")
    path = shutil.which(cc)
    if path is None:
        raise CompilerError(f"no C compiler: '{cc}' is not on PATH (set CC to a C compiler such as gcc)")
    return path


def compiler_identity(cc: str) -> str:
    try:
        return subprocess.run([cc, "--version"], capture_output=True, text=True, check=True).stdout.splitlines()[0]
    except (OSError, subprocess.CalledProcessError) as exc:
        raise CompilerError(f"C compiler '{cc}' does not run: {exc}") from None


def generate_source(functions, name: str) -> tuple[str, str]:
    """CasADi C source and header (text) of `functions`, as one translation unit."""
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": True})
        for f in functions:
            cg.add(f)
        cg.generate(tmp + os.sep)
        return (Path(tmp, f"{name}.c").read_text(), Path(tmp, f"{name}.h").read_text())


def _manifest_key(manifest: Path):
    """The key recorded in a cache entry's manifest, or None if absent or unreadable."""
    try:
        return json.loads(manifest.read_text()).get("key")
    except (OSError, ValueError, AttributeError):
        return None


def build_library(functions, name: str, driver: str = "", flags=DEFAULT_FLAGS, out_dir: str | Path | None = None):
    """Generate, compile (or reuse from the cache) and return (library path, source dir).

    out_dir: where the sources and the library are also written for the user (optional).
    """
    cc = find_compiler()
    src, hdr = generate_source(functions, name)
    ident = compiler_identity(cc)
    key = hashlib.sha256("\0".join([src, hdr, driver, ident, " ".join(flags)]).encode()).hexdigest()[:24]
    entry = cache_root() / f"{name}-{key}"
    lib = entry / f"lib{name}.so"
    manifest = entry / "manifest.json"
    if not (lib.exists() and _manifest_key(manifest) == key):
        entry.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f"{name}-", dir=entry.parent))
        try:
            (tmp / f"{name}.c").write_text(src)
            (tmp / f"{name}.h").write_text(hdr)
            sources = [f"{name}.c"]
            if driver:
                (tmp / f"{name}_driver.c").write_text(driver)
                sources.append(f"{name}_driver.c")
            cmd = [cc, *flags, *sources, "-o", f"lib{name}.so", "-lm"]
            res = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True)
            if res.returncode != 0:
                raise CompilerError(f"compiling {name} failed ({' '.join(cmd)}):\n{res.stderr[-2000:]}")
            (tmp / "manifest.json").write_text(json.dumps({"key": key, "compiler": ident, "flags": list(flags),
                                                           "functions": [f.name() for f in functions]}))
            try:
                os.rename(tmp, entry)       # atomic publish: a half-built entry is never visible
            except OSError:
                # Another process published the same key first: its artefact is identical
                # (same hash); keep it and discard ours. A stale entry without a manifest is replaced.
                if not (entry / "manifest.json").exists():
                    shutil.rmtree(entry, ignore_errors=True)
                    try:
                        os.rename(tmp, entry)
                    except OSError:
                        pass                # yet another process published it meanwhile
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        for f in entry.iterdir():
            shutil.copy2(f, out / f.name)
    return lib, entry


def load(lib: Path) -> ctypes.CDLL:
    # OpenMP's default spin-waiting between parallel regions costs tens of ms per region when
    # the cores are shared (measured ~4x slower passes on a loaded 2-core machine); passive
    # waiting does not. Read by libgomp when it first loads, so set before the first library;
    # a user's own OMP_WAIT_POLICY wins.
    os.environ.setdefault("OMP_WAIT_POLICY", "passive")
    return ctypes.CDLL(str(lib))
