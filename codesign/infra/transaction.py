"""Output folders as transactions: the earlier complete result survives any fault.

`output_transaction(out)` checks that `out` can be written before any work starts, yields
a fresh sibling folder to write into, and swaps it in whole when the block ends without an
exception: the previous `out` is renamed aside, the new one renamed into place, the old one
deleted. On any exception (a crash, SIGINT or SIGTERM) the fresh folder is deleted and
`out` is exactly as it was. Two renames in one parent folder: a reader sees the old folder
or the new one, and a crash between them leaves the old one beside `out` as `.NAME.old-*`.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

from codesign.errors import CodesignError


class OutputError(CodesignError):
    """The output location cannot be written."""


def check_writable(out, option="--out", owned=None) -> Path:
    """Raise OutputError unless `out` is (or can become) a folder this process can write,
    by creating and deleting a file beside it. owned: if given, the names a result folder
    may hold (a collection, or a predicate of a name); an existing `out` holding anything else is refused (a swap would delete it).
    Returns out as an absolute Path."""
    out = Path(out).absolute()
    if out.exists() and not out.is_dir():
        raise OutputError(f"{option} {out}: exists and is not a folder")
    if owned is not None and out.is_dir():
        try:
            ours = owned if callable(owned) else (lambda n: n in owned)
            foreign = sorted(p.name for p in out.iterdir() if not ours(p.name))
        except OSError as exc:
            raise OutputError(f"{option} {out}: cannot list the folder ({exc.strerror})") from None
        if foreign:
            raise OutputError(f"{option} {out}: holds files that are not part of a codesign result "
                              f"({', '.join(foreign[:3])}{', ...' if len(foreign) > 3 else ''}); "
                              f"give a new or empty folder")
    _probe_parent(out, option)
    if out.exists() and not os.access(out, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {out}: folder is not writable")
    return out


def _probe_parent(out: Path, option):
    """OutputError unless a file can be created (and deleted) in out's parent folder (made if missing)."""
    parent = out.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{option} {out}: cannot create its parent folder ({exc.strerror})") from None
    if not parent.is_dir():
        raise OutputError(f"{option} {out}: {parent} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(dir=parent, prefix=f".{out.name}.probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"{option} {out}: cannot write in {parent} ({exc.strerror})") from None


def check_writable_file(path, option="--out") -> Path:
    """Raise OutputError unless `path` can be written as one file (codesign.infra.atomic: a
    temporary file beside it, renamed over it): not a folder, in a folder this process can
    write. Called before any work. Returns path as an absolute Path."""
    path = Path(path).absolute()
    if path.is_dir():
        raise OutputError(f"{option} {path}: is a folder (expected the name of a file to write)")
    if path.exists() and not path.is_file():
        raise OutputError(f"{option} {path}: exists and is not a regular file")
    _probe_parent(path, option)
    return path


@contextlib.contextmanager
def output_transaction(out, option="--out", owned=None):
    """Yield a fresh folder beside `out`; on success it replaces `out` whole (see module doc).
    owned: see check_writable."""
    out = check_writable(out, option, owned)
    try:
        stage = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.new-"))
    except OSError as exc:
        raise OutputError(f"{option} {out}: cannot create a folder beside it ({exc.strerror})") from None
    try:
        yield stage
        os.chmod(stage, 0o755)
        _swap(stage, out)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise


def _swap(stage: Path, out: Path):
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.old-"))
        os.rmdir(old)
        os.rename(out, old)
    try:
        os.rename(stage, out)
    except BaseException:
        if old is not None:
            os.rename(old, out)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
