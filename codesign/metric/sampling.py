"""Workspace pose sample (section 2.7): a filtered Latin hypercube over joints 2..5.

Joints 1 and the last joint are fixed (they do not change the maximal reflected mass).
The filter |det J(q)| >= threshold uses the 6x6 geometric Jacobian of the reference
(reach_scale = 1) arm, so the sample does not depend on the design being evaluated; the
threshold is scaled by the arm's (reach / 0.85 m)^3, so it does not depend on the arm's size.
Angles in rad.
"""
from __future__ import annotations

import hashlib
import math
import numbers
import sys
from dataclasses import dataclass, field

from codesign.errors import InputError
from codesign.records.content_key import arm_key  # noqa: F401  (the samples' and evaluators' key, named here too)

# numpy and casadi are imported where used: `codesign --help` builds its parser from this
# module's constants without loading them (tests/test_cli_imports.py).
DEG = math.pi / 180
DEFAULT_N_RAW = 164_000          # keeps ~115,000 poses on the UR5e after the filter (30% removed)
DEFAULT_SEED = 0
# det_threshold is stated for an arm of this reach (m, the UR5e's); on an arm of reach R it
# becomes det_threshold (R / REFERENCE_REACH)^3, because det J scales as length^3. The
# filter then removes the same poses of geometrically similar arms of any size.
REFERENCE_REACH = 0.85
MAX_N_RAW = 20_000_000           # ~1 GB of poses; beyond, the evaluator's buffers exhaust a workstation


@dataclass(frozen=True)
class SampleSpec:
    n_raw: int = DEFAULT_N_RAW                     # Latin hypercube size before filtering
    seed: int = DEFAULT_SEED
    # Ranges (rad) of the sampled joints 2..5. Joint 2 in [0, 90] deg by the UR symmetry
    # argument of section 2.7; joints 3-5 over a full turn (the paper does not say).
    ranges: tuple = ((0.0, 90 * DEG), (-180 * DEG, 180 * DEG), (-180 * DEG, 180 * DEG), (-180 * DEG, 180 * DEG))
    fixed: tuple = (0.0, 0.0)                      # joint 1 and joint 6 (rad)
    det_threshold: float = 0.005                   # |det J| filter (m^3) at REFERENCE_REACH; scaled by (reach/0.85)^3

    def __post_init__(self):
        if not isinstance(self.n_raw, numbers.Integral) or self.n_raw < 1:
            raise InputError(f"samples: expected a positive integer, got {self.n_raw!r}")
        if self.n_raw > MAX_N_RAW:
            raise InputError(f"samples: expected at most {MAX_N_RAW} (memory), got {self.n_raw!r}")
        if not isinstance(self.seed, numbers.Integral) or self.seed < 0:
            raise InputError(f"seed: expected a non-negative integer, got {self.seed!r}")
        if len(self.ranges) != 4:
            raise InputError(f"ranges: expected 4 (lower, upper) pairs for joints 2..5, got {len(self.ranges)}")
        for j, (lo, hi) in enumerate(self.ranges, start=2):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise InputError(f"ranges: joint {j}: expected finite lower < upper (rad), got ({lo}, {hi})")
            if hi - lo > 2 * math.pi + 1e-12:
                raise InputError(f"ranges: joint {j}: expected a span of at most 2 pi rad, got {hi - lo:.6g}")
        if not math.isfinite(self.det_threshold) or self.det_threshold < 0:
            raise InputError(f"det_threshold: expected a finite number >= 0, got {self.det_threshold!r}")

    def key(self) -> str:
        return hashlib.sha256(repr((int(self.n_raw), int(self.seed), tuple(map(tuple, self.ranges)),
                                    self.fixed, self.det_threshold)).encode()).hexdigest()[:16]


def poses_sha256(q) -> str:
    """SHA-256 of joint angles' bytes (C order, float64): the poses' identity in cache keys."""
    # lazy: numpy ~0.15 s, not for --help
    import numpy as np
    return hashlib.sha256(np.ascontiguousarray(q, dtype=float).tobytes()).hexdigest()


@dataclass
class PoseSample:
    q: np.ndarray              # (n_kept, n) joint angles, rad
    spec: SampleSpec
    n_raw: int
    det: np.ndarray = field(repr=False)   # |det J| of the kept poses
    q_sha256: str | None = field(default=None, repr=False)   # SHA-256 of q's bytes, if known

    def poses_digest(self) -> str:
        """SHA-256 of the joint angles' bytes (C order, float64): the poses' identity in cache keys
        (kept with a stored sample, so a warm run does not rehash them)."""
        if self.q_sha256 is None:
            self.q_sha256 = poses_sha256(self.q)
        return self.q_sha256

    @property
    def n(self) -> int:
        return self.q.shape[0]

    @property
    def filtered_fraction(self) -> float:
        return 1.0 - self.n / self.n_raw


