"""The flight computer's apogee prediction and airbrake control (never imports `sim`)."""

from estimator.numba_cache import configure as _configure_numba_cache

_configure_numba_cache()
