"""The geometric path of each segment: q(s), q'(s), q''(s) on a grid of s in [0, 1].

Interpolation (docs/path.md): a segment through waypoints w_0 (its start), via..., w_m (its
`to`) is the natural cubic spline of the joint angles in the chord-length parameter
(knots u_i = cumulative joint-space distance / total, so s = u): with no via point it is the
straight joint-space line w_0 + s (w_m - w_0). A straight segment moves the tool point on the
line between its end poses' tool points while the flange orientation turns at a constant
rate about one axis (R(s) = R_a exp(s [w]), w = log(R_a^T R_b)); its joint angles are solved by
IK (CasADi's Newton rootfinder on the symbolic forward kinematics) grid point by grid point,
and its derivatives follow exactly from the Jacobian: J q' = xi' (the constant twist per unit
s) and J q'' = -Jdot(q') q' (xi'' = 0), Jdot q' the model's drift form.
Every segment starts and ends at rest: the speed profile has s_dot = 0 at both ends.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from codesign.errors import InputError
from codesign.infra.cache import cached_arrays, digest
from codesign.infra.provenance import versions


@dataclass(frozen=True)
class SegmentGrid:
    s: np.ndarray       # (N+1,) path parameter in [0, 1]
    q: np.ndarray       # (N+1, n) rad
    dq: np.ndarray      # (N+1, n) rad per unit s
    ddq: np.ndarray     # (N+1, n) rad per unit s^2


def spline_segment(waypoints, N: int) -> SegmentGrid:
    """Natural cubic spline through waypoints (rad, (m+1, n)) in the chord-length parameter."""
    W = np.asarray(waypoints, dtype=float)
    d = np.linalg.norm(np.diff(W, axis=0), axis=1)
    if np.any(d <= 1e-12):
        raise InputError("path: two consecutive waypoints of a segment coincide")
    u = np.concatenate([[0.0], np.cumsum(d)]) / d.sum()
    s = np.linspace(0.0, 1.0, N + 1)
    if len(W) == 2:                       # the natural spline through two points is the line
        dq = np.tile(W[1] - W[0], (N + 1, 1))
        return SegmentGrid(s, W[0] + np.outer(s, W[1] - W[0]), dq, np.zeros_like(dq))

    def compute():
        # lazy: scipy.interpolate (0.6 CPU-s to import, AMD EPYC), only when the grid is not kept
        from scipy.interpolate import CubicSpline
        cs = CubicSpline(u, W, bc_type="natural", axis=0)
        return {"q": cs(s), "dq": cs(s, 1), "ddq": cs(s, 2)}
    # kept in the cache, keyed by the waypoints (their bytes), N and SciPy's version: each process of
    # a report that solves the path (its lanes) then skips that import
    shape = (N + 1, W.shape[1])
    g = cached_arrays("path_splines", digest("path_spline", W.tobytes(), W.shape, int(N), versions().get("scipy")),
                      compute, valid=lambda a: all(a[k].shape == shape and np.all(np.isfinite(a[k]))
                                                   for k in ("q", "dq", "ddq")))
    return SegmentGrid(s, g["q"], g["dq"], g["ddq"])


def _log_so3(R):
    """Rotation vector w with exp([w]) = R (rad)."""
    c = np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)
    th = np.arccos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if th < 1e-9:
        return v / 2
    if np.pi - th < 1e-6:
        raise InputError("path: a straight segment turns the flange by 180 deg (its rotation axis is undefined)")
    return th / (2 * np.sin(th)) * v


def _exp_so3(w):
    th = np.linalg.norm(w)
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    if th < 1e-12:
        return np.eye(3) + K
    return np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / th ** 2 * K @ K


class StraightLineIK:
    """IK of one model at one design: the joint angles putting the tool point at x and the flange at R."""

    def __init__(self, model, p):
        m = self.model = model
        self.p = np.asarray(p, dtype=float)
        R = m.frames[m.n][:3, :3]
        self.f_pose = ca.Function("tool_pose", [m.q, m.p], [m.tool_position, R])
        self.f_J = m.f_J
        # lazy: the dynamics model (+24 codesign modules), only for straight tool-point lines
        from codesign.model.dynamics import Dynamics
        self.f_drift = Dynamics(m).f_jacobian_drift
        xt, Rt = ca.SX.sym("x", 3), ca.SX.sym("R", 3, 3)
        E = Rt.T @ R                                       # orientation error, flange axes
        err = ca.vertcat(m.tool_position - xt, (E[2, 1] - E[1, 2]) / 2, (E[0, 2] - E[2, 0]) / 2,
                         (E[1, 0] - E[0, 1]) / 2)
        res = ca.Function("ik_residual", [m.q, ca.vertcat(xt, ca.vec(Rt), m.p)], [err])
        self.solver = ca.rootfinder("ik", "newton", res, {"abstol": 1e-12, "max_iter": 50, "error_on_fail": False})

    def solve(self, q0, x, R):
        q = np.array(self.solver(q0, np.concatenate([x, R.ravel(order="F"), self.p]))).ravel()
        xr, Rr = (np.array(v) for v in self.f_pose(q, self.p))
        if np.linalg.norm(xr.ravel() - x) > 1e-7 or np.linalg.norm(Rr - R) > 1e-6:
            raise InputError("path: IK of a straight segment failed (the line leaves the workspace or crosses a "
                             "singularity); add a waypoint or make the segment a joint-space one")
        return q

    def segment(self, qa, qb, N: int) -> SegmentGrid:
        xa, Ra = (np.array(v) for v in self.f_pose(qa, self.p))
        xb, Rb = (np.array(v) for v in self.f_pose(qb, self.p))
        xa, xb = xa.ravel(), xb.ravel()
        w = _log_so3(Ra.T @ Rb)
        twist = np.concatenate([xb - xa, Ra @ w])          # xi' per unit s (world axes)
        s = np.linspace(0.0, 1.0, N + 1)
        Q, dQ, ddQ = [], [], []
        q = np.asarray(qa, dtype=float)
        for k, sk in enumerate(s):
            if k == N:
                q = np.asarray(qb, dtype=float)              # the end waypoint itself
            elif k:
                q = self.solve(q, xa + sk * (xb - xa), Ra @ _exp_so3(sk * w))   # from the previous point
            J = np.array(self.f_J(q, self.p))
            dq = np.linalg.solve(J, twist)
            ddq = np.linalg.solve(J, -np.array(self.f_drift(q, self.p, dq)).ravel())
            Q.append(q), dQ.append(dq), ddQ.append(ddq)
        Q = np.array(Q)
        if np.linalg.norm(Q[-1] - Q[-2]) > 4 * np.linalg.norm(qb - qa) / N + 1e-6:
            raise InputError("path: a straight segment's IK reached its end pose on another branch (add a waypoint)")
        return SegmentGrid(s, Q, np.array(dQ), np.array(ddQ))


def segment_grids(spec, model, p, N=None):
    """Per segment of a PathSpec, its SegmentGrid on N intervals (default spec.grid_points);
    straight segments are solved by IK at design p (their reach scale)."""
    N = N or spec.grid_points
    out, prev, ik = [], np.asarray(spec.start), None
    for seg in spec.segments:
        to = np.asarray(seg.to)
        if seg.straight:
            ik = ik or StraightLineIK(model, p)
            out.append(ik.segment(prev, to, N))
        else:
            out.append(spline_segment([prev, *map(np.asarray, seg.via), to], N))
        prev = to
    return out
