"""Where codesign keeps compiled artefacts and reusable data ($CODESIGN_CACHE), and a small
keyed store for arrays and numbers that are costly to recompute (pose samples, reference
metrics, the pose data of a sample).

Entries are written atomically and carry their key and a SHA-256 of their content. On read an
entry is used only if it is whole: strict JSON (numbers) or a loadable .npz (arrays), the
same key, a matching hash, and the caller's `valid` check (a physical range, e.g. a mass > 0;
numbers must at least be finite). Anything else (damage, a hand edit, an entry of an older
codesign without a hash) is moved to KIND/corrupt/ with one warning naming it, and the value
is recomputed and stored again.

The array stores a warm run reads whole (pose data, samples) are checked by the quick check
instead of a SHA-256 of every byte: the SHA-256 of a small manifest, the arrays' row and lane
sums (_QuickSums). Their names are already SHA-256 keys of their inputs; the check has only to
notice damage, and it costs less than half of zlib's CRC-32 (see _QuickSums for what it catches)."""
from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import zipfile
import zlib
from pathlib import Path

import numpy as np


def cache_root() -> Path:
    """The cache folder: $CODESIGN_CACHE, else ~/.cache/codesign."""
    return Path(os.environ.get("CODESIGN_CACHE", Path.home() / ".cache" / "codesign"))


def digest(*parts) -> str:
    """A short stable key of some reprs."""
    return hashlib.sha256(repr(parts).encode()).hexdigest()[:24]


def _store(kind: str) -> Path | None:
    d = cache_root() / kind
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None                      # unusable cache: compute without storing
    return d


def _quarantine(path: Path, why: str):
    """Move a bad entry to KIND/corrupt/ (deleted if it cannot be moved) and say so once."""
    aside = path.parent / "corrupt" / path.name
    try:
        aside.parent.mkdir(exist_ok=True)
        os.replace(path, aside)
        where = f"moved to {aside}"
    except OSError:
        path.unlink(missing_ok=True)
        where = "deleted"
    print(f"codesign: warning: cache entry {path} is {why}: {where}; recomputing", file=sys.stderr)


