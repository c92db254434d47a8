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
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from codesign.codegen.split import split_units
# the compiler and the flags live in codegen.compiler (no CasADi); their names stay here too
from codesign.codegen.compiler import (DEFAULT_FLAGS, PATH_AD_FLAGS, PATH_FLAGS, SERIAL_FLAGS,  # noqa: F401
                                       CompilerError, compiler_identity, find_compiler)
from codesign.errors import CodesignError
from codesign.infra.atomic import atomic_write
from codesign.infra.cache import cache_root, cached_record, store_record


# A cut library (build_library's split): its chunk functions in this many translation units, compiled
# side by side with the main one (two cores' worth).
COMPILE_UNITS = 2


class CacheError(CodesignError):
    """The compile cache ($CODESIGN_CACHE) cannot be used."""


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def loads_in_subprocess(lib: Path) -> str | None:
    """None if the shared library loads (dlopen in a child process, so a truncated file that
    would SIGBUS cannot take this process down), else the loader's complaint (one line)."""
    code = "import ctypes, sys; ctypes.CDLL(sys.argv[1])"
    try:
        res = subprocess.run([sys.executable, "-c", code, str(lib)], capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.SubprocessError) as exc:
        return str(exc)
    if res.returncode == 0:
        return None
    lines = [ln for ln in res.stderr.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else f"the loader exited with code {res.returncode}"


def _entry_state(entry: Path, key: str, lib: Path):
    """'ok' (manifest key and library hash agree), 'absent', 'unverified' (an entry of an
    older codesign without a recorded hash) or a phrase saying what is wrong."""
    manifest = entry / "manifest.json"
    if not entry.exists():
        return "absent"
    try:
        data = json.loads(manifest.read_text())
    except FileNotFoundError:
        return "has no manifest"
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        return f"has an unreadable manifest ({exc.__class__.__name__})"
    if not isinstance(data, dict) or data.get("key") != key:
        return "has a manifest of another key"
    if not lib.is_file():
        return "has no library"
    if "sha256" not in data:
        return "unverified"
    try:
        return "ok" if _sha256(lib) == data["sha256"] else "its library does not match its recorded hash"
    except OSError as exc:
        return f"its library cannot be read ({exc.strerror})"


def _discard(entry: Path):
    """Move a bad cache entry out of the way (rename first: atomic for concurrent readers)."""
    try:
        aside = Path(tempfile.mkdtemp(prefix=f".{entry.name}.corrupt-", dir=entry.parent))
        os.rename(entry, aside / "entry")
        shutil.rmtree(aside, ignore_errors=True)
    except OSError:
        shutil.rmtree(entry, ignore_errors=True)


def _usable_entry(entry: Path, key: str, lib: Path) -> bool:
    """True if the cache entry can be used as is; a corrupt one is discarded with a warning.
    An older entry without a recorded hash is load-tested once and its hash recorded."""
    state = _entry_state(entry, key, lib)
    if state == "ok":
        return True
    if state == "unverified":
        problem = loads_in_subprocess(lib)
        if problem is None:
            try:
                data = json.loads((entry / "manifest.json").read_text())
                atomic_write(entry / "manifest.json", json.dumps(dict(data, sha256=_sha256(lib))))
            except OSError:
                pass                    # read-only cache: verified for this run only
            return True
        state = f"its library does not load ({problem})"
    if state != "absent":
        print(f"codesign: warning: cache entry {entry}: {state}; rebuilding it", file=sys.stderr)
        _discard(entry)
    return False


def cached_library(entry_name: str, key: str, name: str) -> Path | None:
    """The verified library of the cache entry `entry_name` (key `key`), or None if it is absent
    or bad (a bad entry is discarded with a warning, as build_library does)."""
    entry = cache_root() / entry_name
    lib = entry / f"lib{name}.so"
    return lib if _usable_entry(entry, key, lib) else None


def recorded_library(kind: str, key: str, name: str, functions, flags, driver: str = "", split: bool = False) -> Path:
    """The verified library `name` of functions() (-> a list of ca.Function), found through the
    record KIND/KEY.json (its cache entry's name and key) without building the functions or
    generating their C, which a caller's `key` (a digest of everything they depend on) stands
    for; built with build_library at `flags` when the record is missing, and again when its
    library is damaged or gone (cached_library discards a bad entry). split: as build_library's (the
    caller's key must then name it, and the splitter's code)."""
    def compile_now():
        _, entry = build_library(functions(), name, driver, flags, split=split)
        return {"entry": entry.name, "library_key": entry.name[len(name) + 1:]}
    record = cached_record(kind, key, compile_now, valid=lambda r: {"entry", "library_key"} <= set(r))
    lib = cached_library(record["entry"], record["library_key"], name)
    if lib is None:
        record = compile_now()
        store_record(kind, key, record)
        lib = cached_library(record["entry"], record["library_key"], name)
    return lib


def generate_source(functions, name: str) -> tuple[str, str]:
    """CasADi C source and header (text) of `functions`, as one translation unit."""
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": True})
        for f in functions:
            cg.add(f)
        cg.generate(tmp + os.sep)
        return (Path(tmp, f"{name}.c").read_text(), Path(tmp, f"{name}.h").read_text())


def run_compiler(cmd, cwd: Path) -> tuple[int, str]:
    """Run the compiler in its own process group, its temporary files (cc1's .s, as's .o) in cwd
    (TMPDIR), which the caller deletes. If this process is stopped meanwhile (a signal, any
    exception) the whole group is ended, not only the driver: cc1 and as would outlive it.
    Returns (exit status, stderr)."""
    return run_compilers([cmd], cwd)[0]


def run_compilers(cmds, cwd: Path) -> list[tuple[int, str]]:
    """run_compiler's of several commands at once, each in its own process group; if this process
    is stopped meanwhile, every group is ended. Returns [(exit status, stderr)] in cmds' order."""
    procs = []
    try:
        for cmd in cmds:
            procs.append(subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                          env=dict(os.environ, TMPDIR=str(cwd)), start_new_session=True))
        errs = [proc.communicate()[1] for proc in procs]     # a unit's errors are short: no pipe fills
        return [(proc.returncode, err) for proc, err in zip(procs, errs)]
    except BaseException:
        for proc in procs:
            end_process_group(proc)
        raise


