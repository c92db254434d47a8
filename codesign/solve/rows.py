"""The constraint rows of a design NLP, declared as records, and the one step that stacks them.

Each requirement of a problem file becomes a `RowBlock`: the expression of its rows in the
NLP's normalised variables z (symbolic in the design vector p(z), or a callback with an
exact gradient), the callbacks that expression calls, and one `Row` record per row: its
bounds, its unit and scale (the margin in that unit is g * scale), the label `explain`
prints, and what one unit of its price is. The builders below each turn one part of the
problem into a block (the payload torque, [task], the total mass, the workspace metrics,
the [path]'s cycle time); `transcribe` stacks the blocks into IPOPT's g, lbg and ubg.
Nothing else writes a constraint row (as in CasADi's Opti and rockit: each constraint an
expression with its bounds and metadata, the transcription a separate step).

A new row: write a builder `f(ctx: RowContext) -> RowBlock | None` and add it to BUILDERS.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np

from codesign.infra.display import degrees
from codesign.solve.callbacks import MetricCallback
from codesign.solve.explain import mass_expressions


@dataclass(frozen=True)
class Row:
    """One constraint row lower <= g <= upper; g is a margin in `unit` divided by `scale`."""
    label: str                 # what explain prints ("max_total_mass_kg", "payload_torque joint 2 at q = ...")
    unit: str                  # the unit of the margin g * scale
    scale: float               # margin (unit) = g * scale
    lower: float = 0.0
    upper: float = math.inf
    price_per: str = ""        # one unit of the requirement, the price's denominator ("kg of total arm mass")
    price_factor: float = 1.0  # the price per SI unit of the margin times this is the price per `price_per`
    joint: int | None = None   # a holding-torque row's joint (1-based): its margin is T_j^2 - need^2
    explained: bool = True     # False: a row of the speed profile (codesign.path.joint), not a requirement


@dataclass(frozen=True)
class RowBlock:
    """The rows of one requirement: their expression (a column, in the NLP's variables) and records."""
    kind: str                  # payload_torque | task | total_mass | reachable_fraction | M_gm | cycle_time | profile
    expr: object               # casadi MX column, one entry per row
    rows: tuple
    callbacks: tuple = ()      # CasADi callbacks the expression calls: kept alive with the NLP
    design: bool = True        # a row of the design's requirements (False: the speed profile's own rows)


@dataclass(frozen=True)
class RowContext:
    """What a row builder reads: the problem, the model, and the NLP's variables and maps."""
    problem: object            # codesign.problem.Problem
    model: object              # codesign.model.arm_model.ArmModel
    z: object                  # MX, the normalised design variables
    p: object                  # MX, the design vector p(z)
    span: np.ndarray           # hi - lo of the variables (SI): dx/dz
    metric: Callable           # metric(x, name) -> (value, gradient wrt x) of a metric at SI variables x
    metric_only: Callable      # metric_only(x, name) -> its value alone (no reverse pass)
    x_of_z: Callable
    p_init: np.ndarray         # the design vector at the initial guess (scales of the task rows)
    task_requirement: object = None    # codesign.solve.task_constraints.TaskRequirement, with [task]
    task_poses: object = None
    joint: object = None       # codesign.path.joint.JointProfile, with [path]


def _metric_block(ctx, kind, metric, scale, lower, upper, row):
    """A block of one workspace-metric row (value / scale within [lower, upper]), as a callback."""
    span = ctx.span

    def value(zv):
        return ctx.metric_only(ctx.x_of_z(zv), metric) / scale

    def gradient(zv):
        return ctx.metric(ctx.x_of_z(zv), metric)[1] * span / scale
    # each when IPOPT asks: its rejected trial points need no gradient
    cb = MetricCallback(kind, None, len(span), parts=(value, gradient))
    return RowBlock(kind, cb(ctx.z), (row,), (cb,))


def payload_torque_rows(ctx: RowContext) -> RowBlock | None:
    """T_j >= |sf tau_j| at each torque pose, holding the payload: (T_j^2 - need^2) / T_ref^2 >= 0."""
    con = ctx.problem.constraints
    if con.payload_kg is None:
        return None
    m = ctx.model
    T = m.layout.split(m.p)[1]
    exprs, rows = [], []
    for q_ref in m.torque_poses:
        tau = m.gravity_torque(q_ref, con.payload_kg)
        for j in range(m.n):
            need = con.torque_safety_factor * tau[j]
            ref = max(m.arm.rated_torques[j], 1.0) ** 2    # smooth in T_j, unlike T_j - |need|
            exprs.append((T[j] ** 2 - need ** 2) / ref)
            rows.append(Row(f"payload_torque joint {j + 1} at q = {degrees(tuple(q_ref))}", "(N m)^2", ref,
                            price_per=f"N m of holding torque at joint {j + 1}", joint=j + 1))
    f = ca.Function("torque_margin", [m.p], [ca.vertcat(*exprs)])
    return RowBlock("payload_torque", f(ctx.p), tuple(rows))


def task_rows(ctx: RowContext) -> RowBlock | None:
    """[task]: torque and speed margins at the task poses (codesign.solve.task_constraints)."""
    req = ctx.task_requirement
    if req is None:
        return None
    expr, labels, callbacks = req.rows(ctx.p, ctx.task_poses, ctx.p_init)
    rows = []
    for (label, unit, scale), (kind, _, _) in zip(req.row_info(labels, ctx.p_init), labels):
        words = "required joint speed" if kind == "speed" else "required torque"
        rows.append(Row(label, unit, scale, price_per=f"{unit} of {words}"))
    return RowBlock("task", expr, tuple(rows), tuple(callbacks))


def total_mass_rows(ctx: RowContext) -> RowBlock | None:
    """Structure plus every actuator at most max_total_mass_kg: (max - mass) / max >= 0."""
    bound = ctx.problem.constraints.max_total_mass_kg
    if bound is None:
        return None
    s_expr, a_expr = mass_expressions(ctx.model)
    total = ca.Function("total_mass", [ctx.model.p], [s_expr + sum(a_expr)])
    return RowBlock("total_mass", (bound - total(ctx.p)) / bound,
                    (Row("max_total_mass_kg", "kg", bound, price_per="kg of total arm mass"),))


def reachable_rows(ctx: RowContext) -> RowBlock | None:
    """The share of poses where the motors reach the safe speed, at least min_reachable_fraction."""
    bound = ctx.problem.constraints.min_reachable_fraction
    if bound is None:
        return None
    return _metric_block(ctx, "reachable_fraction", "reachable_fraction", 1.0, bound, math.inf,
                         Row("min_reachable_fraction", "-", 1.0, bound, math.inf,
                             price_per="1 % of reachable poses", price_factor=0.01))


def M_gm_rows(ctx: RowContext) -> RowBlock | None:
    """The smooth median reflected mass at most max_M_gm_kg: M_gm / max <= 1."""
    bound = ctx.problem.constraints.max_M_gm_kg
    if bound is None:
        return None
    return _metric_block(ctx, "M_gm", "M_gm_smooth", bound, -math.inf, 1.0,
                         Row("max_M_gm_kg", "kg", bound, -math.inf, 1.0, price_per="kg of M_gm"))


def cycle_time_rows(ctx: RowContext) -> RowBlock | None:
    """[path] max_cycle_time_s (the reverse problem): cycle time / bound <= 1; the profile's own time
    when the profile is in the NLP (codesign.path.joint), else the nested TOPP's as a callback."""
    path = ctx.problem.task_path
    if path is None or path.max_cycle_time_s is None:
        return None
    bound = path.max_cycle_time_s
    row = Row("max_cycle_time_s", "s", bound, -math.inf, 1.0, price_per="s of max_cycle_time_s")
    if ctx.joint is not None:
        # the bound a parameter of the NLP: a Pareto front's points share its expressions (JointProfile.params)
        return RowBlock("cycle_time", ctx.joint.time / ctx.joint.parameter("max_cycle_time_s", bound), (row,))
    return _metric_block(ctx, "cycle_time", "cycle_time", bound, -math.inf, 1.0, row)


BUILDERS = (payload_torque_rows, task_rows, total_mass_rows, reachable_rows, M_gm_rows, cycle_time_rows)


def profile_block(joint) -> RowBlock:
    """The speed profile's own rows (codesign.path.joint: torque, motor speed, safety, RMS, lifted
    equalities), not requirements of the design: explain leaves them out."""
    rows = tuple(Row("path profile", "-", 1.0, float(lo), float(hi), explained=False)
                 for lo, hi in zip(joint.lbg, joint.ubg))
    return RowBlock("profile", joint.g, rows, design=False)


@dataclass(frozen=True)
class Transcription:
    """The stacked rows of an NLP: g (None without rows), their bounds and records, where each block sits."""
    g: object
    lbg: np.ndarray
    ubg: np.ndarray
    rows: tuple
    blocks: tuple
    slices: dict = field(default_factory=dict)     # block kind -> slice of g
    callbacks: tuple = ()

    @property
    def design_expressions(self) -> list:
        """The expressions of the design's requirement blocks (not the profile's), in order."""
        return [b.expr for b in self.blocks if b.design]

    def block_slice(self, kind) -> slice | None:
        """Where the rows of block `kind` sit in g, or None."""
        return self.slices.get(kind)

    def block(self, kind) -> RowBlock | None:
        return next((b for b in self.blocks if b.kind == kind), None)


def transcribe(blocks) -> Transcription:
    """Stack the blocks (None skipped) into one g with its bounds, in the order given."""
    blocks = tuple(b for b in blocks if b is not None)
    rows, slices, callbacks, pos = [], {}, [], 0
    for b in blocks:
        n = int(b.expr.shape[0])
        if n != len(b.rows):
            raise ValueError(f"row block {b.kind!r}: {n} expressions but {len(b.rows)} row records")
        slices[b.kind] = slice(pos, pos + n)
        pos += n
        rows.extend(b.rows)
        callbacks.extend(b.callbacks)
    g = ca.vertcat(*[b.expr for b in blocks]) if blocks else None
    return Transcription(g, np.array([r.lower for r in rows], dtype=float),
                         np.array([r.upper for r in rows], dtype=float), tuple(rows), blocks, slices,
                         tuple(callbacks))
