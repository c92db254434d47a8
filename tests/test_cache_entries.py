"""The keyed store's large (read in one piece, quick-checked) array entries and its JSON records:
read back whole, and any damaged or edited entry reported, quarantined and recomputed."""
from __future__ import annotations

import json

import numpy as np
import pytest

from codesign.infra import cache


@pytest.fixture
def store(tmp_path, monkeypatch):
    monkeypatch.setenv("CODESIGN_CACHE", str(tmp_path))
    return tmp_path


def _big():
    return {"Y": np.arange(300_000, dtype=float).reshape(1000, 300), "q": np.ones((1000, 6))}


def test_a_large_entry_reads_back_equal_into_memory(store):
    calls = []
    first = cache.cached_arrays("big", "k1", lambda: calls.append(1) or _big(), large=True)
    again = cache.cached_arrays("big", "k1", lambda: calls.append(1) or _big(), large=True)
    assert calls == [1]
    assert not isinstance(again["Y"], np.memmap) and again["Y"].flags.c_contiguous   # no map: no SIGBUS
    for k in first:
        assert np.array_equal(first[k], again[k])


@pytest.mark.parametrize("damage", ["flip", "truncate", "garbage"])
def test_a_damaged_large_entry_is_recomputed(store, damage, capsys):
    cache.cached_arrays("big", "k2", _big, large=True)
    path = store / "big" / "k2.npz"
    raw = bytearray(path.read_bytes())
    if damage == "flip":
        raw[len(raw) // 2] ^= 0x01                    # one bit inside Y's data
    elif damage == "truncate":
        raw = raw[: len(raw) // 3]
    else:
        raw = bytearray(b"not an npz")
    path.write_bytes(bytes(raw))
    calls = []
    got = cache.cached_arrays("big", "k2", lambda: calls.append(1) or _big(), large=True)
    err = capsys.readouterr().err
    assert calls == [1] and f"cache entry {path}" in err and "recomputing" in err
    assert (store / "big" / "corrupt" / "k2.npz").exists()
    assert np.array_equal(got["Y"], _big()["Y"])
    assert np.array_equal(cache.cached_arrays("big", "k2", lambda: 1 / 0, large=True)["Y"], _big()["Y"])


def test_an_entry_of_another_key_is_not_used(store, capsys):
    cache.cached_arrays("big", "k3", _big, large=True)
    (store / "big" / "k3.npz").rename(store / "big" / "k4.npz")
    calls = []
    cache.cached_arrays("big", "k4", lambda: calls.append(1) or _big(), large=True)
    assert calls == [1] and "without a matching content hash" in capsys.readouterr().err


def _y_words(path):
    """The file's bytes and the offset of Y's data in it (the .npz as np.savez writes it)."""
    raw = bytearray(path.read_bytes())
    return raw, raw.find(_big()["Y"].tobytes()[:64])


@pytest.mark.parametrize("damage", ["two words that keep their row's sum", "two rows swapped", "a page zeroed"])
def test_damage_a_plain_sum_would_miss_is_caught(store, damage, capsys):
    """The quick check sums rows and lanes of 8-byte words: one bit set in one word and the same
    bit cleared in the next leaves their row's sum (and a plain sum of the words) as it was, and
    swapped rows leave every lane's sum as it was; both are caught."""
    cache.cached_arrays("big", "k7", _big, large=True)
    path = store / "big" / "k7.npz"
    raw, y = _y_words(path)
    words = np.frombuffer(raw, dtype="<u8", count=2 * cache.ROW_BYTES // 8, offset=y).copy()
    if damage.startswith("two words"):            # Y[0, 0] = 0.0 and Y[0, 1] = 1.0: bit 52 is 0, then 1
        assert not words[0] >> 52 & 1 and words[1] >> 52 & 1
        words[0] += np.uint64(1 << 52)
        words[1] -= np.uint64(1 << 52)
        assert words[:2].sum(dtype=np.uint64) == np.frombuffer(raw, dtype="<u8", count=2, offset=y).sum(dtype=np.uint64)
    elif damage == "two rows swapped":
        words = np.roll(words, cache.ROW_BYTES // 8)
    else:
        words[:cache.ROW_BYTES // 8] = 0
    raw[y:y + words.nbytes] = words.tobytes()
    path.write_bytes(bytes(raw))
    calls = []
    got = cache.cached_arrays("big", "k7", lambda: calls.append(1) or _big(), large=True)
    assert calls == [1] and "without a matching content hash" in capsys.readouterr().err
    assert np.array_equal(got["Y"], _big()["Y"])


def test_the_quick_sums_are_the_row_and_lane_sums_of_the_words():
    """_QuickSums against Python integers: every 4 KiB row's sum and every lane's sum of the
    little-endian 8-byte words, mod 2^64, a last partial row, and the bytes past the last word;
    fed in pieces of whole rows, the same manifest as fed at once."""
    rng = np.random.default_rng(3)
    b = rng.integers(0, 256, size=3 * cache.ROW_BYTES + 8 * 7 + 5, dtype=np.uint8).tobytes()
    n, per_row = len(b) // 8, cache.ROW_BYTES // 8
    words = [int.from_bytes(b[8 * i:8 * i + 8], "little") for i in range(n)]
    rows = [sum(words[r:r + per_row]) % 2**64 for r in range(0, n, per_row)]
    lanes = [sum(words[i] for i in range(j, n, per_row)) % 2**64 for j in range(per_row)]
    expected = (len(rows).to_bytes(8, "little") + b"".join(x.to_bytes(8, "little") for x in rows + lanes)
                + b[8 * n:])
    assert cache._quick_sums(memoryview(b)) == expected
    pieces = cache._QuickSums()
    for start in range(0, len(b), 2 * cache.ROW_BYTES):
        pieces.add(memoryview(b)[start:start + 2 * cache.ROW_BYTES])
    assert pieces.manifest() == expected


def test_a_record_reads_back_and_an_edited_one_is_recomputed(store, capsys):
    rec = {"M_gm_kg": 6.25, "design": {"gear_ratios": [100.0, 100.0]}, "technology": "hd", "n": 3}
    assert cache.cached_record("recs", "r1", lambda: rec) == rec
    assert cache.cached_record("recs", "r1", lambda: 1 / 0) == rec
    path = store / "recs" / "r1.json"
    data = json.loads(path.read_text())
    data["value"]["M_gm_kg"] = 7.0                     # valid JSON, plausible, wrong
    path.write_text(json.dumps(data))
    assert cache.cached_record("recs", "r1", lambda: rec) == rec
    assert "without a matching content hash" in capsys.readouterr().err


def test_a_record_with_a_non_finite_number_is_returned_not_kept(store):
    rec = {"M_gm_kg": float("nan")}
    out = cache.cached_record("recs", "r2", lambda: rec)
    assert out is rec and not (store / "recs" / "r2.json").exists()


def test_an_entry_overwritten_in_place_after_reading_leaves_the_arrays_whole(store):
    got = cache.cached_arrays("big", "k5", _big, large=True)
    got = cache.cached_arrays("big", "k5", lambda: 1 / 0, large=True)        # read back
    (store / "big" / "k5.npz").write_bytes(b"not an npz")                    # same inode, truncated
    assert np.array_equal(got["Y"], _big()["Y"])                             # (a memory map would SIGBUS)


def test_a_fortran_ordered_array_is_checked_in_its_file_order(store):
    arrays = {"F": np.asfortranarray(np.arange(400_000, dtype=float).reshape(800, 500)), "c": np.arange(3.0)}
    cache.cached_arrays("big", "k6", lambda: arrays, large=True)
    got = cache.cached_arrays("big", "k6", lambda: 1 / 0, large=True)
    assert np.array_equal(got["F"], arrays["F"]) and np.array_equal(got["c"], arrays["c"])
    got = cache.cached_arrays("big", "k6", lambda: 1 / 0, quick=True)    # read through np.load
    assert np.array_equal(got["F"], arrays["F"])


def test_an_arm_changed_in_memory_gets_its_own_evaluator(store, small_sample):
    """The evaluator record is keyed by the arm record's content, not only by its file: an arm
    whose link mass is changed in memory must not reuse the compiled evaluator of the arm read
    from the same file (it did, and returned the unchanged arm's masses)."""
    import dataclasses
    from codesign.metric.evaluator import WorkspaceEvaluator
    from codesign.metric.sampling import arm_key
    from codesign.model import ArmModel
    base = ArmModel(technologies="gen2")
    arm = base.arm
    heavy_arm = dataclasses.replace(arm, links=(dataclasses.replace(arm.links[0], mass=arm.links[0].mass + 2.0),)
                                    + arm.links[1:])
    assert arm_key(heavy_arm) != arm_key(arm) and arm_key(dataclasses.replace(arm)) == arm_key(arm)
    heavy = ArmModel(heavy_arm, technologies="gen2")
    p = base.design(ratio=57.0)
    m_base = WorkspaceEvaluator(base, small_sample).masses(p, "structure")          # its record is stored first
    m_heavy = WorkspaceEvaluator(heavy, small_sample).masses(p, "structure")
    assert not np.allclose(m_heavy, m_base)
    direct = [float(heavy.f_m_max(q, p)) for q in small_sample.q[:5]]    # the heavy arm's own direct model
    np.testing.assert_allclose(WorkspaceEvaluator(heavy, small_sample).masses(p, "total")[:5], direct, rtol=1e-9)


def test_every_code_fingerprint_covers_the_cache_format(tmp_path, monkeypatch):
    """A key built on code_fingerprint(parts) changes with infra/cache.py, the entries' format,
    whatever parts it names: an entry of an older format is another key, never a 'damaged' one."""
    from codesign.infra import provenance
    for rel in ("metric/evaluator.py", "infra/cache.py"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(f"# {rel}\n")
    monkeypatch.setattr(provenance, "PACKAGE_ROOT", tmp_path)
    provenance.code_fingerprint.cache_clear()
    try:
        before = provenance.code_fingerprint(("metric/evaluator.py",))
        (tmp_path / "infra/cache.py").write_text("# another entry format\n")
        provenance.code_fingerprint.cache_clear()
        after = provenance.code_fingerprint(("metric/evaluator.py",))
        assert before != after
        assert provenance.code_fingerprint(None) == provenance.code_fingerprint(None)   # all files: counted once
    finally:
        provenance.code_fingerprint.cache_clear()      # no fingerprint of the temporary tree outlives the test


def _function():
    import casadi as ca
    x = ca.SX.sym("x", 3)
    return ca.Function("f", [x], [ca.hessian(ca.sin(x[0]) * ca.exp(x[1] * x[2]), x)[0]])


@pytest.mark.parametrize("damage", [None, "flip", "truncate", "version", "key"])
def test_a_function_entry_loads_back_equal_and_a_damaged_one_is_recomputed(store, damage, capsys):
    calls = []
    first = cache.cached_function("fn", "k1", lambda: calls.append(1) or _function())
    path = store / "fn" / "k1.casadi.z"
    assert path.exists() and calls == [1]
    if damage is not None:
        head, payload = path.read_bytes().split(b"\n", 1)
        meta = json.loads(head)
        if damage == "flip":
            payload = bytearray(payload)
            payload[len(payload) // 2] ^= 0x01
        elif damage == "truncate":
            payload = payload[: len(payload) // 2]
        else:
            meta["casadi" if damage == "version" else "key"] = "other"
        path.write_bytes(json.dumps(meta).encode() + b"\n" + bytes(payload))
    again = cache.cached_function("fn", "k1", lambda: calls.append(1) or _function())
    x = np.array([0.3, -0.7, 1.1])
    assert np.array_equal(np.array(again(x)), np.array(first(x)))
    assert calls == ([1] if damage is None else [1, 1])
    err = capsys.readouterr().err
    assert ("recomputing" in err) == (damage is not None)
    if damage is not None:
        assert (store / "fn" / "corrupt" / "k1.casadi.z").exists()
        assert cache.cached_function("fn", "k1", lambda: calls.append(1) or _function()) is not None
        assert calls == [1, 1]                     # stored again, whole
    assert not [p for p in (store / "fn").iterdir() if p.name.startswith(".")]     # no temporary file left


@pytest.mark.parametrize("where", ["entry", "serialisation"])
def test_a_function_entry_that_cannot_be_written_is_still_computed(store, monkeypatch, where):
    import casadi as ca

    from codesign.infra import atomic

    def full(*a, **k):
        raise OSError(28, "No space left on device")

    def casadi_full(self, *a, **k):           # CasADi reports a file it cannot write as its own error
        raise RuntimeError("Function::save: failed to write")
    if where == "entry":
        monkeypatch.setattr(atomic, "atomic_write_bytes", full)
    else:
        monkeypatch.setattr(ca.Function, "save", casadi_full)
    f = cache.cached_function("fn", "k2", _function)
    assert np.isfinite(np.array(f(np.ones(3)))).all()
    assert not list((store / "fn").iterdir())       # nothing half-written, no temporary file
