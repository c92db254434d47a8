"""Benchmark: codesign's workspace metric against a plain numpy pipeline, in one process.

The numpy baseline is written here, for the benchmark only: forward kinematics, link
Jacobians, A = sum J^T M J + diag(I_a), Lambda_v^-1 = J_v A^-1 J_v^T, eigvalsh, median,
vectorised over poses. Both run on the same poses and design; the script checks they
agree, then prints times and ratios.

    python benchmarks/bench_workspace.py [--samples 164000] [--repeat 5] [--speed]

--speed also times value + gradient of the achievable safe speed (hands) under the readings
speed_envelope = no_load and pose_torque (per-pose limits from the gravity torques).
"""
from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from codesign.metric.evaluator import WorkspaceEvaluator
from codesign.model import ArmModel
from codesign.metric.sampling import SampleSpec, draw


def numpy_dh(q, a, d, alpha):
    ct, st = np.cos(q), np.sin(q)
    T = np.zeros(q.shape + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 2], T[..., 0, 3] = ct, -st * np.cos(alpha), st * np.sin(alpha), a * ct
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2], T[..., 1, 3] = st, ct * np.cos(alpha), -ct * np.sin(alpha), a * st
    T[..., 2, 1], T[..., 2, 2], T[..., 2, 3] = np.sin(alpha), np.cos(alpha), d
    T[..., 3, 3] = 1.0
    return T


def numpy_kinematics(arm, Q, s):
    n = Q.shape[0]
    T = [np.broadcast_to(np.eye(4), (n, 4, 4))]
    for i, j in enumerate(arm.joints):
        T.append(T[-1] @ numpy_dh(Q[:, i], j.a * s, j.d * s, j.alpha))
    jac = []
    for l in range(1, 7):
        J = np.zeros((n, 6, 6))
        o = T[l][:, :3, 3]
        for i in range(1, l + 1):
            z = T[i - 1][:, :3, 2]
            J[:, :3, i - 1] = np.cross(z, o - T[i - 1][:, :3, 3])
            J[:, 3:, i - 1] = z
        jac.append(J)
    return T, jac


def numpy_filter(arm, Q, thr):
    _, jac = numpy_kinematics(arm, Q, 1.0)
    return np.abs(np.linalg.det(jac[5])) >= thr


def numpy_max_mass(model, Q, p):
    """The baseline pipeline: bodies come from the model's data at design p."""
    arm = model.arm
    s = p[12]
    T, jac = numpy_kinematics(arm, Q, s)
    n = Q.shape[0]
    A = np.zeros((n, 6, 6))
    for (_, link, m, c, Ic) in model.numeric_bodies(p):
        R = T[link][:, :3, :3]
        J = jac[link - 1]
        cw = np.einsum("nij,j->ni", R, c)
        Jv = J[:, :3, :] - np.cross(cw[:, :, None], J[:, 3:, :], axis=1)   # v_c = v_o + w x c
        Jw = J[:, 3:, :]
        Iw = R @ Ic @ np.swapaxes(R, 1, 2)
        A += m * np.swapaxes(Jv, 1, 2) @ Jv + np.swapaxes(Jw, 1, 2) @ Iw @ Jw
    A += np.diag(np.array(model.actuator_inertias(p), dtype=float))
    Jv = jac[5][:, :3, :]
    W = Jv @ np.linalg.solve(A, np.swapaxes(Jv, 1, 2))
    return 1.0 / np.linalg.eigvalsh(W)[:, 0]


