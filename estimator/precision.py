"""Which precision the C flight code is built and flown in: TELLSIM_FLIGHT_REAL (`double`, the
default, or `float`; `--flight-precision` sets it). Read where it is needed, not at import: the
command line sets it after the packages load."""

from __future__ import annotations

import os

VARIABLE = "TELLSIM_FLIGHT_REAL"
PRECISIONS = ("double", "float")


def requested() -> str:
    """The precision the environment asks for (not checked: `check` refuses a bad one)."""
    return os.environ.get(VARIABLE) or "double"


def check(value: str) -> str:
    """`value` if it is a precision the flight code is built in, else FlightCodeBuildError (one line)."""
    if value not in PRECISIONS:
        from estimator.errors import FlightCodeBuildError

        raise FlightCodeBuildError(f"{VARIABLE}={value!r}: expected float or double")
    return value
