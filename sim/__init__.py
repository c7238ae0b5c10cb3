"""tellsim's world: the rocket description, JSBSim truth, atmosphere and wind, scoring, the CLI.

The flight computer lives in `estimator/` and `airbrake/` and never imports this package.
"""

from estimator.blas_threads import limit as _limit_blas_threads

_limit_blas_threads()

from estimator.numba_cache import configure as _configure_numba_cache  # noqa: E402

_configure_numba_cache()
