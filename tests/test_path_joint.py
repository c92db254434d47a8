"""The cycle co-design as one NLP (codesign.path.joint): against the fixed-design TOPP
(codesign.path.topp, a different transcription in s_dot) at fixed designs, and its optimum
re-evaluated by that TOPP and by toppra with Pinocchio's RNEA."""
import re
from pathlib import Path

import numpy as np
import pytest

from codesign.model import ArmModel
from codesign.path.cycle import PathCycle
from codesign.path.joint import FixedDesignProfile
from codesign.path.spec import load_path_file
from codesign.problem import load_problem

ROOT = Path(__file__).resolve().parent.parent
CYCLE = ROOT / "problems" / "ur5e_cycle_gen2.toml"


@pytest.fixture(scope="module")
def gen2_cycle():
    model = ArmModel("ur5e", "gen2")
    spec = load_path_file(CYCLE, model.n, model.catalogue)
    p = model.design(ratio=40.0)
    return model, spec, PathCycle(model, spec, p, grid_points=6)


@pytest.mark.slow
@pytest.mark.parametrize("ratio", [40.0, 12.0])
def test_fixed_design_time_equals_the_topp(gen2_cycle, ratio):
    """At a fixed design, the one-NLP transcription (b = s_dot^2, from a slow start) finds the TOPP's
    time far within the grid's declared tolerance, and its profile satisfies the TOPP's own rows."""
    model, spec, cyc = gen2_cycle
    p = model.design(ratio=ratio)
    topp = cyc.solve(p, warm=False)[0]
    assert topp.converged
    T, b, status = FixedDesignProfile(cyc).solve(p)
    assert status == "Solve_Succeeded"
    assert abs(T - topp.time_s) / topp.time_s < 0.1 * spec.convergence_tolerance
    Y, D = cyc.program.values(p)
    P = cyc.nlp.parameters(Y, D)
    rows = np.array(cyc.nlp.f_rows(cyc.nlp.lifted(np.sqrt(np.maximum(b, 0.0)), P), P)).ravel()
    ineq = np.ones(rows.size, bool)
    ineq[cyc.nlp.family_slices["lift"]] = False
    assert np.max(rows[ineq]) < 1e-4                 # relative rows: within 0.01 % of every limit
    # the same time from the profile itself, by the TOPP's own time function
    assert float(cyc.nlp.f_time(np.sqrt(np.maximum(b, 0.0)), P)[0]) == pytest.approx(T, rel=1e-3)


def _problem(tmp_path, text, **subs):
    for k, v in subs.items():
        text = re.sub(rf"(?m)^{k} = [^#\n]*", f"{k} = {v} ", text)
    f = tmp_path / "cycle.toml"
    f.write_text(text)
    return load_problem(f)


@pytest.mark.slow
def test_codesign_converges_and_the_topp_confirms_its_time(tmp_path):
    from codesign.solve.multistart import solve
    prob = _problem(tmp_path, CYCLE.read_text(), grid_points=6, multistart=1, n_raw=4000)
    res = solve(prob, progress=lambda s: None)
    assert res.status == "converged" and res.starts[0].return_status == "Solve_Succeeded"
    nlp = res.nlp
    p_opt, p_start = nlp.p_of_x(res.x), nlp.p_of_x(nlp.x_init)
    fresh = PathCycle(nlp.model, prob.task_path, p_start)      # an independent TOPP of the same grid
    t_opt = fresh.solve(p_opt, warm=False)[0]
    t_start = fresh.solve(p_start, warm=False)[0]
    assert t_opt.converged and t_start.converged
    assert res.fun == pytest.approx(t_opt.time_s, rel=1e-3)
    assert res.metrics["cycle_time_s"] == pytest.approx(t_opt.time_s, rel=1e-6)
    assert t_opt.time_s < 0.99 * t_start.time_s                # the co-design shortens the cycle
    # the design satisfies the problem's mass constraint
    assert res.explanation["total_arm_mass_kg"] <= prob.constraints.max_total_mass_kg * (1 + 1e-6)


