"""scipy.linalg.expm, with its results kept on disk by the matrix's bytes.

The flight computer's models are discretised when a flight starts (estimator.discretize): a few
small matrix exponentials, the same ones every run of a configuration. scipy.linalg's import is
0.2 s, about a tenth of a warm closed-loop `fly`. Each result is stored as .npy (its exact bytes)
under the kernel cache's root (.numba_cache/expm/), named by the SHA-256 of the matrix (dtype,
shape and bytes) and of the scipy install that computed it; a later run with the same matrix loads
it and does not import scipy.linalg. Nothing is approximated: the result is scipy's, bit for bit
(tests/test_kalman.py). A directory that cannot be written only means no cache.
"""

from __future__ import annotations

import hashlib
import os
import tempfile

import numpy as np

from estimator.package_stamp import package_stamp

_scipy_stamp: str | None = None


def _path(matrix: np.ndarray):
    global _scipy_stamp
    from estimator.numba_cache import CACHE_ROOT, EXPM_DIRECTORY

    if _scipy_stamp is None:
        _scipy_stamp = package_stamp("scipy")
    digest = hashlib.sha256(f"{matrix.dtype.str} {matrix.shape} {_scipy_stamp}\n".encode())
    digest.update(np.ascontiguousarray(matrix).tobytes())
    return CACHE_ROOT / EXPM_DIRECTORY / f"{digest.hexdigest()[:32]}.npy"


def expm(matrix: np.ndarray) -> np.ndarray:
    """scipy.linalg.expm(matrix) (a square float64 array), from the cache when it holds it."""
    matrix = np.asarray(matrix, dtype=float)
    path = _path(matrix)
    try:
        kept = np.load(path, allow_pickle=False)
        if kept.shape == matrix.shape and kept.dtype == matrix.dtype:
            return kept
    except (OSError, ValueError):
        pass  # not there yet, or unreadable: compute it
    from scipy.linalg import expm as scipy_expm

    result = scipy_expm(matrix)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(suffix=".npy.partial", dir=path.parent)
        with os.fdopen(handle, "wb") as out:
            np.save(out, result, allow_pickle=False)
        os.replace(temporary, path)  # atomic: another process may write it at once
    except OSError:
        pass
    return result
