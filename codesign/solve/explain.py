"""What a solved design says about itself: active bounds and constraints with their prices, masses, warnings.

Prices are IPOPT's multipliers turned into designer units. IPOPT minimises the scaled
objective s f (s = sign / f_scale, codesign.solve.nlp) subject to lbg <= g <= ubg and
0 <= z <= 1; at the optimum, relaxing an active bound by d moves the optimal scaled
objective by -lambda d. Back in the objective's unit and the bound's own unit (a row g is
a margin divided by `scale`; z a variable divided by its span), "price" is the change of
the objective (its unit, e.g. m/s) per unit (N m, m, kg, ...) that the requirement or bound
is *tightened*: negative means tightening costs objective (for a maximised objective, speed lost).
"""
from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from codesign.metric.baseline import comparison, reference_metrics, region_effect
from codesign.model.speed_limits import cap_warning, capped_joints

ACTIVE_Z = 1e-6          # normalised distance to a variable bound counted as "on the bound"
ACTIVE_G = 1e-6          # row distance to its bound counted as active
NEAR_Z = 1e-3            # ... or this close, with a multiplier of the bound's sign above ACTIVE_LAM
ACTIVE_LAM = 1e-6        # a bound multiplier (scaled objective per normalised variable) that is not zero
LOW_REACHABLE = 0.5      # warn when the safe speed is reachable in fewer poses than this share
MARGIN_TOL = 1e-4        # a relative torque margin above -0.01 % is solver tolerance, not a shortfall


def explain(nlp, best, metrics) -> tuple[dict, list]:
    """(explanation dict, warnings) of the best start `best` (its .solution from solve_from)."""
    sol = getattr(best, "solution", None)
    prob = nlp.problem
    sign, fs = nlp.sign, nlp.f_scale
    units = {v.name: v.unit for v in prob.variables}
    span = nlp.hi - nlp.lo
    bounds, active = [], []
    if sol is not None:
        z, lam_x = sol["x"], sol["lam_x"]
        for k, name in enumerate(nlp.names):
            side = "lower" if z[k] <= ACTIVE_Z else "upper" if z[k] >= 1 - ACTIVE_Z else None
            # an interior-point optimum keeps a bound whose price is small ~mu / price away from it: a
            # bound within NEAR_Z whose multiplier has the bound's sign (CasADi: - lower, + upper) is active
            if side is None and z[k] <= NEAR_Z and lam_x[k] < -ACTIVE_LAM:
                side = "lower"
            elif side is None and z[k] >= 1 - NEAR_Z and lam_x[k] > ACTIVE_LAM:
                side = "upper"
            if side is None:
                continue
            # scaled objective s f = sign f_scale f; d(s f)/dz_bound = -lam_x; tightening a lower
            # bound raises it (+), an upper bound lowers it (-)
            tighten = 1.0 if side == "lower" else -1.0
            d_obj = tighten * (-lam_x[k]) / (sign * fs) / span[k] if span[k] > 0 else 0.0
            base = name.split("[")[0]
            factor, per = _per_words(units.get(base, ""), name)
            bounds.append({"variable": name, "bound": side, "value": float(nlp.x_of_z(z)[k]),
                           "unit": units.get(base, ""), "price_per_unit": float(d_obj) * factor * _num(nlp),
                           "price_unit": f"{_num_words(nlp)} per {per}",
                           "reason": _bound_reason(prob, base, side)})
        g, lam_g = sol["g"], sol["lam_g"]
        lbg, ubg = sol["lbg"], sol["ubg"]
        for i, row in enumerate(nlp.rows):
            if not row.explained:         # the speed profile's own rows: not requirements
                continue
            low = np.isfinite(lbg[i]) and g[i] - lbg[i] <= ACTIVE_G
            up = np.isfinite(ubg[i]) and ubg[i] - g[i] <= ACTIVE_G
            # as for the bounds: near its bound with a multiplier of the bound's sign, a row is active
            low = low or (np.isfinite(lbg[i]) and g[i] - lbg[i] <= NEAR_Z and lam_g[i] < -ACTIVE_LAM)
            up = up or (np.isfinite(ubg[i]) and ubg[i] - g[i] <= NEAR_Z and lam_g[i] > ACTIVE_LAM)
            if not (low or up):
                continue
            # tightening a row = raising its requirement: for a lower bound lbg by +1/scale
            tighten = 1.0 if low else -1.0
            d_obj = tighten * (-lam_g[i]) / (sign * fs) / row.scale
            active.append({"constraint": row.label, "bound": "lower" if low else "upper",
                           "price_per_unit": float(d_obj) * _row_factor(nlp, row, best) * _num(nlp),
                           "price_unit": f"{_num_words(nlp)} per {row.price_per}"})
    masses = total_masses(nlp, nlp.p_of_x(np.asarray(best.x)))
    expl = {"price_convention": "change of the objective per unit the bound or requirement is tightened",
            "variables_on_bounds": bounds, "active_constraints": active,
            "requirement_prices": requirement_prices(nlp, sol, best) if sol is not None else [], **masses}
    out = warnings(nlp, metrics, bounds)
    prob = nlp.problem
    if prob.constraints.motor_speed_limits or (prob.task is not None and prob.task.speed_m_s):
        w = cap_warning(capped_joints(nlp.model, nlp.p_of_x(np.asarray(best.x))))
        out += [w] if w else []
    return expl, out