ONE_SEGMENT = """
[problem]
name = "one_segment_cycle"
arm = "ur5e"
technology = "gen2"

[variables.gear_ratios]
lower = 5.0
upper = 200.0
initial = 40.0
unit = "-"

[parameters]
torques = [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]    # fixed: the RMS row (toppra has none) stays slack

[objective]
kind = "cycle_time"
region = "hands_and_fingers"

[constraints]
motor_speed_limits = true
max_total_mass_kg = 20.6

[solver]
multistart = 1
presolve_poses = 0

[solver.ipopt]
tol = 1e-8

[sample]
n_raw = 4000

[path]
unit = "deg"
start = [-30.0, -100.0, 100.0, -90.0, -90.0, 0.0]
grid_points = 40
payload_kg = 2.0
payload_com_m = [0.0, 0.0, 0.05]
payload_inertia_kg_m2 = [0.004, 0.004, 0.002]

[[path.segments]]
to = [60.0, -70.0, 80.0, -100.0, -80.0, 40.0]
region = "chest"
"""


@pytest.mark.slow
@pytest.mark.pinocchio
def test_codesign_optimum_reevaluated_by_toppra_with_pinocchio(tmp_path):
    """The co-designed design of a one-segment joint-space move, handed to toppra (TOPP-RA) with
    Pinocchio's RNEA, the design's torque and joint speed limits and the same per-point safe path-speed
    bound: toppra's time agrees with the co-design's reported cycle time within the grid's error."""
    pytest.importorskip("pinocchio")
    pytest.importorskip("toppra")
    from test_path_toppra import _pin, _toppra_time
    from codesign.solve.multistart import solve
    prob = _problem(tmp_path, ONE_SEGMENT)
    res = solve(prob, progress=lambda s: None)
    assert res.status == "converged"
    nlp = res.nlp
    p = nlp.p_of_x(res.x)
    n = nlp.model.n
    fine = PathCycle(nlp.model, prob.task_path, p)       # the reported grid, an independent TOPP
    sol, Y, D = fine.solve(p, warm=False)
    assert sol.converged, sol.status
    assert sol.time_s == pytest.approx(res.metrics["cycle_time_s"], rel=1e-6)
    # toppra has neither the RMS row nor the motor envelope's voltage line: fair only where they do not bind
    assert np.max(sol.g[fine.nlp.family_slices["rms"]]) < -1e-3
    gr = fine.grids[0]
    T, w = D[:n], D[2 * n:3 * n]
    limiting = fine.table(sol, Y, D)["limiting"]
    assert not limiting.str.startswith("torque_speed").any(), limiting.value_counts()
    pm, _, data = _pin(nlp.model, p, payload=(2.0, (0.004, 0.004, 0.002), (0.0, 0.0, 0.05)))
    beta = Y[3 * n + 2] / Y[3 * n]

    def vlim(s):
        lim = np.minimum(w, np.abs(gr.dq[0]) * np.interp(s, gr.s, beta))
        return np.vstack([-lim, lim]).T
    t_same = _toppra_time(pm, data, gr, T, vlim, prob.task_path.grid_points)
    t_fine = _toppra_time(pm, data, gr, T, vlim, 400)
    # the reported time against toppra on the same grid: within 1 %
    assert abs(res.fun - t_same) / t_same < 0.01
    # at twice the grid, again within 1 % of toppra on that grid, and closer to toppra's 400-interval time
    N = prob.task_path.grid_points
    t_2N = PathCycle(nlp.model, prob.task_path, p, grid_points=2 * N).solve(p, warm=False)[0]
    assert t_2N.converged
    assert abs(t_2N.time_s - _toppra_time(pm, data, gr, T, vlim, 2 * N)) / t_2N.time_s < 0.01
    assert abs(t_2N.time_s - t_fine) < abs(res.metrics["cycle_time_s"] - t_fine)