def end_process_group(proc, grace_s: float = 2.0):
    """SIGTERM to the process group of `proc` (a group leader), SIGKILL to what is left after grace_s."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
    except ProcessLookupError:
        pass
    deadline = time.monotonic() + grace_s
    while time.monotonic() < deadline:
        proc.poll()                    # reap the driver so that only live members keep the group
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.02)
    else:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    try:
        proc.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        pass


def build_library(functions, name: str, driver: str = "", flags=DEFAULT_FLAGS, out_dir: str | Path | None = None,
                  split: bool = False):
    """Generate, compile (or reuse from the cache) and return (library path, source dir).

    out_dir: where the sources and the library are also written for the user (optional).
    split: cut the long function bodies into chunk functions (codesign.codegen.split), which an
    optimising compiler compiles in linear time; the output is the same bit for bit.
    """
    cc = find_compiler()
    src, hdr = generate_source(functions, name)
    # cut: the chunks in COMPILE_UNITS translation units beside the main one, compiled side by side
    # (the same number on every machine, since the sources are the key)
    units = split_units(src, COMPILE_UNITS) if split else [src]
    src = "\0".join(units)
    ident = compiler_identity(cc)
    key = hashlib.sha256("\0".join([src, hdr, driver, ident, " ".join(flags)]).encode()).hexdigest()[:24]
    entry = cache_root() / f"{name}-{key}"
    lib = entry / f"lib{name}.so"
    if not _usable_entry(entry, key, lib):
        try:
            entry.parent.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(prefix=f"{name}-", dir=entry.parent))
        except OSError as exc:
            raise CacheError(f"compile cache {entry.parent} cannot be written ({exc.strerror}): set CODESIGN_CACHE "
                             f"to a writable folder") from None
        try:
            files = [f"{name}.c"] + [f"{name}_unit{k}.c" for k in range(1, len(units))]
            for file, text in zip(files, units):
                (tmp / file).write_text(text)
            (tmp / f"{name}.h").write_text(hdr)
            sources = list(files)
            if driver:
                (tmp / f"{name}_driver.c").write_text(driver)
                sources.append(f"{name}_driver.c")
            if len(sources) > 1:          # the units and the driver to objects side by side, then one link
                # (a driver with block functions takes as long to compile as CasADi's own source)
                steps = [[cc, *flags, "-c", file, "-o", f"{file[:-2]}.o"] for file in sources]
                for step, (returncode, stderr) in zip(steps, run_compilers(steps, tmp)):
                    if returncode != 0:
                        raise CompilerError(f"compiling {name} failed ({' '.join(step)}):\n{stderr[-2000:]}")
                sources = [f"{file[:-2]}.o" for file in sources]
            cmd = [cc, *flags, *sources, "-o", f"lib{name}.so", "-lm"]
            returncode, stderr = run_compiler(cmd, tmp)
            if returncode != 0:
                raise CompilerError(f"compiling {name} failed ({' '.join(cmd)}):\n{stderr[-2000:]}")
            for obj in tmp.glob("*.o"):           # linked in: not kept in the cache
                obj.unlink()
            built = tmp / f"lib{name}.so"
            if not built.is_file():
                raise CompilerError(f"'{cc}' produced no library for {name} ({' '.join(cmd)}): is it a C compiler?")
            problem = loads_in_subprocess(built)
            if problem is not None:
                raise CompilerError(f"'{cc}' produced a library for {name} that does not load: {problem}")
            (tmp / "manifest.json").write_text(json.dumps({"key": key, "compiler": ident, "flags": list(flags),
                                                           "functions": [f.name() for f in functions],
                                                           "sha256": _sha256(built)}))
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
        # never hand out a library that does not load (the copy is checked, not the cache's)
        problem = loads_in_subprocess(out / lib.name)
        if problem is not None:
            raise CompilerError(f"the library copied to {out / lib.name} does not load: {problem}")
    return lib, entry


_D = ctypes.POINTER(ctypes.c_double)


def ptr(a):
    """A float64 array's data as a C double* (None for None)."""
    return None if a is None else a.ctypes.data_as(_D)


