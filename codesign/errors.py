"""Error types: every message names where the bad value came from and what was expected."""


class CodesignError(Exception):
    """Base class of all errors raised on purpose by codesign."""


class InputError(CodesignError, ValueError):
    """A user-supplied value (CLI option, API argument) is out of its domain."""


class DataError(CodesignError, ValueError):
    """A data or problem file is malformed. The message names the file and the field."""

    def __init__(self, source, field, expected, got=None):
        self.source, self.field, self.expected, self.got = str(source), field, expected, got
        msg = f"{source}: field '{field}': expected {expected}"
        if got is not None:
            msg += f", got {got!r}"
        super().__init__(msg)
