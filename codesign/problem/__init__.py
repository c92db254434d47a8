"""Declared design problems: the TOML schema and its validating loader."""
from codesign.problem.loader import VARIABLE_UNITS, Problem, load_problem  # noqa: F401
