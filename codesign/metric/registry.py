"""The metric registry: every workspace metric declared once.

A metric is a per-pose output of one compiled program (`program`, `output`), reduced over
the pose sample (`reduction`), with an optimisation `sense`, a `unit` and the key under
which results report it. Problem objective kinds, constraint kinds, the solver's sense and
the result keys and units all derive from this table; the evaluator computes any entry
generically (codesign.metric.evaluator.WorkspaceEvaluator.objective).

Reductions (all with exact gradients through the per-pose programs):
  median            exact sample median (a subgradient: the weight sits on the median pose)
  smooth_median     the smooth surrogate of codesign.metric.smoothing (relative band eps)
  mean              sample mean
  smooth_fraction   share of poses whose output is >= 0, smoothed over a band eps
  path              not over poses: the time-optimal profile along the problem's [path]

The programs' per-pose outputs are declared here too (`PROGRAMS`: name, unit, column order):
the evaluator stacks the model's named expressions in that order when it builds a program, and
reads the columns back by the same names, so the two cannot drift apart.
"""
from __future__ import annotations

from dataclasses import dataclass

from codesign.errors import InputError


@dataclass(frozen=True)
class Output:
    name: str            # the per-pose quantity's name (FactoredModel.pose_outputs / speed_expressions)
    unit: str            # kg | m/s | - | s
    description: str


@dataclass(frozen=True)
class ProgramOutputs:
    """The per-pose outputs of one compiled program, in column order: the one declaration that
    the program's builder (WorkspaceEvaluator._compile stacks the model's named expressions in
    this order) and its readers (the metrics' columns, the evaluator's dicts) share."""
    program: str
    outputs: tuple       # Output, in column order

    @property
    def names(self) -> tuple:
        return tuple(o.name for o in self.outputs)

    @property
    def units(self) -> dict:
        return {o.name: o.unit for o in self.outputs}

    def __len__(self) -> int:
        return len(self.outputs)

    def column(self, name: str) -> int:
        """The column of output `name` in the program's per-pose row."""
        try:
            return self.names.index(name)
        except ValueError:
            raise InputError(f"output: expected one of the {self.program} program's outputs "
                             f"({', '.join(self.names)}), got {name!r}") from None

    def ordered(self, values: dict) -> list:
        """The values of a {name: expression} dict in column order (the program's output vector);
        every declared output must be there (extra entries are not part of this program)."""
        missing = [k for k in self.names if k not in values]
        if missing:
            raise KeyError(f"{self.program} program: no expression for output(s) {', '.join(missing)}")
        return [values[k] for k in self.names]

    def columns(self, O) -> dict:
        """{name: column} of a (poses x outputs) array of this program."""
        return {k: O[:, j] for j, k in enumerate(self.names)}


_M_MAX = Output("m_max", "kg", "maximal reflected mass of the pose (largest eigenvalue of Lambda_v)")
_V_SAFE = Output("v_safe", "m/s", "ISO/TS 15066 safe speed at m_max (the evaluator's body region)")
_V_REACH = Output("v_reach", "m/s", "speed the motors reach along the worst direction (joint speed limits)")
_ACHIEVABLE = Output("achievable", "m/s", "min(v_safe, v_reach)")

# Per-pose outputs of each compiled program, in column order.
PROGRAMS = {p.program: p for p in (
    ProgramOutputs("mass", (_M_MAX,)),
    ProgramOutputs("mrm", (_M_MAX, Output("mrm", "kg", "reflected mass averaged over directions"))),
    ProgramOutputs("speed", (
        _M_MAX, _V_SAFE, _V_REACH,
        Output("v_reach_smooth", "m/s", "v_reach with the joints' minimum smoothed (p-norm, P = 1/smoothing)"),
        _ACHIEVABLE,
        Output("achievable_smooth", "m/s", "min(v_safe, v_reach) smoothed like v_reach_smooth"),
        Output("log_margin", "-", "log(v_reach_smooth / v_safe): >= 0 where the motors reach the safe speed"))),
    ProgramOutputs("path", (Output("cycle_time", "s", "time-optimal cycle time along the problem's [path]"),)),
)}        # path: not a pose program, the problem's [path] (codesign.path.cycle)

# The report program (WorkspaceEvaluator.report): design_metrics' per-pose values in one pass; the
# speed columns, the speed program's outputs of the same name, only with a body region.
_REPORT_MASS = (_M_MAX, PROGRAMS["mrm"].outputs[1],
                Output("m_max_structure", "kg", "m_max of A_s alone (the actuators' output inertias left out)"),
                Output("m_max_actuator", "kg", "m_max of A_a alone (the actuators' output inertias only)"))
