"""numba's cache locator for tellsim's kernels: the precision's directory, and a source stamp that
covers what the kernel is compiled from (estimator.kernel_sources), not only its own file.

numba asks the locator for a stamp when a cached function is defined and drops the file's cached
kernels when the stamp differs from the one stored beside them, so a kernel is compiled again
exactly when its own file, a file it imports (transitively) or, for the C flight code's callers,
a header changed; every other kernel is loaded from the cache. Named in NUMBA_CACHE_LOCATOR_CLASSES
by estimator.numba_cache; importing this module imports numba, so only numba does.
"""

from __future__ import annotations

from numba.core.caching import UserProvidedCacheLocator

from estimator.blas_check import preload_cython_blas
from estimator.kernel_sources import dependency_digest

preload_cython_blas()  # numba imports this module before its first kernel loads (and checks BLAS)


class DependencyStampLocator(UserProvidedCacheLocator):
    """numba's NUMBA_CACHE_DIR locator with the stamp of the kernel's sources."""

    def get_source_stamp(self):
        return dependency_digest(self._py_file)
