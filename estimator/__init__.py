"""The flight computer's state estimators (never imports `sim`)."""

from estimator.numba_cache import configure as _configure_numba_cache

_configure_numba_cache()
