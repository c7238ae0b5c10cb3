"""numba's BLAS check, without importing all of scipy.linalg.

When its first kernel loads, numba checks that BLAS is there by importing
`scipy.linalg.cython_blas` (numba.np.linalg.ensure_blas, from numba.np.arraymath), and that
imports the whole `scipy.linalg` package first: 0.17-0.26 s on this machine, in a process that
may never use it (a truth flight, a campaign worker that flies truth). `preload_cython_blas`
loads only the extension module, under its own name, before numba looks: numba's import then
finds it in sys.modules, and numba's compiled code takes its BLAS function pointers from it
(`__pyx_capi__`), as it would from the module imported the usual way. A later
`import scipy.linalg` imports the package as usual; the extension module is the same one. Where
anything is unlike that (scipy.linalg already loaded, no such file), it does nothing and numba
imports as it always did.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import sys
from pathlib import Path

NAME = "scipy.linalg.cython_blas"


def preload_cython_blas() -> bool:
    """Load scipy.linalg's cython_blas extension alone; True if this call loaded it."""
    if NAME in sys.modules or "scipy.linalg" in sys.modules:
        return False
    scipy = importlib.util.find_spec("scipy")  # finds the package without importing it
    if scipy is None or not scipy.submodule_search_locations:
        return False
    linalg = Path(next(iter(scipy.submodule_search_locations))) / "linalg"
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = linalg / f"cython_blas{suffix}"
        if path.is_file():
            break
    else:
        return False
    spec = importlib.util.spec_from_file_location(
        NAME, path, loader=importlib.machinery.ExtensionFileLoader(NAME, str(path))
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[NAME] = module
    try:
        spec.loader.exec_module(module)
    except Exception:
        del sys.modules[NAME]  # numba imports it the usual way
        return False
    return True
