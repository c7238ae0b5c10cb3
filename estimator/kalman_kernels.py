"""The Kalman filter steps of estimator.kalman, compiled with numba, for float arrays.

Same equations, same notation (thesis 2.6.1):

    x = Ad x + Bd u                          (P1)
    P = Ad P Ad^T + Gd Q Gd^T                (P2)
    s = c^T P c + r,  k = P c / s            (C1')
    x = x + k nu                             (C2')
    P = P - k (P c)^T                        (C3')

estimator.kalman calls these for float arrays and keeps its numpy expressions for the object
arrays of estimator.flops (the FLOP count). The sums run in index order, so results can differ
from numpy's BLAS-backed products in the last bit, never more (tests/test_kalman.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _mat_vec_into(M, v, out):
    """out = M v, each row summed in index order."""
    for i in range(M.shape[0]):
        acc = 0.0
        for j in range(len(v)):
            acc += M[i, j] * v[j]
        out[i] = acc


@njit(cache=True, inline="always")
def _mat_mat_into(A, B, b_transposed, out):
    """out = A B, or A B^T when b_transposed, each entry summed in index order."""
    rows, inner = A.shape
    cols = B.shape[0] if b_transposed else B.shape[1]
    for i in range(rows):
        for j in range(cols):
            acc = 0.0
            if b_transposed:
                for k in range(inner):
                    acc += A[i, k] * B[j, k]
            else:
                for k in range(inner):
                    acc += A[i, k] * B[k, j]
            out[i, j] = acc


@njit(cache=True)
def _mat_vec(M, v):
    out = np.empty(M.shape[0])
    _mat_vec_into(M, v, out)
    return out


@njit(cache=True)
def _mat_mat(A, B, b_transposed):
    out = np.empty((A.shape[0], B.shape[0] if b_transposed else B.shape[1]))
    _mat_mat_into(A, B, b_transposed, out)
    return out


@njit(cache=True)
def predict(x, P, Ad, GQG, Bd, u):
    """(P1)-(P2); Bd and u of size 0 mean no input."""
    x_new = _mat_vec(Ad, x)
    if len(u) > 0:
        x_new = x_new + _mat_vec(Bd, u)
    P_new = _mat_mat(_mat_mat(Ad, P, False), Ad, True) + GQG
    return x_new, P_new


@njit(cache=True)
def innovation_scalar(x, P, y, c, r, predicted, use_predicted):
    """(nu, s, P c) for one scalar measurement; nu = y - c^T x, or y - predicted (an EKF's h(x))."""
    n = len(x)
    Pc = _mat_vec(P, c)
    cPc = 0.0
    cx = 0.0
    for i in range(n):
        cPc += c[i] * Pc[i]
        cx += c[i] * x[i]
    s = cPc + r
    nu = y - (predicted if use_predicted else cx)
    return nu, s, Pc


@njit(cache=True)
def update_scalar(x, P, nu, s, Pc):
    """(C1')-(C3'): returns (x, P, k)."""
    n = len(x)
    k = Pc / s
    x_new = x + k * nu
    P_new = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            P_new[i, j] = P[i, j] - k[i] * Pc[j]
    return x_new, P_new, k


# -- the same steps into buffers the caller owns (no allocation: the compiled loops of
#    estimator.imu_kernel and estimator.pad_kernel run them ten times a period) ----------------
@njit(cache=True, inline="always")
def predict_into(x, P, Ad, GQG, x_out, P_out, AP):
    """`predict` without input into x_out, P_out; AP is scratch (n x n). The same sums in the same
    order: x_out = Ad x, AP = Ad P, P_out = AP Ad^T + GQG."""
    n = len(x)
    _mat_vec_into(Ad, x, x_out)
    _mat_mat_into(Ad, P, False, AP)
    _mat_mat_into(AP, Ad, True, P_out)
    for i in range(n):
        for j in range(n):
            P_out[i, j] = P_out[i, j] + GQG[i, j]


@njit(cache=True, inline="always")
def innovation_into(x, P, y, c, r, predicted, Pc):
    """`innovation_scalar` with the prediction given (an EKF's h(x)), P c into Pc: (nu, s)."""
    n = len(x)
    _mat_vec_into(P, c, Pc)
    cPc = 0.0
    for i in range(n):
        cPc += c[i] * Pc[i]
    return y - predicted, cPc + r


@njit(cache=True, inline="always")
def update_in_place(x, P, nu, s, Pc):
    """`update_scalar` on x and P themselves: k = Pc / s, x += k nu, P -= k Pc^T."""
    n = len(x)
    for i in range(n):
        k = Pc[i] / s
        x[i] = x[i] + k * nu
        for j in range(n):
            P[i, j] = P[i, j] - k * Pc[j]