def baseline_of(nlp, metrics) -> tuple:
    """(baseline, region_effect) of a solved design (codesign.metric.baseline): the arm's reference
    design on the solve's own sample, readings, objective region and payload."""
    prob, ev = nlp.problem, nlp.ev
    ref = reference_metrics(nlp.model.arm.path, prob.readings, nlp.sample, nlp.region, nlp.model.catalogue,
                            ev.payload_kg, ev.payload_com)
    for k in ("reachable_fraction", "median_reachable_speed_m_s", "median_achievable_safe_speed_m_s"):
        if k not in metrics:            # not asked for in the design's metrics: not compared either
            ref.pop(k, None)
    return comparison(metrics, ref), region_effect(metrics["M_gm_kg"], nlp.region, nlp.model.catalogue, prob.readings)


REQUIREMENTS = (("acceleration_m_s2", "m/s^2"), ("speed_m_s", "m/s"), ("payload_kg", "kg"))
REQUIREMENT_WORDS = {"acceleration_m_s2": "tool acceleration", "speed_m_s": "tool speed", "payload_kg": "payload"}


def requirement_prices(nlp, sol, best) -> list:
    """What each [task] requirement costs at the optimum: d(optimal objective)/d(requirement), by
    the envelope theorem, sum_i lambda_i dg_i/dtheta over the task rows (central differences of
    the rows in the requirement, at the optimal design, the multipliers held). Valid while the
    active set does not change. The payload's price is left out when the objective itself
    depends on the payload (a speed metric under speed_envelope = "pose_torque"): trace it with
    `codesign pareto` instead."""
    task, rows = nlp.problem.task, nlp.transcription.block_slice("task")
    if task is None or rows is None:
        return []
    lam = np.asarray(sol["lam_g"], dtype=float)[rows]
    p = nlp.p_of_x(np.asarray(best.x))
    p_init = nlp.p_of_x(nlp.x_init)
    speed_objective = nlp.objective_metric.needs_region and nlp.model.readings.speed_envelope == "pose_torque"
    out = []
    for name, unit in REQUIREMENTS:
        value = getattr(task, name)
        if value is None or (name == "payload_kg" and speed_objective):
            continue
        h = 1e-4 * max(1.0, abs(value))
        lo, hi = max(value - h, 0.0), value + h
        if name == "speed_m_s":
            lo = max(lo, 1e-9)
        g = [nlp.task_requirement.row_values(p, nlp.task_poses, p_init, dataclasses.replace(task, **{name: v}))
             for v in (lo, hi)]
        dg = (g[1] - g[0]) / (hi - lo)
        price = float(lam @ dg) / (nlp.sign * nlp.f_scale)
        out.append({"requirement": f"task.{name}", "value": float(value), "unit": unit,
                    "price_per_unit": price * _num(nlp),
                    "price_unit": f"{_num_words(nlp)} per {unit} of {REQUIREMENT_WORDS[name]}"})
    return out


def prob_unit(nlp):
    return nlp.objective_metric.unit


def _num(nlp) -> float:
    """Factor from the objective's SI unit to the price's numerator (a share: to %)."""
    return 100.0 if nlp.objective_metric.unit == "-" else 1.0


def _num_words(nlp) -> str:
    """The price's numerator in words: 'm/s of safe speed', 'kg of M_gm', '% of reachable poses'."""
    return nlp.objective_metric.unit_words


