"""The flight computer's apogee prediction and airbrake control (never imports `sim`)."""

from estimator.blas_threads import limit as _limit_blas_threads

_limit_blas_threads()

from estimator.numba_cache import configure as _configure_numba_cache  # noqa: E402

_configure_numba_cache()
