"""Solving design problems: NLP transcription (nlp), IPOPT multistart (multistart), the typed
result (result) and its files (outputs)."""
from codesign.solve.multistart import solve  # noqa: F401
from codesign.solve.nlp import DesignNLP  # noqa: F401
from codesign.solve.outputs import write_result  # noqa: F401
from codesign.solve.result import SolveResult, Start  # noqa: F401
