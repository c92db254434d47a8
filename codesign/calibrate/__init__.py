"""Calibration of the model's unknown readings against published results (`codesign calibrate`)."""
from codesign.calibrate.problem import CalibrationProblem, load_calibration_problem  # noqa: F401