def det_function(model) -> ca.Function:
    """|det J(q)| (m^3) of the 6x6 geometric Jacobian at reach_scale 1; for an arm of n != 6
    joints sqrt(det(J J^T)) (m^3 too, the product of J's singular values, = |det J| when
    n = 6), the manipulability measure of a redundant arm."""
    # lazy: casadi (with numpy ~0.2 s), not for --help
    import casadi as ca
    p1 = ca.DM(model.design())
    J = ca.substitute(model.J, model.p, p1)
    if model.n != 6:
        return ca.Function("detJ", [model.q], [ca.sqrt(ca.fmax(ca.det(J @ J.T), 0))])
    return ca.Function("detJ", [model.q], [ca.fabs(ca.det(J))])


def compiled_det(model):
    """|det J| of many poses (rows of q, rad) through compiled C."""
    # lazy: numpy/casadi and modules --help does not load
    from codesign.codegen import build as codegen
    from codesign.codegen.drivers import driver
    lib_path, _ = codegen.build_library([det_function(model)], "cs_det", driver("cs_det", maps=("detJ",)))
    return codegen.row_map(codegen.load(lib_path), "detJ", 1)


def applied_threshold(spec: SampleSpec, reach: float) -> float:
    """The |det J| threshold (m^3) applied to an arm of reach `reach` (m): size-independent filter."""
    return spec.det_threshold * (reach / REFERENCE_REACH) ** 3


def draw_arm_sampling(model, spec: SampleSpec) -> np.ndarray:
    """The seeded Latin hypercube of an arm that gives its own sampler data (ArmData.sampling:
    URDF arms): its sampled joints over their ranges, the others fixed (rad)."""
    # lazy: numpy/scipy.stats, not for --help
    import numpy as np
    from scipy.stats import qmc
    sm = model.arm.sampling
    lhs = qmc.LatinHypercube(d=len(sm.joints), seed=np.random.default_rng(spec.seed)).random(int(spec.n_raw))
    q = np.zeros((int(spec.n_raw), model.n))
    q[:, list(sm.joints)] = qmc.scale(lhs, [r[0] for r in sm.ranges], [r[1] for r in sm.ranges])
    for j, v in zip(sm.fixed, sm.fixed_values):
        q[:, j] = v
    return q


def draw(model, spec: SampleSpec = SampleSpec(), for_median: bool = True) -> PoseSample:
    """Draw the seeded Latin hypercube and apply the determinant filter. for_median: warn when
    too few poses are kept for a median (False for poses that are not reduced to one, such as a
    task's poses)."""
    # lazy: numpy ~0.15 s, not for --help
    import numpy as np
    if model.arm.sampling is not None:
        q = draw_arm_sampling(model, spec)
        return _filter(model, spec, q, for_median)
    if model.n != 6:
        raise InputError(f"pose sampling: expected a 6-joint arm, got {model.n} joints")
    from scipy.stats import qmc          # here, not at import: scipy.stats costs ~0.7 s
    lhs = qmc.LatinHypercube(d=4, seed=np.random.default_rng(spec.seed)).random(int(spec.n_raw))
    lo = np.array([r[0] for r in spec.ranges])
    hi = np.array([r[1] for r in spec.ranges])
    q = np.empty((int(spec.n_raw), 6))
    q[:, 0] = spec.fixed[0]
    q[:, 1:5] = qmc.scale(lhs, lo, hi)
    q[:, 5] = spec.fixed[1]
    return _filter(model, spec, q, for_median)


def _filter(model, spec: SampleSpec, q, for_median=True) -> PoseSample:
    det = compiled_det(model)(q)
    threshold = applied_threshold(spec, model.arm.reach)
    keep = det >= threshold
    if not keep.any():
        raise InputError(f"pose sample is empty after the filter |det J| >= {threshold:.6g} m^3: "
                         f"all {spec.n_raw} poses removed; lower det_threshold or widen the joint ranges")
    n = int(keep.sum())
    if for_median:
        warn_if_small(n, spec)
    return PoseSample(q[keep], spec, int(spec.n_raw), det[keep])


SMALL_SAMPLE = 1000              # below this many kept poses a metric's sampling error is several %
_warned: set = set()


def median_rank_error(n: int) -> float:
    """95 % half-width, in quantile (0..1), of the rank of a sample median of n poses:
    the median's rank is Binomial(n, 1/2), sd sqrt(n)/2, so 1.96 sqrt(n)/2 ranks = 0.98/sqrt(n)."""
    # lazy: numpy ~0.15 s, not for --help
    import numpy as np
    return 0.98 / np.sqrt(n)


def warn_if_small(n: int, spec: SampleSpec):
    """The one-line warning (once per sample and process) when a median over n kept poses of spec
    is uncertain by several percentile points (n < SMALL_SAMPLE): for a drawn sample and a kept one."""
    # lazy: numpy ~0.15 s, not for --help
    import numpy as np
    if n >= SMALL_SAMPLE or spec.key() in _warned:
        return
    _warned.add(spec.key())
    print(f"codesign: warning: only {n} poses kept of {spec.n_raw} sampled: a median over them is uncertain by "
          f"about +-{100 * median_rank_error(n):.1f} percentile points (95 %); use --samples "
          f"{int(np.ceil(SMALL_SAMPLE * spec.n_raw / max(n, 1) / 1000) * 1000)} or more for under "
          f"+-{100 * median_rank_error(SMALL_SAMPLE):.1f}", file=sys.stderr)