def test_a_callback_objective_is_found_and_its_curvature_differenced():
    """The one NLP's Hessian finds a compiled metric's callback behind CasADi's output node and adds
    the forward differences of its exact gradient: a quadratic's Hessian comes back."""
    import casadi as ca
    from codesign.path.joint import _called, _FDHessian
    from codesign.solve.callbacks import MetricCallback
    A = np.array([[2.0, 0.5, 0.0], [0.5, 1.0, -0.3], [0.0, -0.3, 3.0]])
    cb = MetricCallback("objective", lambda z: (0.5 * z @ A @ z, A @ z), 3)
    z = ca.MX.sym("z", 3)
    assert _called(cb(z)) == "objective" and _called(2 * z) is None
    H = np.array(_FDHessian(cb, 3)(np.array([0.2, 0.5, 1.0])))     # z[2] on its upper bound: a step back
    assert np.allclose(H, A, atol=1e-6)
    # another gradient (the metric on a sub-sample) differenced in its place: its curvature, and the
    # callback's own gradient is never called
    B = np.diag([1.0, 4.0, 9.0])
    calls = cb.cached.calls
    H = np.array(_FDHessian(cb, 3, gradient=lambda z: B @ z)(np.array([0.2, 0.5, 1.0])))
    assert np.allclose(H, B, atol=1e-6) and cb.cached.calls == calls


PARETO = ROOT / "problems" / "ur5e_cycle_pareto_gen2.toml"


@pytest.mark.slow
def test_staged_solve_with_a_path_reaches_the_full_sample_optimum(tmp_path):
    """The reverse problem (M_gm minimised under a cycle-time bound) depends on the pose sample, so a
    staged solve applies: the sub-sample NLP carries the speed profile too, the refine warm-starts the
    design part, and the optimum is the full-sample multistart's."""
    from codesign.solve.multistart import solve
    text = PARETO.read_text()
    kw = {"grid_points": 10, "multistart": 1, "n_raw": 12000, "convergence_tolerance": 0.2, "max_cycle_time_s": 3.3}
    prob = _problem(tmp_path, text, **kw)
    full = solve(prob, progress=lambda s: None)
    staged = solve(_problem(tmp_path, text, **kw, presolve_poses=2000), progress=lambda s: None)
    assert full.success and staged.success, (full.message, staged.message)
    assert staged.solver["path"]["kind"] == "staged" and full.solver["path"]["kind"] == "full"
    assert [s.stage for s in staged.starts] == ["presolve", "refine"]
    assert staged.fun == pytest.approx(full.fun, rel=1e-4)          # kg of M_gm, the same sample
    assert staged.metrics["cycle_time_s"] <= prob.task_path.max_cycle_time_s * (1 + 1e-3)
    assert np.allclose(staged.x, full.x, rtol=2e-2, atol=1e-2 * (np.abs(full.x).max()))


