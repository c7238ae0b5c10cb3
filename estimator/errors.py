"""Errors of the flight computer's configuration (a ValueError, so callers can catch either)."""


class EstimatorConfigError(ValueError):
    """A bad estimator configuration: the message names the parameter and what was expected."""