_REPORT_SPEED = (_V_SAFE, _V_REACH, _ACHIEVABLE)


def report_outputs(with_region: bool) -> ProgramOutputs:
    """The report program's outputs: the mass columns, then (with a body region) the speed ones."""
    return ProgramOutputs("report", _REPORT_MASS + (_REPORT_SPEED if with_region else ()))


# The output names of each program, in column order.
PROGRAM_OUTPUTS = {k: p.names for k, p in PROGRAMS.items()}


@dataclass(frozen=True)
class Metric:
    name: str            # objective kind in problem files and the metric's public name
    program: str         # key of PROGRAM_OUTPUTS
    output: str          # per-pose output it reduces
    reduction: str       # median | smooth_median | mean | smooth_fraction
    sense: str           # minimise | maximise (the direction that is better)
    unit: str            # kg | m/s | -
    result_key: str      # key in result metrics (units in the name)
    objective: bool      # may be a problem's objective
    description: str

    @property
    def label(self) -> str:
        """What a designer calls the quantity, for sentences and price units ('m/s of safe speed')."""
        return LABELS.get(self.name, self.name)

    @property
    def unit_words(self) -> str:
        """The unit of a price's numerator: '% of reachable poses' for a share, else the unit."""
        return "% of reachable poses" if self.unit == "-" else f"{self.unit} of {self.label}"

    @property
    def column(self) -> int:
        return PROGRAMS[self.program].column(self.output)

    @property
    def needs_region(self) -> bool:
        return self.program == "speed"

    @property
    def sign(self) -> float:
        """+1 to minimise the value, -1 to maximise it."""
        return -1.0 if self.sense == "maximise" else 1.0


METRICS = {m.name: m for m in (
    Metric("M_gm", "mass", "m_max", "median", "minimise", "kg", "M_gm_kg", True,
           "global maximal reflected mass: sample median of the per-pose maximal reflected mass"),
    Metric("M_gm_smooth", "mass", "m_max", "smooth_median", "minimise", "kg", "M_gm_smooth_kg", True,
           "smooth surrogate of M_gm (exact gradient, relative band objective.smoothing)"),
    Metric("MRM", "mrm", "mrm", "mean", "minimise", "kg", "MRM_kg", True,
           "mean reflected mass: reflected mass averaged over directions, then over poses"),
    Metric("mean_max_reflected_mass", "mass", "m_max", "mean", "minimise", "kg", "mean_max_reflected_mass_kg",
           False, "sample mean of the per-pose maximal reflected mass"),
    Metric("safe_speed", "speed", "v_safe", "smooth_median", "maximise", "m/s", "safe_speed_m_s", True,
           "ISO/TS 15066 safe speed at the (smooth) median maximal reflected mass"),
    Metric("achievable_safe_speed", "speed", "achievable_smooth", "smooth_median", "maximise", "m/s",
           "median_achievable_safe_speed_m_s", True,
           "median over poses of min(safe speed, speed the motors reach along the worst direction)"),
    Metric("reachable_fraction", "speed", "log_margin", "smooth_fraction", "maximise", "-", "reachable_fraction",
           False, "share of poses where the motors reach the safe speed along the worst direction"),
    Metric("cycle_time", "path", "cycle_time", "path", "minimise", "s", "cycle_time_s", True,
           "time-optimal ISO/TS 15066-safe cycle time along the problem's [path] (docs/path.md)"),
)}

# Designer words for each metric (price units, messages).
LABELS = {"M_gm": "M_gm", "M_gm_smooth": "M_gm", "MRM": "MRM", "mean_max_reflected_mass": "mean maximal reflected mass",
          "safe_speed": "safe speed", "achievable_safe_speed": "median achievable safe speed",
          "reachable_fraction": "reachable poses"}

# The evaluator's historical metric names, kept as accepted aliases.
ALIASES = {"median": "M_gm", "median_smooth": "M_gm_smooth", "mrm": "MRM", "mean": "mean_max_reflected_mass"}

OBJECTIVE_KINDS = tuple(name for name, m in METRICS.items() if m.objective)


def metric(name: str) -> Metric:
    """A metric by name or alias."""
    m = METRICS.get(ALIASES.get(name, name))
    if m is None:
        raise InputError(f"metric: expected one of {', '.join(METRICS)}; got {name!r}")
    return m
