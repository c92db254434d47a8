"""The [path] section: units, interpolation, straight-line IK, one-line errors naming file and field,
and `codesign evaluate --path` end to end."""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from codesign.errors import DataError
from codesign.model import ArmModel
from codesign.path.geometry import StraightLineIK, spline_segment
from codesign.path.spec import load_path_file
from codesign.records.catalogue import default_catalogue

ROOT = Path(__file__).resolve().parents[1]
CYCLE = ROOT / "problems" / "ur5e_cycle_gen2.toml"

BASE = """[path]
unit = "deg"
start = [0, -90, 90, -90, -90, 0]
[[path.segments]]
to = [45, -80, 80, -90, -90, 0]
region = "chest"
"""


def _load(tmp_path, text):
    f = tmp_path / "p.toml"
    f.write_text(text)
    return load_path_file(f, 6, default_catalogue())


def test_degrees_and_radians_agree(tmp_path):
    deg = _load(tmp_path, BASE)
    rad = _load(tmp_path, BASE.replace('"deg"', '"rad"').replace("[0, -90, 90, -90, -90, 0]",
                str([math.radians(x) for x in (0, -90, 90, -90, -90, 0)])).replace(
                "[45, -80, 80, -90, -90, 0]", str([math.radians(x) for x in (45, -80, 80, -90, -90, 0)])))
    assert np.allclose(deg.start, rad.start) and np.allclose(deg.segments[0].to, rad.segments[0].to)
    assert deg.segments[0].region == "chest"


@pytest.mark.parametrize("edit, field", [
    (lambda t: t.replace('unit = "deg"\n', ''), "path.unit"),
    (lambda t: t.replace('"deg"', '"grad"'), "path.unit"),
    (lambda t: t.replace("start = [0, -90, 90, -90, -90, 0]", "start = [0, -90, 90]"), "path.start"),
    (lambda t: t.replace('region = "chest"', 'region = "elbow"'), "path.segments[0].region"),
    (lambda t: t.replace('region = "chest"', 'region = "chest"\ndwell_s = -1'), "path.segments[0].dwell_s"),
    (lambda t: t.replace('region = "chest"', 'region = "chest"\nspeed = 1'), "path.segments[0].speed"),
    (lambda t: t.replace('region = "chest"', 'region = "chest"\nstraight = true\nvia = [[10, -85, 85, -90, -90, 0]]'),
     "path.segments[0].via"),
    (lambda t: t.replace("to = [45, -80, 80, -90, -90, 0]", "to = [0, -90, 90, -90, -90, 0]"), "path.segments[0].to"),
    (lambda t: t.replace("[path]", "[path]\ngrid_points = 2"), "path.grid_points"),
])
def test_bad_input_is_one_line_naming_file_and_field(tmp_path, edit, field):
    with pytest.raises(DataError) as exc:
        _load(tmp_path, edit(BASE))
    msg = str(exc.value)
    assert "\n" not in msg and "p.toml" in msg and f"'{field}'" in msg


def test_spline_passes_through_waypoints_and_matches_its_derivative():
    W = np.radians([[0, -90, 90, -90, -90, 0], [20, -100, 95, -80, -90, 10], [45, -80, 80, -90, -90, 0]])
    g = spline_segment(W, 400)
    assert np.allclose(g.q[0], W[0]) and np.allclose(g.q[-1], W[-1])
    assert np.min(np.linalg.norm(g.q - W[1], axis=1)) < 1e-2      # passes the via point (grid resolution)
    fd = np.gradient(g.q, g.s, axis=0)
    assert np.allclose(fd[1:-1], g.dq[1:-1], atol=2e-4)
    assert np.allclose(np.gradient(g.dq, g.s, axis=0)[1:-1], g.ddq[1:-1], atol=5e-3)