def row_map(lib: ctypes.CDLL, f: str, width: int):
    """The driver's cs_<f>_map (codegen/c/map.c.in) as a function: rows x (float64, C order) ->
    rows x width outputs (width 1: a vector)."""
    fn = getattr(lib, f"cs_{f}_map")
    fn.restype = ctypes.c_longlong

    def run(x, out=None):
        x = np.ascontiguousarray(x, dtype=float)
        if out is None:
            out = np.empty((x.shape[0], width) if width > 1 else x.shape[0])
        fn(ptr(x), ctypes.c_longlong(x.shape[0]), ptr(out))
        return out
    return run


def output_rows(lib: ctypes.CDLL, f: str, i: int = 0) -> int:
    """Rows of output i of the generated function f in a loaded library (its own sparsity query):
    what its C driver writes per call, so the caller's buffers can be checked against it."""
    fn = getattr(lib, f"{f}_sparsity_out")
    fn.restype, fn.argtypes = ctypes.POINTER(ctypes.c_longlong), [ctypes.c_longlong]
    return int(fn(i)[0])


def load(lib: Path) -> ctypes.CDLL:
    # OpenMP's default spin-waiting between parallel regions costs tens of ms per region when
    # the cores are shared (measured ~4x slower passes on a loaded 2-core machine); passive
    # waiting does not. Read by libgomp when it first loads, so set before the first library;
    # a user's own OMP_WAIT_POLICY wins.
    os.environ.setdefault("OMP_WAIT_POLICY", "passive")
    return ctypes.CDLL(str(lib))