def _per_words(unit: str, what: str) -> tuple:
    """(factor, words) of a price's denominator: a price per SI unit times factor is the price per
    the words ('N m of torques[3]', '1 % of reachable poses', '+1 of gear_ratio')."""
    if unit in ("-", ""):
        if "fraction" in what or "share" in what:
            return 0.01, "1 % of reachable poses" if "reachable" in what else f"1 % of {what}"
        return 1.0, f"+1 of {what}"
    return 1.0, f"{unit} of {what}"


def _row_factor(nlp, row, best) -> float:
    """The factor from a row's price per SI unit of its margin to the price per row.price_per. The
    holding-torque rows are margins in (N m)^2 (T_j^2 - need^2): at an active row T_j = need, so
    one N m more need is 2 T_j (N m)^2."""
    if row.joint is not None:
        return 2.0 * float(nlp.model.layout.split(nlp.p_of_x(np.asarray(best.x)))[1][row.joint - 1])
    return row.price_factor


def mass_expressions(model):
    """(structure mass, actuator masses) in kg, SX in model.p: every structure body and every
    actuator, including those housed on the fixed base that the reflected mass does not see."""
    structure = sum(b.mass for b in model._bodies_sym if b.label.startswith("structure_"))
    return structure, model.actuator_masses(model.p)


def total_masses(nlp, p) -> dict:
    """Arm mass (kg): structure bodies plus every actuator, including those the reflected mass
    does not see (housed on the fixed base, e.g. the UR base actuator)."""
    m = nlp.model
    s_expr, a_expr = mass_expressions(m)
    structure, act = ca.Function("masses", [m.p], [s_expr, ca.vertcat(*a_expr)])(p)
    structure, act = float(structure), [float(a) for a in np.array(act).ravel()]
    moving = {b[0] for b in m.numeric_bodies(p)}
    unseen = [j + 1 for j in range(m.n) if f"actuator_{j + 1}" not in moving]
    return {"structure_mass_kg": float(structure), "actuator_mass_kg": float(sum(act)),
            "total_arm_mass_kg": float(structure + sum(act)), "actuators_on_base": unseen,
            "actuator_mass_on_base_kg": float(sum(act[j - 1] for j in unseen))}


def _bound_reason(prob, base, side) -> str:
    """The problem file's `lower_reason` / `upper_reason` of variable `base`, or ""."""
    var = prob.variable(base)
    return var.bound_reason(side) if var is not None else ""


def warnings(nlp, metrics, bounds) -> list:
    """Plain sentences: what the design cannot do that its numbers suggest."""
    out = []
    if metrics is None:
        return out
    frac = metrics.get("reachable_fraction")
    if frac is not None and frac < LOW_REACHABLE:
        out.append(f"the motors reach the design's own safe speed ({metrics['safe_speed_m_s']:.3g} m/s) in only "
                   f"{100 * frac:.2g} % of poses; the median achievable safe speed is "
                   f"{metrics['median_achievable_safe_speed_m_s']:.3g} m/s")
    if metrics.get("torque_margin_min", 0.0) < -MARGIN_TOL:     # beyond the solver's tolerance
        out.append(f"the rated torques do not hold the arm and {metrics.get('payload_kg', 0):g} kg still at full "
                   f"reach (smallest margin {100 * metrics['torque_margin_min']:.3g} %)")
    task = nlp.problem.task
    met = (metrics.get("task") or {}).get("share_of_task_poses_met")
    if met is not None and min(met) < 1:
        n_poses = metrics["task"]["n_task_poses"]
        short = [f"joint {j + 1} at {round((1 - s) * n_poses)}" for j, s in enumerate(met) if s < 1]
        out.append(f"the task is not met at every task pose ([task] share = {task.share:g}): " + ", ".join(short)
                   + f" of the {n_poses} task poses, where the design cannot give the torque or speed asked")
    for b in bounds:
        base = b["variable"].split("[")[0]
        if b.get("reason"):
            continue                      # the problem file says why this bound is physical
        if base == "torques" and b["bound"] == "lower":
            out.append(f"{b['variable']} sits on its lower bound {b['value']:.3g} N m: the bound, not a "
                       "requirement, sizes this actuator" + ("" if task is not None else
                                                             " (declare a [task] to size it)"))
        if base == "reach" and b["bound"] == "lower" and (task is None or task.reach_m is None):
            out.append(f"reach sits on its lower bound {b['value']:.3g} m: a shorter arm always reflects less "
                       "mass; declare [task] reach_m for the reach the arm must keep")
    return out