def test_spline_grid_kept_in_the_cache_is_scipys_and_a_damaged_entry_is_recomputed(tmp_path, monkeypatch):
    """The grid of a segment with a via point comes from the cache on a second call, bit for bit
    SciPy's CubicSpline (natural, chord-length knots); a damaged entry is recomputed, not read."""
    from scipy.interpolate import CubicSpline
    monkeypatch.setenv("CODESIGN_CACHE", str(tmp_path))         # a private cache: its entry is damaged below
    W = np.radians([[0, -90, 90, -90, -90, 0], [20, -100, 95, -80, -90, 10], [45, -80, 80, -90, -90, 0]])
    u = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(W, axis=0), axis=1))])
    cs = CubicSpline(u / u[-1], W, bc_type="natural", axis=0)
    s = np.linspace(0.0, 1.0, 31)
    first = spline_segment(W, 30)
    (entry,) = (tmp_path / "path_splines").iterdir()
    kept = spline_segment(W, 30)
    for g in (first, kept):
        assert np.array_equal(g.q, cs(s)) and np.array_equal(g.dq, cs(s, 1)) and np.array_equal(g.ddq, cs(s, 2))
    entry.write_bytes(entry.read_bytes()[:100])                 # cut short
    again = spline_segment(W, 30)
    assert np.array_equal(again.ddq, cs(s, 2))
    assert spline_segment(W, 31).q.shape == (32, 6)             # another N: another entry, not this one's


def test_straight_segment_keeps_the_tool_on_the_line():
    """IK: the tool point lies on the straight line; q' and q'' match finite differences of the IK."""
    model = ArmModel(None, "hd")
    p = model.design()
    ik = StraightLineIK(model, p)
    qa, qb = np.radians([-30, -100, 100, -90, -90, 0]), np.radians([-30, -80, 110, -120, -90, 0])
    g = ik.segment(qa, qb, 200)
    X = np.array([np.array(ik.f_pose(q, p)[0]).ravel() for q in g.q])
    d = X[-1] - X[0]
    off = (X - X[0]) - np.outer((X - X[0]) @ d / (d @ d), d)
    assert np.max(np.linalg.norm(off, axis=1)) < 1e-8
    assert np.allclose(np.gradient(g.q, g.s, axis=0)[1:-1], g.dq[1:-1], atol=2e-4)
    assert np.allclose(np.gradient(g.dq, g.s, axis=0)[2:-2], g.ddq[2:-2], atol=2e-3)


def test_shipped_cycle_loads_with_its_path():
    from codesign.problem.loader import load_problem
    prob = load_problem(CYCLE)
    assert prob.objective.kind == "cycle_time" and len(prob.task_path.segments) == 6
    assert {s.region for s in prob.task_path.segments} == {"hands_and_fingers", "chest", "abdomen"}


def test_cycle_time_objective_needs_a_path(tmp_path):
    from codesign.problem.loader import load_problem
    text = CYCLE.read_text()
    f = tmp_path / "x.toml"
    f.write_text(text[:text.index("# The task path")])
    with pytest.raises(DataError, match="'objective.kind'"):
        load_problem(f)


@pytest.mark.slow
def test_cli_evaluate_path_writes_the_profile(tmp_path):
    """End to end: the profile's times, speeds and limits are consistent with each other."""
    from codesign.cli import main
    path = tmp_path / "path.toml"
    path.write_text(BASE.replace("[path]", "[path]\ngrid_points = 20\npayload_kg = 1.0"))
    out = tmp_path / "out"
    assert main(["evaluate", "--path", str(path), "--tech", "gen2", "--ratio", "40", "--out", str(out)]) == 0
    res = json.loads((out / "path.json").read_text())
    import pandas as pd
    tab = pd.read_csv(out / "profile.csv")
    assert res["cycle_time_s"] == pytest.approx(tab["t_s"].iloc[-1], rel=1e-9)
    assert np.all(tab["tool_speed_m_s"] <= tab["permissible_speed_m_s"] * (1 + 1e-6))
    assert np.all(np.abs(tab[[f"qd{j}_rad_s" for j in range(1, 7)]].to_numpy())
                  <= tab[[f"qd{j}_limit_rad_s" for j in range(1, 7)]].to_numpy() * (1 + 1e-6))
    assert 0 < res["shorter_cycle_than_hd_100"] == pytest.approx(1 - res["cycle_time_s"] / res["hd_100_cycle_time_s"])
    assert (out / "profile.png").stat().st_size > 1000
    assert set(tab["limiting"]) - {"rest"}
    # a second run into the same folder replaces it whole; a folder of other files is refused
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "x.txt").write_text("x")
    assert main(["evaluate", "--path", str(path), "--tech", "gen2", "--out", str(tmp_path / "foreign")]) == 2