@pytest.mark.slow
def test_a_warm_staged_solve_with_a_path_runs_on_the_full_sample(tmp_path, monkeypatch):
    """The next point of a front (warm from the last one's SolveResult.warm_state): with a [path] the
    warm start runs on the full sample (staged.WARM_PATH_ON_FULL_SAMPLE), from the last point's
    full-sample refine, with no sub-sample stage; it lands where the sub-sample route and a cold
    staged solve of the same problem land. A warm state of another layout leaves the staged cold
    starts to run."""
    import dataclasses

    from codesign.solve import staged
    from codesign.solve.multistart import solve
    kw = {"grid_points": 10, "multistart": 1, "n_raw": 12000, "convergence_tolerance": 0.2, "presolve_poses": 2000}
    first = solve(_problem(tmp_path, PARETO.read_text(), **kw, max_cycle_time_s=3.3), progress=lambda s: None)
    assert first.success, first.message
    warm = first.warm_state()
    refine = [s for s in first.starts if s.stage == "refine"][-1]
    assert np.array_equal(warm["x"], refine.solution["x"])       # the full-sample optimum, not the sub-sample's
    nxt = _problem(tmp_path, PARETO.read_text(), **kw, max_cycle_time_s=3.4)
    x_prev = np.array(first.x)
    pos, variables = 0, []
    for v in nxt.variables:                              # started from the last optimum, as pareto.trace does
        variables.append(dataclasses.replace(v, initial=x_prev[pos:pos + v.size]))
        pos += v.size
    nxt = dataclasses.replace(nxt, variables=tuple(variables))
    direct = solve(nxt, progress=lambda s: None, warm=warm)
    assert direct.success, direct.message
    assert [s.stage for s in direct.starts] == ["refine"]
    assert direct.solver["presolve"]["warm_on_full_sample"] is True
    assert direct.starts[0].iterations < 40
    # in the scales the last point was solved in (its profile's and multipliers'), not its own start's
    assert np.array_equal(direct.starts[0].solution["profile_scales"], warm["profile_scales"])
    assert not np.allclose(direct.nlp.joint.parameter_values()[:len(warm["profile_scales"])], warm["profile_scales"])
    cold = solve(nxt, progress=lambda s: None)
    assert [s.stage for s in cold.starts] == ["presolve", "refine"]
    assert direct.fun == pytest.approx(cold.fun, rel=1e-5)          # kg of M_gm, the same sample
    assert direct.metrics["cycle_time_s"] <= 3.4 * (1 + 1e-3)
    monkeypatch.setattr(staged, "WARM_PATH_ON_FULL_SAMPLE", False)
    via_sub = solve(nxt, progress=lambda s: None, warm=first.warm_state())
    assert [s.stage for s in via_sub.starts] == ["presolve", "refine"]
    assert via_sub.fun == pytest.approx(direct.fun, rel=1e-5)
    monkeypatch.setattr(staged, "WARM_PATH_ON_FULL_SAMPLE", True)
    other = {**warm, "lam_g": np.zeros(len(warm["lam_g"]) + 1)}       # not this NLP's rows
    fallback = solve(nxt, progress=lambda s: None, warm=other)
    assert [s.stage for s in fallback.starts] == ["presolve", "refine"]
    assert fallback.fun == pytest.approx(cold.fun, rel=1e-6)
    # one that ends unconverged is recorded, and the staged cold starts run (not the sub-sample's warm start)
    real = staged.warm_start

    def stalls(nlp, *a, stage="full", **k):
        st, text = real(nlp, *a, stage=stage, **k)
        if stage == "refine":            # as if IPOPT had stopped at its iteration limit
            st = dataclasses.replace(st, status="Maximum_Iterations_Exceeded", return_status="Maximum_Iterations_Exceeded")
        return st, text
    monkeypatch.setattr(staged, "warm_start", stalls)
    stalled = solve(nxt, progress=lambda s: None, warm=warm)
    assert [s.stage for s in stalled.starts] == ["refine", "presolve", "refine"]
    assert stalled.starts[0].return_status == "Maximum_Iterations_Exceeded"
    assert stalled.success and stalled.fun == pytest.approx(cold.fun, rel=1e-6)
    labels = [line for line in stalled.log.splitlines() if line.startswith("=====")]
    assert labels[0].startswith("===== warm start 1/1 (") and labels[1].startswith("===== start 1/1 (")


@pytest.mark.slow
def test_a_refine_takes_the_metrics_curvature_from_the_sub_sample(tmp_path):
    """A staged refine with a [path] (exact Hessian) differences the metric's gradient on the
    sub-sample NLP (curvature_from = its metric_gradients), not on its own sample: its own gradient is computed once per
    iterate, the sub-sample's once per variable and iterate; the optimum is the one with its own
    curvature, within the refine's tolerance."""
    from codesign.solve.nlp import DesignNLP
    from codesign.solve.staged import presolve_band, subsample
    prob = _problem(tmp_path, PARETO.read_text(), grid_points=10, n_raw=8000, multistart=1, max_cycle_time_s=3.3,
                    convergence_tolerance=0.2)
    own = DesignNLP(prob)
    own.build()
    z0 = own.starts()[0]
    ref = own.solve_from(0, z0)
    nlp = DesignNLP(prob, evaluator=own.ev)
    sub = DesignNLP(prob, evaluator=nlp.ev.for_sample(subsample(nlp.sample, 1500)), f_scale=nlp.f_scale,
                    eps=presolve_band(nlp.eps, nlp.sample.n, 1500))
    sub.build()
    nlp.build(curvature_from=sub.metric_gradients)
    st = nlp.solve_from(0, z0)
    assert ref.return_status == st.return_status == "Solve_Succeeded"
    mine, theirs = nlp.built.objective.cached, sub.built.objective.cached
    assert mine.gradient_calls <= st.iterations + 3               # one gradient per iterate
    assert theirs.gradient_calls >= nlp.nx * st.iterations        # the differences: n per Hessian
    assert st.objective == pytest.approx(ref.objective, rel=1e-5)
    assert np.allclose(st.x, ref.x, atol=1e-3 * np.abs(ref.x).max())