def _arrays_sha256(key: str, arrays: dict) -> str:
    h = hashlib.sha256(key.encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"\0{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _file_bytes(a) -> memoryview:
    """The bytes of `a` in the order np.save writes them (Fortran order for a Fortran array)."""
    b = a.T if a.flags.f_contiguous and not a.flags.c_contiguous else np.ascontiguousarray(a)
    return memoryview(b.reshape(-1)).cast("B")


ROW_BYTES = 4096                  # a row of the quick check: one page of an array's bytes
_ROW_WORDS = ROW_BYTES // 8
READ_BLOCK = 1 << 22              # bytes read (and summed while in cache) at a time; a multiple of ROW_BYTES


class _QuickSums:
    """The quick damage check of an array's bytes: its little-endian 8-byte words laid out in rows
    of ROW_BYTES, and the sum (mod 2^64) of every row and of every lane (column), fed in pieces
    whose lengths are multiples of ROW_BYTES but for the last. What it catches: any change within
    one or two words (a change inside one word moves its row's sum and its lane's sum; two words
    share at most one of the two, and the other sum of each moves), truncation or extension (the
    count of rows), rows swapped or shifted (the order of the row sums); it misses only changes of
    four or more words whose differences cancel in every touched row and lane at once, which disk
    damage and torn writes do not make (nor is a CRC a defence against deliberate edits). Cost:
    two vectorised sums, 23 ms over 229 MB of pose data in memory, against 57 ms for zlib's CRC-32
    and 208 ms for SHA-256 (best of 7, `python benchmarks/bench_cli.py --checks`, 2-core AMD EPYC,
    load average 5.4)."""

    def __init__(self):
        self.rows, self.lanes, self.tail, self.done = [], np.zeros(_ROW_WORDS, dtype=np.uint64), b"", False

    def add(self, b: memoryview):
        if self.done:
            raise ValueError("_QuickSums: a piece after the last one")   # a bug, not damage
        n = len(b) // 8
        full = n - n % _ROW_WORDS
        if full:
            m = np.frombuffer(b[:8 * full], dtype="<u8").reshape(-1, _ROW_WORDS)
            self.rows.append(m.sum(axis=1, dtype=np.uint64))
            self.lanes += m.sum(axis=0, dtype=np.uint64)
        if len(b) > 8 * full:             # a last, partial row and its bytes past the last word
            last = np.frombuffer(b[8 * full:8 * n], dtype="<u8")
            self.rows.append(np.array([last.sum(dtype=np.uint64)], dtype=np.uint64))
            self.lanes[:last.size] += last
            self.tail, self.done = bytes(b[8 * n:]), True

    def manifest(self) -> bytes:
        rows = np.concatenate(self.rows) if self.rows else np.zeros(0, dtype=np.uint64)
        return (len(rows).to_bytes(8, "little") + rows.astype("<u8").tobytes() + self.lanes.astype("<u8").tobytes()
                + self.tail)


def _quick_sums(b: memoryview) -> bytes:
    s = _QuickSums()
    for start in range(0, len(b), READ_BLOCK):
        s.add(b[start:start + READ_BLOCK])
    return s.manifest()


def _arrays_quick(key: str, arrays: dict, member_sums: dict | None = None) -> str:
    """The quick check of an entry: SHA-256 of the key and of each array's name, type, shape and
    _QuickSums manifest (member_sums: those manifests if known, as _direct_members computes them
    while reading)."""
    sums = member_sums or {}
    h = hashlib.sha256(key.encode())
    for name in sorted(arrays):
        a = arrays[name]
        h.update(f"\0{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(sums[name] if name in sums else _quick_sums(_file_bytes(a)))
    return h.hexdigest()


def _value_sha256(key: str, value) -> str:
    if isinstance(value, float):
        return hashlib.sha256(f"{key}\0{value!r}".encode()).hexdigest()
    return hashlib.sha256(f"{key}\0{_canonical(value)}".encode()).hexdigest()


def _canonical(value) -> str:
    return json.dumps(value, sort_keys=True, allow_nan=False, separators=(",", ":"))


def _holds(valid, x) -> bool:
    try:
        return bool(valid(x))
    except (KeyError, IndexError, ValueError, TypeError, AttributeError):   # a missing array, a wrong shape:
        return False                      # not valid (a NameError in the check is a bug, and raises)


def _reject_constant(name):
    raise ValueError(f"{name} is not JSON")


def _direct_members(path: Path) -> tuple[dict, dict]:
    """The arrays of an uncompressed .npz (as np.savez writes it), each read in one piece from its
    offset into its own array: no zip stream, no zip CRC pass, no intermediate copy. (Not a
    memory map: a file changed in place under a map would stop the process with SIGBUS.) Returns
    the arrays and their quick-check manifests (_QuickSums), summed block by block while each
    block is in cache."""
    out, sums = {}, {}
    with zipfile.ZipFile(path) as zf, open(path, "rb") as fh:
        for info in zf.infolist():
            if info.compress_type != zipfile.ZIP_STORED or not info.filename.endswith(".npy"):
                raise ValueError(f"member {info.filename} is not a stored .npy")
            fh.seek(info.header_offset)
            local = fh.read(30)
            if local[:4] != b"PK\x03\x04":
                raise ValueError("bad local header")
            name_len, extra_len = int.from_bytes(local[26:28], "little"), int.from_bytes(local[28:30], "little")
            fh.seek(info.header_offset + 30 + name_len + extra_len)
            fmt = np.lib.format
            version = fmt.read_magic(fh)
            if version not in ((1, 0), (2, 0)):
                raise ValueError(f"member {info.filename}: .npy format {version}")
            read_header = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
            shape, fortran, dtype = read_header(fh)
            if dtype.hasobject:
                raise ValueError("object arrays are not kept")
            offset, nbytes = fh.tell(), dtype.itemsize * int(np.prod(shape))
            if offset + nbytes > info.header_offset + 30 + name_len + extra_len + info.file_size:
                raise ValueError(f"member {info.filename} is shorter than its header says")
            a = np.empty(shape, dtype=dtype, order="F" if fortran else "C")
            view, check = memoryview(a.reshape(-1, order="A")).cast("B"), _QuickSums()
            for start in range(0, nbytes, READ_BLOCK):
                got = fh.readinto(view[start:start + READ_BLOCK])
                if got != min(READ_BLOCK, nbytes - start):
                    raise ValueError(f"member {info.filename} is truncated")
                check.add(view[start:start + got])
            out[info.filename[:-4]], sums[info.filename[:-4]] = a, check.manifest()
    return out, sums


_QUICK_TAG, _SHA256_TAG = "__quick__", "__sha256__"


def _read_arrays(path: Path, key: str, valid, large: bool = False, quick: bool = False):
    """The arrays of an entry, or the phrase saying why they cannot be used."""
    member_sums = None
    try:
        if large:
            arrays, member_sums = _direct_members(path)
        else:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
    except Exception as exc:              # noqa: BLE001 (any damage means: recompute)
        return None, f"unreadable ({type(exc).__name__})"
    stored = arrays.pop(_QUICK_TAG if quick else _SHA256_TAG, None)
    expected = _arrays_quick(key, arrays, member_sums) if quick else _arrays_sha256(key, arrays)
    if stored is None or str(np.asarray(stored)) != expected:
        return None, "without a matching content hash"
    if valid is not None and not _holds(valid, arrays):
        return None, "outside the physical range of its values"
    return arrays, None


def _read_entry(kind: str, key: str, suffix: str, read):
    """(path or None: no usable store, value or None) of the entry KIND/KEY+suffix: read(path) ->
    (value, None) or (None, why); a bad entry is quarantined (the one read-and-check path of every
    entry)."""
    d = _store(kind)
    path = None if d is None else d / f"{key}{suffix}"
    if path is not None and path.exists():
        value, why = read(path)
        if why is None:
            return path, value
        _quarantine(path, why)
    return path, None


def _cached(kind: str, key: str, suffix: str, read, write, compute):
    """The one read-check-recompute-store path of every entry (_read_entry, then compute); write(path,
    value) may fail (full or read-only disk: the computed value is still good)."""
    path, value = _read_entry(kind, key, suffix, read)
    if value is not None:
        return value
    value = compute()
    if path is not None:
        try:
            write(path, value)
        except (OSError, ValueError):
            pass
    return value


def cached_arrays(kind: str, key: str, compute, valid=None, large: bool = False, quick: bool | None = None,
                  crc: bool | None = None) -> dict:
    """compute() -> dict of numpy arrays, stored as KIND/KEY.npz with a content hash and reused
    while the key holds and the hash matches; valid(arrays) -> bool: an extra check on read.
    large: a large entry (the pose data), read straight into its arrays; quick (default: large;
    crc is its earlier name): the damage check is the quick check (_QuickSums) rather than a
    SHA-256 of every byte (the entry's name, the SHA-256 of its inputs, stays)."""
    quick = (large if crc is None else crc) if quick is None else quick
    check, tag = (_arrays_quick, _QUICK_TAG) if quick else (_arrays_sha256, _SHA256_TAG)

    def write(path, arrays):
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.npz")
        try:
            np.savez(tmp, **arrays, **{tag: np.array(check(key, arrays))})
            os.replace(tmp, path)
        except OSError:
            tmp.unlink(missing_ok=True)
            raise
    return _cached(kind, key, ".npz", lambda path: _read_arrays(path, key, valid, large, quick), write, compute)


def _read_value(path: Path, key: str, valid, record: bool):
    """The value of an entry, or the phrase saying why it cannot be used."""
    try:
        data = json.loads(path.read_text(), parse_constant=_reject_constant)
        value = data["value"]
    except Exception as exc:              # noqa: BLE001
        return None, f"unreadable ({type(exc).__name__})"
    if record:
        if not isinstance(value, dict):
            return None, "not a record"
    elif not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        return None, f"not a finite number ({value!r})"
    else:
        value = float(value)
    if data.get("key") != key or data.get("sha256") != _value_sha256(key, value):
        return None, "without a matching content hash"
    if valid is not None and not _holds(valid, value):
        return None, f"outside the physical range ({value!r})" if not record else "outside the physical range"
    return value, None


def _write_value(path: Path, key: str, value):
    # lazy: infra.atomic, which a warm evaluate (reading only) never loads
    from codesign.infra.atomic import atomic_write
    atomic_write(path, json.dumps({"key": key, "value": value, "sha256": _value_sha256(key, value)},
                                  allow_nan=False))


def cached_value(kind: str, key: str, compute, valid=None) -> float:
    """compute() -> float, stored as KIND/KEY.json with its key and a content hash; valid(value)
    -> bool: the physical range checked on read (values must be finite in any case)."""
    def write(path, value):
        if math.isfinite(value):
            _write_value(path, key, value)
    return _cached(kind, key, ".json", lambda path: _read_value(path, key, valid, False), write,
                   lambda: float(compute()))


def store_record(kind: str, key: str, value: dict):
    """Store (replace) a record as cached_record does; a full or read-only disk is not an error."""
    d = _store(kind)
    if d is not None:
        try:
            _write_value(d / f"{key}.json", key, value)
        except (OSError, ValueError):
            pass


def read_record(kind: str, key: str, valid=None) -> dict | None:
    """The record store_record (or cached_record) keeps as KIND/KEY.json, or None: none is kept,
    or the one kept is damaged (then quarantined, as every bad entry is)."""
    return _read_entry(kind, key, ".json", lambda path: _read_value(path, key, valid, True))[1]


def cached_record(kind: str, key: str, compute, valid=None) -> dict:
    """compute() -> a dict of strict JSON (numbers, strings, lists, dicts), stored as KIND/KEY.json
    with its key and a content hash over its canonical JSON; valid(record) -> bool: checked on
    read. A record with a non-finite number is returned but not kept."""
    return _cached(kind, key, ".json", lambda path: _read_value(path, key, valid, True),
                   lambda path, value: _write_value(path, key, value), compute)


# A CasADi Function entry: one JSON header line (key, CasADi's version, SHA-256 of the payload), then
# the Function's binary serialisation (Function.save) compressed by zlib (level 1: the expression
# graphs of derivatives shrink about 7x in a fraction of the time their serialisation takes)
_FUNCTION_SUFFIX = ".casadi.z"


def _function_file(path: Path, data: bytes):
    """A Function from its decompressed serialisation (CasADi loads binary ones from a file only)."""
    # lazy: casadi, which the arrays' and numbers' entries do not need
    import casadi as ca
    tmp = path.with_name(f".{path.name}.{os.getpid()}.load")
    try:
        tmp.write_bytes(data)
        return ca.Function.load(str(tmp))
    finally:
        tmp.unlink(missing_ok=True)


def _read_function(path: Path, key: str):
    """The Function of an entry, or the phrase saying why it cannot be used."""
    # lazy: casadi (see _function_file)
    import casadi as ca
    try:
        raw = path.read_bytes()
        head, payload = raw.split(b"\n", 1)
        meta = json.loads(head)
    except Exception as exc:              # noqa: BLE001 (any damage means: recompute)
        return None, f"unreadable ({type(exc).__name__})"
    if meta.get("key") != key or meta.get("sha256") != hashlib.sha256(payload).hexdigest():
        return None, "without a matching content hash"
    if meta.get("casadi") != ca.__version__:
        return None, f"of CasADi {meta.get('casadi')}, not {ca.__version__}"
    try:
        return _function_file(path, zlib.decompress(payload)), None
    except Exception as exc:              # noqa: BLE001
        return None, f"not a loadable CasADi function ({type(exc).__name__})"


def cached_function(kind: str, key: str, compute):
    """compute() -> a casadi.Function (SX or MX, no Python callbacks inside), stored as
    KIND/KEY.casadi.z (compressed, with its key, CasADi's version and a content hash) and loaded
    while they hold: for derivatives that take longer to derive than to load."""
    # lazy: casadi (see _function_file)
    import casadi as ca
    # lazy: infra.atomic, which a warm evaluate (reading only) never loads
    from codesign.infra.atomic import atomic_write_bytes

    def write(path, f):
        tmp = path.with_name(f".{path.name}.{os.getpid()}.save")
        try:
            try:
                f.save(str(tmp))
            except RuntimeError as exc:   # CasADi's own error for a file it cannot write: the disk's
                raise OSError(f"cannot write {tmp}: {exc}") from exc
            payload = zlib.compress(tmp.read_bytes(), 1)
        finally:
            tmp.unlink(missing_ok=True)
        head = json.dumps({"key": key, "casadi": ca.__version__, "sha256": hashlib.sha256(payload).hexdigest()})
        atomic_write_bytes(path, head.encode() + b"\n" + payload)
    return _cached(kind, key, _FUNCTION_SUFFIX, lambda path: _read_function(path, key), write, compute)
