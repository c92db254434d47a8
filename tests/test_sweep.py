"""The sweep runner: checkpoints, resume after a killed Dask cluster, same results as uninterrupted."""
import threading
import time

import numpy as np
import pandas as pd
import pytest

from codesign.metric.sampling import SampleSpec
from codesign.study.sweep import grid, load_points, run_sweep

pytestmark = pytest.mark.xdist_group("sweep")     # its module fixture is costly: one worker runs the module

SPEC = SampleSpec(n_raw=20000, seed=7)
COLS = ["M_gm_kg", "R_100_HD", "safe_speed_m_s", "reachable_fraction", "MRM_kg"]


def _points():
    return grid(["gen2", "hd"], np.append(np.linspace(40, 160, 12), 100.0), regions=["chest"], sample=SPEC)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Uninterrupted run on the local process pool."""
    return run_sweep(_points(), tmp_path_factory.mktemp("ref"), workers=2, progress=False)


@pytest.mark.slow
def test_sweep_table_is_tidy_and_complete(reference):
    assert len(reference) == 26
    assert set(reference.technology) == {"gen2", "hd"}
    for c in COLS:
        assert reference[c].notna().all()
    # HD at 100:1 is the reference design: the factor R_100:1,HD (Eq 54) is 1 there
    ref = reference[(reference.technology == "hd") & (reference.ratio == 100.0)]
    assert len(ref) == 1 and abs(float(ref.R_100_HD.iloc[0]) - 1) < 1e-12
    assert abs(float(ref.M_gm_reduction.iloc[0])) < 1e-12
    g2 = reference[reference.technology == "gen2"]
    assert np.all(g2.R_100_HD > 1)
    np.testing.assert_allclose(g2.R_100_HD, g2.M_gm_reference_kg / g2.M_gm_kg, rtol=1e-12)


@pytest.mark.slow
def test_dask_sweep_killed_partway_resumes_to_the_same_table(tmp_path, reference):
    from distributed import LocalCluster
    pts = _points()
    out = tmp_path / "dask"
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    errors = []

    def run():
        try:
            run_sweep(pts, out, scheduler=cluster.scheduler_address, chunk=1, progress=False)
        except Exception as exc:          # the cluster goes away under it
            errors.append(exc)

    th = threading.Thread(target=run)
    th.start()
    t0 = time.time()
    while len(load_points(out)) < 3 and time.time() - t0 < 120:
        time.sleep(0.005)
    cluster.close()
    th.join(timeout=120)
    n_done = len(load_points(out))
    assert 3 <= n_done < len(pts), f"kill was not partway: {n_done} of {len(pts)} done"
    kept = {k: v["result"] for k, v in load_points(out).items()}
    # resume on a fresh cluster: the finished points are not recomputed
    cluster2 = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    try:
        df = run_sweep(pts, out, scheduler=cluster2.scheduler_address, chunk=1, progress=False)
    finally:
        cluster2.close()
    after = load_points(out)
    assert len(after) == len(pts)
    for k, res in kept.items():
        assert after[k]["result"] == res            # untouched checkpoints
    pd.testing.assert_frame_equal(df[COLS].reset_index(drop=True), reference[COLS].reset_index(drop=True),
                                  check_exact=False, rtol=1e-12)


@pytest.mark.slow
def test_rerun_of_a_finished_sweep_computes_nothing(tmp_path):
    pts = grid(["gen3"], [60.0, 90.0], sample=SampleSpec(n_raw=3000))
    run_sweep(pts, tmp_path, workers=1, progress=False)
    stamp = {f.name: f.stat().st_mtime_ns for f in (tmp_path / "points").glob("*.json")}
    t = time.perf_counter()
    df = run_sweep(pts, tmp_path, workers=1, progress=False)
    assert time.perf_counter() - t < 5
    assert {f.name: f.stat().st_mtime_ns for f in (tmp_path / "points").glob("*.json")} == stamp
    assert len(df) == 2 and (tmp_path / "sweep.csv").exists()


@pytest.mark.slow
def test_local_pool_after_openmp_in_the_parent(tmp_path):
    """Regression: forked workers of a process that has run OpenMP hang in libgomp."""
    from codesign.model import ArmModel
    from codesign.metric.sampling import draw
    draw(ArmModel(), SampleSpec(n_raw=500))           # runs the compiled OpenMP filter here
    t = time.perf_counter()
    df = run_sweep(grid(["gen1"], [30.0, 60.0], sample=SampleSpec(n_raw=2000)), tmp_path, workers=2, progress=False)
    assert len(df) == 2 and time.perf_counter() - t < 300


def test_checkpoint_key_depends_on_resolved_readings_and_code():
    from codesign.study.sweep import SweepPoint, code_fingerprint
    a = SweepPoint("gen2", 50.0)
    b = SweepPoint("gen2", 50.0, readings=(("clutch_mass_exponent", 0.34),))   # the default, spelled out
    c = SweepPoint("gen2", 50.0, readings=(("clutch_mass_exponent", 0.54),))
    assert a.key() == b.key() != c.key()
    assert len(code_fingerprint()) == 64


def test_a_mass_point_is_the_full_points_M_gm_from_the_mass_program(tmp_path):
    """metrics = "mass" (the report's reach map and sensitivity windows): the same M_gm, R and safe
    speed as the full metric set, bit for bit, without the keys that need the other per-pose values;
    a checkpoint of its own (another key), in one table with full points; an unknown set is refused."""
    import dataclasses
    from codesign.study.sweep import SweepPoint
    spec = SampleSpec(n_raw=3000, seed=3)
    full = grid(["gen2"], [45.0], wrist_positions=[0.5], regions=["chest"], sample=spec)[0]
    mass = dataclasses.replace(full, metrics="mass")
    assert mass.key() != full.key() and mass.config() == full.config()
    df = run_sweep([full, mass], tmp_path, workers=1, progress=False)
    a, b = df[df.metrics.isna()].iloc[0], df[df.metrics == "mass"].iloc[0]
    for col in ("M_gm_kg", "R_100_HD", "safe_speed_m_s", "mean_max_reflected_mass_kg", "torque_margin_min"):
        assert a[col] == b[col], col
    for col in ("M_gm_structure_kg", "MRM_kg", "reachable_fraction", "median_achievable_safe_speed_m_s"):
        assert np.isfinite(a[col]) and np.isnan(b[col]), col
    with pytest.raises(ValueError, match="metrics"):
        SweepPoint("gen2", 50.0, metrics="speed")


def test_a_points_key_is_computed_once_per_object_and_follows_its_fields(monkeypatch):
    """SweepPoint.key keeps its value on the object (a memo outside the fields): asked again it is
    not recomputed; equality, hashing and repr see the fields alone; another point, the same fields
    in a new object, or the point pickled (a worker's copy) computes its own."""
    import dataclasses
    import pickle
    from codesign.study.sweep import SweepPoint
    pt = SweepPoint("gen2", ratio=50.0, readings=(("structure_share", 0.5),))
    k = pt.key()
    other = dataclasses.replace(pt, ratio=60.0).key()
    assert other != k and len(k) == 20
    calls = []
    monkeypatch.setattr(SweepPoint, "_key_of_fields", lambda self: calls.append(self) or "recomputed")
    assert pt.key() == k and not calls                                   # kept
    twin = SweepPoint("gen2", ratio=50.0, readings=(("structure_share", 0.5),))
    assert twin == pt and hash(twin) == hash(pt) and repr(twin) == repr(pt)
    assert twin.key() == "recomputed" and calls == [twin]                # a new object computes its own
    # pickled (to a worker process), the point computes its own key there: a worker of other code
    # must not store its result under the driver's key
    sent = pickle.loads(pickle.dumps(pt))
    assert sent == pt and "_key" not in sent.__dict__
    assert sent.key() == "recomputed" and calls == [twin, sent]