@pytest.mark.slow
def test_a_whole_solve_takes_the_objectives_curvature_from_a_sub_sample(tmp_path, monkeypatch):
    """A [path] problem solved whole on a sample of at least 4 x 2,000 poses differences its
    objective's gradient on a 2,000-pose sub-sample for the Hessian (staged.subsample_curvature, which
    codesign.solve.multistart passes to the build): its own gradient once per iterate; the optimum
    is the one with its own curvature within the tolerance; a smaller sample, or
    CURVATURE_FROM_SUBSAMPLE off, keeps its own."""
    from codesign.solve import staged
    from codesign.solve.multistart import solve
    from codesign.solve.nlp import DesignNLP
    prob = _problem(tmp_path, PARETO.read_text(), grid_points=10, n_raw=13000, multistart=1, max_cycle_time_s=3.3,
                    convergence_tolerance=0.2)
    res = solve(prob, progress=lambda s: None)
    assert res.success and res.solver["path"]["kind"] == "full"
    nlp = res.nlp
    assert nlp.sample.n >= staged.MIN_RATIO * staged.CURVATURE_POSES
    assert nlp.built.objective.cached.gradient_calls <= res.starts[0].iterations + 3     # once per iterate
    monkeypatch.setattr(staged, "CURVATURE_FROM_SUBSAMPLE", False)
    assert staged.subsample_curvature(nlp) is None
    own = DesignNLP(prob, evaluator=nlp.ev)
    own.build()
    ref = own.solve_from(0, own.starts()[0])
    assert own.built.objective.cached.gradient_calls >= own.nx * ref.iterations      # n per Hessian
    assert ref.return_status == "Solve_Succeeded"
    assert res.fun == pytest.approx(ref.objective, rel=1e-5)
    monkeypatch.setattr(staged, "CURVATURE_FROM_SUBSAMPLE", True)
    small = DesignNLP(prob, evaluator=nlp.ev.for_sample(staged.subsample(nlp.sample, 7000)))
    assert staged.subsample_curvature(small) is None          # 7,000 < 4 x 2,000 poses
    assert set(staged.subsample_curvature(nlp)) == {"objective"}


@pytest.mark.slow
def test_rebuilds_share_the_profiles_derivatives_and_solve_alike(tmp_path, monkeypatch):
    """A second build of the same NLP (a staged solve's refine, a rebuild), and a build from another
    start design or at another cycle-time bound (a Pareto front's next point: other scales and
    numbers, which are the NLP's parameters), take the SX Jacobian and Hessian of the profile's cheap
    parts from the first (codesign.path.joint._derived, keyed by the expressions' content) instead of
    deriving them again; a solve with them is bit-identical to one that derives its own; another grid
    (other expressions) derives anew."""
    import dataclasses
    from codesign.path import joint
    from codesign.solve.nlp import DesignNLP
    prob = _problem(tmp_path, PARETO.read_text(), grid_points=4, n_raw=3000, multistart=1, max_cycle_time_s=3.3,
                    max_iter=6)                            # 6 iterations tell bit-identity apart
    made = []

    def counted(f, kind, make):
        return original(f, kind, lambda sx: made.append(kind) or make(sx))
    original = joint._derived
    monkeypatch.setattr(joint, "_derived", counted)
    monkeypatch.setattr(joint, "DERIVED_ON_DISK", False)      # this process's store alone (the disk's: below)
    joint._DERIVED.clear()

    def solved(problem):
        nlp = DesignNLP(problem)
        nlp.build()
        return nlp.solve_from(0, nlp.starts()[0])
    moved = dataclasses.replace(prob, task_path=dataclasses.replace(prob.task_path, max_cycle_time_s=3.4),
                                variables=tuple(dataclasses.replace(v, initial=np.clip(np.asarray(v.initial) * 1.1,
                                                                                       v.lower, v.upper))
                                                for v in prob.variables))
    first, first_moved = solved(prob), solved(moved)
    again = solved(prob)
    assert sorted(made) == ["hessian", "jacobian"]          # derived once for all three
    monkeypatch.setattr(joint, "DERIVED_KEPT", 0)          # nothing kept: every build derives its own
    joint._DERIVED.clear()
    own, own_moved = solved(prob), solved(moved)
    assert len(made) == 6 and not joint._DERIVED
    for a, b in ((again, first), (own, first), (own_moved, first_moved)):
        assert a.return_status == b.return_status and a.iterations == b.iterations == 6
        assert a.x == b.x and a.objective == b.objective
    assert first_moved.x != first.x                        # the moved start is another solve
    monkeypatch.setattr(joint, "DERIVED_KEPT", 4)
    DesignNLP(prob).build()
    DesignNLP(dataclasses.replace(prob, task_path=dataclasses.replace(prob.task_path, grid_points=5))).build()
    assert len(made) == 10                                 # the first again, then the other grid's own


