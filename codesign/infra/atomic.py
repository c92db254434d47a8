"""Atomic file writes: a reader sees the old file or the new one, never half of either."""
from __future__ import annotations

import io
import os
import tempfile
from pathlib import Path


def _atomic(path, data, mode: int, binary: bool):
    path = Path(path)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
        with os.fdopen(fd, "wb" if binary else "w") as fh:
            fh.write(data)
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException as exc:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.errno is not None:
            # a full disk's write error names no file, a failed rename the temporary one: name the file meant
            raise OSError(exc.errno, exc.strerror, str(path)) from None
        raise


def atomic_write(path, text: str, mode: int = 0o644):
    """Write text to path through a temporary file and a rename: never half-written."""
    _atomic(path, text, mode, binary=False)


def atomic_write_bytes(path, data: bytes, mode: int = 0o644):
    """atomic_write for binary content (figures, copied files)."""
    _atomic(path, data, mode, binary=True)


def atomic_savefig(fig, path, **savefig_kw):
    """Save a matplotlib figure to path atomically (rendered to memory, then written)."""
    buf = io.BytesIO()
    fmt = savefig_kw.pop("format", Path(path).suffix.lstrip(".") or "png")
    fig.savefig(buf, format=fmt, **savefig_kw)
    atomic_write_bytes(path, buf.getvalue())
