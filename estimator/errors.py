"""Errors of the flight computer's configuration (a ValueError, so callers can catch either)."""


class EstimatorConfigError(ValueError):
    """A bad estimator configuration: the message names the parameter and what was expected."""


class FlightCodeBuildError(RuntimeError):
    """tellsim's C flight code cannot be built or loaded (no compiler, a compile error, a stale build)."""
