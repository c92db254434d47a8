"""Solving design problems: NLP transcription, IPOPT multistart, the typed result, outputs."""
from codesign.solve.multistart import TORQUE_POSES, DesignNLP, solve  # noqa: F401