def best(f, repeat):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        ts.append(time.perf_counter() - t)
    return min(ts), out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=SampleSpec().n_raw)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--speed", action="store_true", help="also time the speed program per speed_envelope reading")
    args = ap.parse_args()
    spec = SampleSpec(n_raw=args.samples)
    model = ArmModel(technologies=("gen2", "gen2", "gen2", "gen3", "gen3", "gen3"), wrist_delocalised=True)
    p = model.design(ratios=[60, 60, 60, 100, 100, 100], reach_scale=1.0, wrist_position=0.5)
    p2 = model.design(ratios=[70, 55, 65, 90, 110, 95], reach_scale=0.95, wrist_position=0.6)

    # Compile (or load from the cache) the model configuration: a one-off per configuration.
    t = time.perf_counter()
    prepared = WorkspaceEvaluator(model, draw(model, SampleSpec(n_raw=200)))
    t_compile = time.perf_counter() - t

    def codesign_fresh():
        """Fresh sample on the prepared model: draw + filter, pose regressors, metric."""
        ev = prepared.for_sample(draw(model, spec))
        return ev, float(np.median(ev.masses(p)))

    def codesign_fresh_with_model():
        """Also rebuilding the symbolic model and loading the cached library."""
        ev = WorkspaceEvaluator(model, draw(model, spec))
        return ev, float(np.median(ev.masses(p)))

    def numpy_fresh():
        from scipy.stats import qmc
        lhs = qmc.LatinHypercube(d=4, seed=np.random.default_rng(spec.seed)).random(spec.n_raw)
        Q = np.zeros((spec.n_raw, 6))
        Q[:, 1:5] = qmc.scale(lhs, [r[0] for r in spec.ranges], [r[1] for r in spec.ranges])
        Q = Q[numpy_filter(model.arm, Q, spec.det_threshold)]
        return Q, float(np.median(numpy_max_mass(model, Q, p)))

    t_cs, (ev, med_cs) = best(codesign_fresh, max(1, args.repeat // 2))
    t_cs_model, _ = best(codesign_fresh_with_model, max(1, args.repeat // 2))
    t_np, (Q, med_np) = best(numpy_fresh, max(1, args.repeat // 2))
    assert Q.shape[0] == ev.n, (Q.shape, ev.n)
    assert abs(med_cs - med_np) <= 1e-10 * med_np, (med_cs, med_np)

    # every timed call gets a design it has not seen (the evaluator reuses the last pass of
    # an identical design, which would time a cache hit)
    rng = np.random.default_rng(1)
    fresh = iter([p2 * rng.uniform(0.98, 1.02, p2.size) for _ in range(4 * args.repeat)])
    t_val, _ = best(lambda: ev.objective(next(fresh), "median_smooth"), args.repeat)
    t_val_exact, _ = best(lambda: ev.objective(next(fresh), "median"), args.repeat)
    t_np_val, _ = best(lambda: np.median(numpy_max_mass(model, Q, p2)), max(1, args.repeat // 2))
    n_design = model.n_design
    # numpy has no derivatives: value + gradient by forward differences costs 1 + n_design evaluations
    t_np_grad = t_np_val * (1 + n_design)

    y_mb = ev.Y.nbytes / 2 ** 20
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"poses: {ev.n} kept of {spec.n_raw} ({100 * ev.sample.filtered_fraction:.1f}% filtered); "
          f"design variables: {n_design}; M_gm {med_cs:.6f} kg (numpy {med_np:.6f} kg)")
    print(f"model preparation (symbolic build + compile or cache load)  {t_compile:8.3f} s")
    print(f"full evaluation from a fresh sample  codesign {t_cs:8.3f} s   numpy {t_np:8.3f} s   "
          f"ratio {t_np / t_cs:6.1f}x   (target >= 10x)")
    print(f"  the same, rebuilding the symbolic model and loading the cached library each time: "
          f"{t_cs_model:.3f} s, ratio {t_np / t_cs_model:.1f}x")
    print(f"new design, value + gradient (smooth median)   {1e3 * t_val:8.1f} ms  (target <= 30 ms)")
    print(f"new design, value + gradient (exact median)    {1e3 * t_val_exact:8.1f} ms")
    print(f"numpy value only {1e3 * t_np_val:.1f} ms; value + FD gradient {1e3 * t_np_grad:.0f} ms; "
          f"ratio {t_np_grad / t_val:6.1f}x")
    print(f"memory: pose regressors {ev.Y.shape[1]} doubles/pose = {y_mb:.1f} MiB; "
          f"process peak RSS {rss_mb:.0f} MiB (includes the numpy baseline)")
    if args.speed:
        speed_timings(model, ev.sample, p2, args.repeat)


def speed_timings(model, sample, p, repeat):
    """Value + gradient of the achievable safe speed, per speed_envelope reading, same poses."""
    from codesign.records.catalogue import default_catalogue
    reg = default_catalogue().region("hands_and_fingers")
    rng = np.random.default_rng(2)
    for env in ("no_load", "pose_torque"):
        m = ArmModel(technologies=model.technologies, readings=model.readings.replace(speed_envelope=env),
                     wrist_delocalised=model.wrist_delocalised)
        t = time.perf_counter()
        sev = WorkspaceEvaluator(m, sample, reg)
        t_build = time.perf_counter() - t
        fresh = iter([p * rng.uniform(0.98, 1.02, p.size) for _ in range(2 * repeat)])
        t_vg, (val, _) = best(lambda: sev.objective(next(fresh), "achievable_safe_speed"), repeat)
        print(f"speed_envelope {env:12s}: value + gradient (achievable safe speed) {1e3 * t_vg:8.1f} ms; "
              f"median {val:.4f} m/s; build/load {t_build:.2f} s; {sev.Y.shape[1]} doubles/pose")


if __name__ == "__main__":
    main()
