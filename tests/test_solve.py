"""Design problems solved with IPOPT: against a dense sweep, KKT conditions, infeasibility, determinism."""
import json

import numpy as np
import pytest

from codesign.cli import main
from codesign.problem import load_problem
from codesign.solve import DesignNLP, solve

SAMPLE = "[sample]\nn_raw = 5000\nseed = 3\n"


def _problem(tmp_path, body, name="t"):
    path = tmp_path / f"{name}.toml"
    path.write_text(f'[problem]\nname = "{name}"\n' + body + SAMPLE)
    return load_problem(path)


GLOBAL = """technology = "{tech}"
[variables.gear_ratio]
lower = {lo}
upper = {hi}
initial = {x0}
unit = "-"
[objective]
kind = "M_gm_smooth"
region = "chest"
smoothing = 0.03
[solver]
multistart = 3
"""


@pytest.mark.slow
@pytest.mark.parametrize("tech,lo,hi,x0", [("gen2", 5.0, 200.0, 30.0), ("hd", 50.0, 160.0, 60.0)])
def test_global_ratio_matches_dense_sweep(tmp_path, tech, lo, hi, x0):
    prob = _problem(tmp_path, GLOBAL.format(tech=tech, lo=lo, hi=hi, x0=x0))
    res = solve(prob, tmp_path / "out", progress=lambda *a: None)
    assert res["status"] == "converged"
    nlp = DesignNLP(prob)
    grid = np.linspace(lo, hi, 801)
    vals = np.array([nlp.metric_value([r])[0] for r in grid])
    k = int(np.argmin(vals))
    # not worse than the sweep, and at the sweep's optimum (within two grid steps)
    assert res["objective"] <= vals[k] * (1 + 1e-9)
    assert abs(res["design"]["gear_ratio"] - grid[k]) <= 2 * (grid[1] - grid[0]) or res["objective"] < vals[k]
    # the reported objective is the surrogate at the reported design
    assert nlp.metric_value([res["design"]["gear_ratio"]])[0] == pytest.approx(res["objective"], rel=1e-10)
    out = json.loads((tmp_path / "out" / "result.json").read_text())
    for key in ("status", "objective", "design", "metrics", "solver", "provenance"):
        assert key in out
    for key in ("M_gm_kg", "R_100_HD", "safe_speed_m_s", "reachable_fraction", "median_achievable_safe_speed_m_s"):
        assert key in out["metrics"]
    assert out["provenance"]["problem_sha256"] == prob.sha256
    assert len(out["solver"]["starts"]) == 3


PER_JOINT = """technology = "gen2"
[variables.gear_ratios]
lower = 5.0
upper = 200.0
initial = 40.0
unit = "-"
[objective]
kind = "M_gm_smooth"
region = "chest"
smoothing = 0.03
[solver]
multistart = 2
"""


@pytest.mark.slow
def test_per_joint_optimum_satisfies_kkt_and_beats_global(tmp_path):
    prob = _problem(tmp_path, PER_JOINT, "pj")
    res = solve(prob, tmp_path / "pj", progress=lambda *a: None)
    assert res["status"] == "converged"
    nlp = DesignNLP(prob)
    x = np.array(res["design"]["gear_ratios"])
    f, g = nlp.metric_value(x)
    # analytic gradient against central differences
    for k in range(6):
        h = 1e-5 * x[k]
        xp, xm = x.copy(), x.copy()
        xp[k] += h
        xm[k] -= h
        fd = (nlp.metric_value(xp)[0] - nlp.metric_value(xm)[0]) / (2 * h)
        assert fd == pytest.approx(g[k], rel=1e-4, abs=1e-8)
    # KKT for bound constraints: zero gradient inside, correct sign at an active bound
    scale = f / (200.0 - 5.0)
    for k in range(6):
        if x[k] <= 5.0 + 1e-6:
            assert g[k] >= -1e-6 * scale
        elif x[k] >= 200.0 - 1e-6:
            assert g[k] <= 1e-6 * scale
        else:
            assert abs(g[k]) <= 1e-3 * scale, (k, g[k], scale)
    glob = _problem(tmp_path, GLOBAL.format(tech="gen2", lo=5.0, hi=200.0, x0=30.0), "gl")
    best_global = solve(glob, tmp_path / "gl", progress=lambda *a: None)["objective"]
    assert res["objective"] <= best_global * (1 + 1e-9)


