"""Reading the user's input files: with a size limit, a named error, and a UTF-8 BOM accepted.

Every data file codesign reads (problems, catalogues, arms, placements, readings, URDFs, fit
files) is a few kilobytes to a few megabytes of text. `read_input` reads at most
MAX_INPUT_BYTES + 1 bytes, so `/dev/zero`, a FIFO that never ends or a wrong multi-gigabyte
file gives a one-line error naming the file instead of filling the memory; an empty file
(`/dev/null`) is read as empty (its consumer names what is missing), never "no such file".
`read_input_text` decodes UTF-8 and drops a byte-order mark (some Windows editors write one).
"""
from __future__ import annotations

import os
from pathlib import Path

from codesign.errors import DataError

MAX_INPUT_BYTES = 64 * 2**20       # 64 MiB: far above any data file, far below the memory of a machine


def max_input_bytes() -> int:
    """The limit in bytes (CODESIGN_MAX_INPUT_MB overrides MAX_INPUT_BYTES, for tests and odd files)."""
    mb = os.environ.get("CODESIGN_MAX_INPUT_MB")
    try:
        return int(float(mb) * 2**20) if mb else MAX_INPUT_BYTES
    except ValueError:
        return MAX_INPUT_BYTES


def read_input(path, what: str = "file") -> bytes:
    """The bytes of an input file `path` (`what` says what it should be, for the error), or a
    DataError naming the file: missing, a folder, unreadable, or larger than the limit."""
    p = Path(path)
    limit = max_input_bytes()
    try:
        with open(p, "rb") as fh:
            data = fh.read(limit + 1)
    except FileNotFoundError:
        raise DataError(p, "<file>", f"an existing {what}", "no such file") from None
    except IsADirectoryError:
        raise DataError(p, "<file>", f"a {what}", "a directory") from None
    except OSError as exc:
        raise DataError(p, "<file>", f"a readable {what}", exc.strerror or str(exc)) from None
    if len(data) > limit:
        raise DataError(p, "<file>", f"a {what} of at most {limit / 2**20:g} MiB",
                        "a larger file or an endless stream (e.g. /dev/zero)")
    return data


def decode_text(data: bytes, path, what: str = "file") -> str:
    """UTF-8 text of `data` read from `path`, without a leading byte-order mark; DataError if not UTF-8."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataError(path, "<file>", f"a UTF-8 text {what}",
                        f"binary data (byte 0x{data[exc.start]:02x} at offset {exc.start})") from None


def read_input_text(path, what: str = "file") -> str:
    """read_input, decoded by decode_text."""
    return decode_text(read_input(path, what), path, what)
