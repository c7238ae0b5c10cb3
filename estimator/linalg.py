"""Small dense linear algebra written out, for filters that need an inverse or a Cholesky factor
on the flight computer (no LAPACK on a Cortex-M4) and so that estimator.flops can count it.
Checked against numpy.linalg in tests/test_kalman.py."""

from __future__ import annotations

import numpy as np

from estimator import fmath


def inverse(M):
    """Gauss-Jordan elimination with partial pivoting; M is (n, n), float or Counted entries."""
    n = M.shape[0]
    A = np.array(M, dtype=object if M.dtype == object else float, copy=True)
    inv = np.eye(n, dtype=A.dtype) if A.dtype != object else _eye_object(n)
    for col in range(n):
        pivot = max(range(col, n), key=lambda r: abs(float(A[r, col])))
        if float(A[pivot, col]) == 0.0:
            raise np.linalg.LinAlgError("singular matrix")
        if pivot != col:
            A[[col, pivot]] = A[[pivot, col]]
            inv[[col, pivot]] = inv[[pivot, col]]
        scale = 1.0 / A[col, col]
        A[col] = A[col] * scale
        inv[col] = inv[col] * scale
        for row in range(n):
            if row != col:
                factor = A[row, col]
                A[row] = A[row] - factor * A[col]
                inv[row] = inv[row] - factor * inv[col]
    return inv


def cholesky(M):
    """Lower-triangular L with L L^T = M (Cholesky-Banachiewicz); M symmetric positive definite."""
    n = M.shape[0]
    L = np.zeros((n, n), dtype=M.dtype) if M.dtype != object else np.full((n, n), 0.0, dtype=object)
    for i in range(n):
        for j in range(i + 1):
            s = M[i, j]
            for k in range(j):
                s = s - L[i, k] * L[j, k]
            if i == j:
                if float(s) <= 0.0:
                    raise np.linalg.LinAlgError("matrix is not positive definite")
                L[i, j] = fmath.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    return L


def _eye_object(n: int) -> np.ndarray:
    out = np.full((n, n), 0.0, dtype=object)
    for i in range(n):
        out[i, i] = 1.0
    return out