INFEASIBLE = """technology = "gen2"
[variables.gear_ratio]
lower = 5.0
upper = 200.0
initial = 50.0
unit = "-"
[variables.torques]
lower = 5.0
upper = 20.0
initial = 10.0
unit = "N m"
[objective]
kind = "M_gm_smooth"
region = "chest"
[constraints]
payload_kg = 50.0
[solver]
multistart = 2
"""


def test_infeasible_problem_is_reported_infeasible(tmp_path, capsys):
    path = tmp_path / "inf.toml"
    path.write_text('[problem]\nname = "inf"\n' + INFEASIBLE + SAMPLE)
    rc = main(["solve", str(path), "--out", str(tmp_path / "o"), "--quiet"])
    assert rc == 3
    assert "NOT CONVERGED" in capsys.readouterr().err
    res = json.loads((tmp_path / "o" / "result.json").read_text())
    assert res["status"] == "infeasible"
    assert res["design"] is None and res["metrics"] is None and res["objective"] is None
    assert all(s["status"] == "infeasible" for s in res["solver"]["starts"])


@pytest.mark.slow
def test_results_are_deterministic(tmp_path):
    prob = _problem(tmp_path, PER_JOINT, "det")
    a = solve(prob, tmp_path / "a", progress=lambda *a: None)
    b = solve(prob, tmp_path / "b", progress=lambda *a: None)
    assert a["objective"] == b["objective"]
    assert a["design"] == b["design"]
    assert [s["x"] for s in a["solver"]["starts"]] == [s["x"] for s in b["solver"]["starts"]]


SPEED = """technology = "gen3"
wrist_delocalised = true
[variables.gear_ratios]
lower = 5.0
upper = 200.0
initial = 60.0
unit = "-"
[variables.wrist_position]
lower = 0.0
upper = 1.0
initial = 0.5
unit = "-"
[variables.torques]
lower = [20.0, 20.0, 20.0, 5.0, 5.0, 5.0]
upper = [300.0, 300.0, 300.0, 60.0, 60.0, 60.0]
initial = [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
unit = "N m"
[objective]
kind = "achievable_safe_speed"
region = "hands_and_fingers"
smoothing = 0.03
[constraints]
payload_kg = 5.0
min_reachable_fraction = 0.3
[solver]
multistart = 2
"""


@pytest.mark.slow
def test_speed_codesign_respects_its_constraints(tmp_path):
    prob = _problem(tmp_path, SPEED, "speed")
    res = solve(prob, tmp_path / "s", progress=lambda *a: None)
    assert res["status"] == "converged"
    nlp = DesignNLP(prob)
    x = np.concatenate([res["design"]["gear_ratios"], [res["design"]["wrist_position"]], res["design"]["torques"]])
    p = nlp.p_of_x(x)
    # torque requirement holds at the optimum (independent check from the gravity torque)
    import casadi as ca
    from codesign.model.arm_model import TORQUE_POSES
    for q in TORQUE_POSES:
        tau = np.array(ca.Function("t", [nlp.model.p], [nlp.model.gravity_torque(q, 5.0)])(p)).ravel()
        assert np.all(np.array(res["design"]["torques"]) >= np.abs(tau) * (1 - 1e-6))
    # reachable fraction constraint (smoothed in the NLP; exact value close to it)
    assert nlp.metric_value(x, "reachable_fraction")[0] >= 0.3 - 1e-6
    # better than the initial design
    assert res["objective"] >= nlp.metric_value(nlp.x_init)[0]