@pytest.mark.slow
def test_the_profiles_derivatives_are_kept_on_disk_for_the_next_process(tmp_path, monkeypatch, capsys):
    """The derived Jacobian and Hessian of the profile's cheap parts are stored in the cache
    (codesign.infra.cache.cached_function) and a process without them in memory (here: its store
    cleared) loads them instead of deriving, to a bit-identical solve, and without expanding the MX
    functions again (a record names each MX graph's expansion); a damaged entry or record is
    derived (or expanded) again and replaced."""
    from codesign.infra import cache
    from codesign.path import joint
    from codesign.solve.nlp import DesignNLP
    real_store = cache._store
    disk, graphs = tmp_path / "derivatives", tmp_path / "graphs"

    def store(kind):                      # the derivatives in folders of their own, the libraries as usual
        folder = {"joint_derivatives": disk, "joint_derivative_graphs": graphs}.get(kind)
        if folder is None:
            return real_store(kind)
        folder.mkdir(exist_ok=True)
        return folder
    monkeypatch.setattr(cache, "_store", store)
    prob = _problem(tmp_path, PARETO.read_text(), grid_points=4, n_raw=3000, multistart=1, max_cycle_time_s=3.3,
                    max_iter=6)
    made, expanded = [], []

    class Counting:                       # the MX function, its expansions counted
        def __init__(self, f, kind):
            self.f, self.kind = f, kind

        def serialize(self):
            return self.f.serialize()

        def expand(self):
            expanded.append(self.kind)
            return self.f.expand()

    def counted(f, kind, make):
        return original(Counting(f, kind), kind, lambda sx: made.append(kind) or make(sx))
    original = joint._derived
    monkeypatch.setattr(joint, "_derived", counted)

    def solved():
        joint._DERIVED.clear()              # as a new process
        nlp = DesignNLP(prob)
        nlp.build()
        return nlp.solve_from(0, nlp.starts()[0])
    first = solved()
    assert sorted(made) == sorted(expanded) == ["hessian", "jacobian"]
    assert len(list(disk.glob("*.casadi.z"))) == 2 and len(list(graphs.glob("*.json"))) == 2
    loaded = solved()
    assert len(made) == 2                  # nothing derived: both loaded
    # a later build in a process assembles other (equal) MX graphs than its first: each graph
    # expanded once, then found by its record
    n_graphs = len(list(graphs.glob("*.json")))
    n_expanded = len(expanded)
    assert n_expanded == n_graphs and n_graphs in (2, 4)
    loaded_again = solved()
    assert len(made) == 2 and len(expanded) == n_expanded   # nothing derived, nothing expanded
    victim = sorted(disk.glob("*.casadi.z"))[0]
    victim.write_bytes(victim.read_bytes()[:100])
    again = solved()
    assert len(made) == 3 and len(expanded) == n_expanded + 1 and "recomputing" in capsys.readouterr().err
    for record in graphs.glob("*.json"):  # records damaged: each graph expanded again, nothing derived
        record.write_text(record.read_text().replace('"content": "', '"content": "0'))
    relinked = solved()
    err = capsys.readouterr().err
    assert len(made) == 3 and len(expanded) == n_expanded + 3
    assert f"cache entry {graphs}" in err and "content hash" in err
    # the two this build read were moved aside and written again (the others, unread, stay as they are)
    assert len(list(graphs.glob("*.json"))) == n_graphs and len(list((graphs / "corrupt").glob("*.json"))) == 2
    # records intact but naming another expansion (whose derivative is not on disk): each graph is
    # expanded, checked against its record, found on disk by its own expansion, and its record mended;
    # nothing is stored under the record's wrong name
    keys = [r.stem for r in graphs.glob("*.json")]
    wrong = "f" * 64
    for key in keys:
        cache.store_record("joint_derivative_graphs", key, {"content": wrong})
    n_files = len(list(disk.glob("*.casadi.z")))
    misnamed = solved()
    assert len(made) == 3 and len(expanded) == n_expanded + 5
    assert len(list(disk.glob("*.casadi.z"))) == n_files
    contents = [cache.read_record("joint_derivative_graphs", key) for key in keys]
    assert sum(c is not None and c["content"] != wrong for c in contents) == 2      # the two read, mended
    for other in (loaded, loaded_again, again, relinked, misnamed):
        assert other.iterations == first.iterations and other.x == first.x and other.objective == first.objective


