"""`EvaluatorCache`: the samples, compiled evaluators and reference values one run reuses.

The owner (a CLI command, a sweep worker, the report run) makes one and passes it to whatever
evaluates designs; nothing is kept at module level, so two runs in one process (tests, the
report) never see each other's evaluators, and an evaluator (~150 MiB of pose data at the
default sample) lives as long as its owner. Samples and reference values are also kept on disk
(codesign.infra.cache), keyed by content: a fresh cache object rereads them, it does not redraw.
"""
from __future__ import annotations

from collections import OrderedDict

from codesign.infra.recent import kept_newest
from codesign.metric.sampling import PoseSample, SampleSpec, arm_key, draw, warn_if_small
from codesign.records.design_point import Payload
from codesign.records.readings import Readings


def arm_record(arm):
    """The ArmData of `arm` (an ArmData, a path, a packaged name or None: the UR5e)."""
    # lazy: numpy, only when used
    from codesign.records.arm import ArmData, load_arm
    return arm if isinstance(arm, ArmData) else load_arm(arm)


class EvaluatorCache:
    """Evaluators of one catalogue, kept for their owner (the newest `max_evaluators`), with the
    samples they share and the arms' content keys computed once."""

    def __init__(self, catalogue, max_evaluators: int = 4):
        self.catalogue = catalogue
        self.max_evaluators = max_evaluators
        self._samples: dict = {}
        self._evaluators: OrderedDict = OrderedDict()
        self._arm_keys: dict = {}

    def arm_key(self, arm) -> str:
        key = self._arm_keys.get(arm.path)
        if key is None:
            key = self._arm_keys[arm.path] = arm_key(arm)
        return key

    def sample(self, arm, spec: SampleSpec) -> PoseSample:
        """The pose sample of an arm record (it depends only on the kinematics at unit reach);
        kept on disk, keyed by the arm's files, the sample settings and the package's code."""
        k = (arm.path, spec)
        if k not in self._samples:
            self._samples[k] = _load_sample(arm, spec, self.arm_key(arm))
        return self._samples[k]

    def evaluator(self, arm, technologies: tuple, readings: Readings, wrist_delocalised: bool, spec: SampleSpec,
                  region_name: str | None = None, payload: Payload = Payload()):
        """The compiled WorkspaceEvaluator of one model configuration on one sample. payload (kg, and
        its centre in m, flange axes from the tool point): the payload held against gravity in the
        joint speed limits of the reading speed_envelope = "pose_torque"."""
        k = (arm.path, tuple(technologies), readings, bool(wrist_delocalised), spec, region_name, payload)

        def make():
            # lazy: numpy/casadi, only when used
            from codesign.metric.evaluator import WorkspaceEvaluator
            from codesign.model.arm_model import ArmModel
            model = ArmModel(arm, technologies, readings, wrist_delocalised, catalogue=self.catalogue)
            region = None if region_name is None else self.catalogue.region(region_name)
            return WorkspaceEvaluator(model, self.sample(arm, spec), region, payload_kg=payload.mass_kg,
                                      payload_com=payload.com_m)
        return kept_newest(self._evaluators, k, make, self.max_evaluators)

    def reference_M_gm(self, arm, readings: Readings, spec: SampleSpec) -> float:
        """M_gm (kg) of the reference arm: the calibration technology at its ratio, unit reach
        (Eq 54's M_gm,100:1,HD for the UR5e). Kept on disk like the sample."""
        # lazy: numpy, only when used
        import numpy as np
        from codesign.infra.cache import cached_value, digest

        def compute():
            ev = self.evaluator(arm, (arm.calibration_technology,) * arm.n, readings, False, spec)
            return float(np.median(ev.masses(ev.model.design())))
        key = digest(self.arm_key(arm), repr(readings), spec.key(), self.catalogue.key)
        return cached_value("reference_M_gm", key, compute, valid=lambda m: m > 0)      # a mass (kg)


def load_sample(arm, spec: SampleSpec, for_median: bool = True) -> PoseSample:
    """The pose sample of an arm (ArmData, path or name), from the disk cache or drawn and kept:
    the same poses as sampling.draw on any model of the arm (its kinematics decide them), without
    loading scipy.stats once kept. for_median: warn when too few poses are kept for a median
    (False for poses that are not reduced to one, such as a task's poses)."""
    arm = arm_record(arm)
    return _load_sample(arm, spec, arm_key(arm), for_median)


def _load_sample(arm, spec: SampleSpec, key: str, for_median: bool = True) -> PoseSample:
    # lazy: numpy, only when used
    import numpy as np
    from codesign.infra.cache import cached_arrays, digest

    def compute():                    # the symbolic model only when the sample is not kept
        # lazy: numpy/casadi, only when used
        from codesign.model.arm_model import ArmModel
        s = draw(ArmModel.kinematics_of(arm), spec, for_median=False)     # the kinematics alone: no catalogue read
        return {"q": s.q, "det": s.det, "q_sha256": np.array(s.poses_digest())}
    a = cached_arrays("samples", digest(key, spec.key()), compute, large=True,
                      valid=lambda a: all(np.isfinite(a[k]).all() for k in ("q", "det")) and a["q_sha256"].ndim == 0)
    if for_median:
        warn_if_small(len(a["q"]), spec)      # a kept sample warns as a drawn one does (once per process)
    return PoseSample(a["q"], spec, int(spec.n_raw), a["det"], str(a["q_sha256"]))
