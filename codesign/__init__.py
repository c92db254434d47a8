"""codesign: symbolic co-design of collaborative robot actuation for ISO/TS 15066 safety.

All quantities are SI (m, kg, s, rad, N, N m, kg m^2) unless a name says otherwise.
"""
__version__ = "0.1.0"

from codesign.errors import CodesignError, DataError, InputError  # noqa: F401