@pytest.mark.slow
def test_assembled_jacobian_and_hessian_match_finite_differences_of_the_nlps_own_functions(tmp_path):
    """The co-design NLP's jac_g and hess_lag (JointProfile.jacobian / .hessian: cheap SX parts plus the
    per-point model's mapped Jacobian and weighted Hessian) against central differences of CasADi's own
    nlp_g and of its Lagrangian gradient nlp_grad (AD through the differentiable per-point values), at
    an interior point of the start design's profile; jac_g's row values are nlp_g's."""
    from codesign.solve.nlp import DesignNLP
    prob = _problem(tmp_path, CYCLE.read_text(), grid_points=4, n_raw=3000)
    nlp = DesignNLP(prob)
    solver = nlp.build()
    joint = nlp.built.joint
    z0 = np.full(nlp.nx, 0.4)
    x = nlp.start_with_profile(z0)
    p = joint.parameter_values()
    ng = len(nlp.lbg)
    rng = np.random.default_rng(5)
    lam = rng.normal(size=ng)
    f_g, f_jac = solver.get_function("nlp_g"), solver.get_function("nlp_jac_g")
    f_hess, f_grad = solver.get_function("nlp_hess_l"), solver.get_function("nlp_grad")
    g_of = lambda v: np.array(f_g(v, p)).ravel()                                       # noqa: E731
    grad_of = lambda v: np.array(f_grad(v, p, 1.0, lam)[2]).ravel()                    # noqa: E731
    g, J = f_jac(x, p)
    assert np.allclose(np.array(g).ravel(), g_of(x), rtol=0, atol=1e-12)
    J = np.array(J.full())
    H = np.array(f_hess(x, p, 1.0, lam).full())
    H = H + np.triu(H, 1).T                                   # nlp_hess_l is the upper triangle
    # the variables fixed by their bounds (b = 0 at rest, the running sums' start) stay put: at b = 0
    # sqrt(b + B_FLOOR) bends on a scale of 1e-6, where no difference step resolves it
    fixed = np.r_[np.zeros(nlp.nx, bool), joint.lbx == joint.ubx]
    for _ in range(3):
        d = rng.normal(size=x.size) * np.maximum(np.abs(x), 1e-2)
        d[fixed] = 0.0
        h = 1e-5
        fd_J = (g_of(x + h * d) - g_of(x - h * d)) / (2 * h)
        fd_H = (grad_of(x + h * d) - grad_of(x - h * d)) / (2 * h)
        assert np.allclose(J @ d, fd_J, rtol=1e-5, atol=1e-6 * max(1.0, np.abs(fd_J).max()))
        assert np.allclose(H @ d, fd_H, rtol=1e-4, atol=1e-5 * max(1.0, np.abs(fd_H).max()))