@pytest.mark.slow
@pytest.mark.subprocess
def test_sigterm_leaves_an_earlier_result_intact(tmp_path):
    """SIGTERM during `evaluate --path`: exit 143, the earlier folder exactly as it was."""
    import os
    import signal
    import subprocess
    import sys
    import time
    path = tmp_path / "path.toml"
    # 600 intervals: some 30 s of work even with a warm cache, so the signal lands in the middle of it
    path.write_text(BASE.replace('unit = "deg"', 'unit = "deg"\ngrid_points = 600'))
    out = tmp_path / "out"
    out.mkdir()
    (out / "path.json").write_text('{"earlier": true}')
    proc = subprocess.Popen([sys.executable, "-m", "codesign.cli", "evaluate", "--path", str(path), "--tech", "gen2",
                             "--out", str(out)], cwd=ROOT, env=os.environ.copy(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    t = time.monotonic()
    while time.monotonic() - t < 60:            # until the child catches SIGTERM (its handlers are installed)
        status = Path(f"/proc/{proc.pid}/status").read_text()
        if int(next(ln for ln in status.splitlines() if ln.startswith("SigCgt:")).split()[1], 16) & (
                1 << (signal.SIGTERM - 1)):
            break
        time.sleep(0.05)
    time.sleep(3)
    assert proc.poll() is None, "the evaluation ended before the signal"
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=300) == 143
    assert [p.name for p in out.iterdir()] == ["path.json"]
    assert (out / "path.json").read_text() == '{"earlier": true}'
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out.")]    # no staging folder left


def test_pareto_sweeps_the_cycle_time_bound_of_the_path():
    """The front's quantity max_cycle_time_s sets [path], leaves [task] alone, and is refused
    on a problem without a [path]."""
    from codesign.errors import InputError
    from codesign.problem.loader import load_problem
    from codesign.study.pareto import _with_value, trace
    prob = load_problem(ROOT / "problems" / "ur5e_cycle_pareto_gen2.toml")
    assert prob.objective.kind == "M_gm_smooth" and prob.task_path.max_cycle_time_s == 3.0
    moved = _with_value(prob, "max_cycle_time_s", 3.4)
    assert moved.task_path.max_cycle_time_s == 3.4 and moved.task is None
    assert moved.task_path.segments == prob.task_path.segments
    with pytest.raises(InputError, match=r"needs a \[path\]"):
        trace(load_problem(ROOT / "problems" / "ur5e_task_gen2.toml"), "max_cycle_time_s", [3.0], "unused")


def test_hd_yardstick_is_kept_for_the_same_inputs_only(tmp_path, monkeypatch):
    """hd_100_yardstick keeps HD 100:1's cycle time per arm, readings, catalogue, path and grid: the
    same inputs (another bound max_cycle_time_s among them) solve no profile again and give the first
    answer's time; another grid or other readings are solved anew, and the kept time is the one a
    fresh solve gives."""
    import dataclasses

    import codesign.path.cycle as cycle
    spec = _load(tmp_path, BASE)
    model = ArmModel(None, "gen2")
    built = []
    real = cycle.PathCycle

    class Counting(real):
        def __init__(self, *a, **k):
            built.append(a[3] if len(a) > 3 else k.get("grid_points"))
            super().__init__(*a, **k)
    monkeypatch.setattr(cycle, "PathCycle", Counting)
    monkeypatch.setattr(cycle, "_YARDSTICKS", type(cycle._YARDSTICKS)())
    first = cycle.hd_100_yardstick(model, spec, 12, 1.0)
    again = cycle.hd_100_yardstick(model, dataclasses.replace(spec, max_cycle_time_s=9.0), 12, 2.0)
    assert built == [12]                                            # kept: no second profile
    assert again["hd_100_cycle_time_s"] == first["hd_100_cycle_time_s"] > 0
    assert again["cycle_time_ratio_to_hd_100"] == pytest.approx(2.0 / first["hd_100_cycle_time_s"])
    other_grid = cycle.hd_100_yardstick(model, spec, 16, 1.0)
    other_readings = cycle.hd_100_yardstick(ArmModel(None, "gen2", model.readings.replace(contact="quasi_static")),
                                            spec, 12, 1.0)
    assert built == [12, 16, 12]
    hd = ArmModel(None, "hd", model.readings)
    fresh = real(hd, spec, hd.design(ratio=100.0), 12).solve(hd.design(ratio=100.0), warm=False)[0]
    assert fresh.time_s == pytest.approx(first["hd_100_cycle_time_s"], rel=1e-9)
    assert other_grid["hd_100_cycle_time_s"] != first["hd_100_cycle_time_s"]
    assert other_readings["hd_100_cycle_time_s"] != first["hd_100_cycle_time_s"]