@pytest.mark.slow
def test_failed_solve_leaves_no_stale_files(tmp_path):
    ok = _problem(tmp_path, GLOBAL.format(tech="gen2", lo=5.0, hi=200.0, x0=30.0), "ok")
    out = tmp_path / "same"
    solve(ok, out, progress=lambda *a: None, figure=False)        # the report's solves: no figure
    assert json.loads((out / "result.json").read_text())["status"] == "converged"
    assert not (out / "distribution.png").exists()
    solve(ok, out, progress=lambda *a: None)
    assert (out / "distribution.png").exists()
    path = tmp_path / "inf.toml"
    path.write_text('[problem]\nname = "inf"\n' + INFEASIBLE + SAMPLE)
    res = solve(load_problem(path), out, progress=lambda *a: None)
    assert res["status"] == "infeasible"
    assert not (out / "distribution.png").exists()          # the earlier optimum's figure is gone
    assert json.loads((out / "result.json").read_text())["status"] == "infeasible"
    log = (out / "solve.log").read_text()
    assert log.count("===== start") == 2 and log.count("This is Ipopt") <= 2


def test_smooth_minimum_is_finite_at_small_smoothing(small_sample):
    from codesign.records.catalogue import default_catalogue
    region = default_catalogue().region
    from codesign.metric.evaluator import WorkspaceEvaluator
    from codesign.model import ArmModel
    model = ArmModel(technologies="gen2")
    for eps in (0.002, 0.02):
        ev = WorkspaceEvaluator(model, small_sample, region=region("chest"), smoothing=eps)
        for p in (model.design(ratio=5.0, reach_scale=1.5), model.design(ratio=200.0, reach_scale=0.6)):
            sp = ev.speeds(p)
            for k in ("v_reach_smooth", "achievable_smooth"):
                assert np.all(np.isfinite(sp[k])) and np.all(sp[k] > 0)
            assert np.all(sp["v_reach_smooth"] <= sp["v_reach"] * (1 + 1e-12))
            assert np.all(sp["v_reach_smooth"] >= sp["v_reach"] * 7.0 ** (-eps) * (1 - 1e-12))
            v, g = ev.objective(p, "achievable_safe_speed", eps)
            assert np.isfinite(v) and np.all(np.isfinite(g))


def test_bound_reason_is_reported_and_silences_the_bound_warning(tmp_path, run_cli):
    """A Gen2 ratio capped at 12:1 (its M_gm optimum is near 57:1, a sweep shows it) ends on the upper
    bound; the file's upper_reason comes back in the explanation and on the console, and only the
    bound without a reason (torques, lower) warns."""
    body = GLOBAL.format(tech="gen2", lo=5.0, hi=12.0, x0=8.0).replace(
        'unit = "-"\n', 'unit = "-"\nupper_reason = "a stated gearbox range"\n', 1)
    body = body.replace("[objective]", '[variables.torques]\nlower = 150.0\nupper = 300.0\ninitial = 200.0\n'
                                       'unit = "N m"\n[objective]').replace("multistart = 3", "multistart = 1")
    path = tmp_path / "reason.toml"
    path.write_text('[problem]\nname = "reason"\n' + body + SAMPLE)
    rc, out, _ = run_cli("solve", path, "--out", tmp_path / "o")
    assert rc == 0
    res = json.loads((tmp_path / "o" / "result.json").read_text())
    on = {b["variable"]: b for b in res["explanation"]["variables_on_bounds"]}
    assert on["gear_ratio"]["bound"] == "upper" and on["gear_ratio"]["reason"] == "a stated gearbox range"
    assert "why this bound: a stated gearbox range" in out
    torque_bounds = [n for n in on if n.startswith("torques")]
    assert torque_bounds and all(on[n]["reason"] == "" for n in torque_bounds)
    warned = " ".join(res.get("warnings", []))
    assert "gear_ratio" not in warned and any(n in warned for n in torque_bounds)
