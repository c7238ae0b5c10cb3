"""The discrete Kalman filter in the thesis's notation (section 2.6.1), as pure step functions.

Model:   x[k+1] = Ad x[k] + Bd u[k] + Gd q[k],   q ~ N(0, Q)
         y[k]   = C x[k] + r[k],                  r ~ N(0, R)

| symbol | shape  | meaning                                                            |
|--------|--------|--------------------------------------------------------------------|
| x      | (n,)   | state estimate (units per state, e.g. m, m/s, m/s^2)               |
| P      | (n, n) | its covariance                                                     |
| Ad, Bd | (n, n), (n, m) | discrete transition and input matrices (estimator.discretize) |
| Gd Q Gd^T | (n, n) | process noise added per step, precomputed as GQG              |
| C, c   | (p, n), (n,) | measurement matrix; c is one row of it                       |
| R, r   | (p, p), scalar | measurement noise covariance; r one diagonal entry        |
| K      | (n, p) | Kalman gain                                                        |

Prediction (thesis eqs. in 2.6.1):
    x = Ad x + Bd u                                                          (P1)
    P = Ad P Ad^T + Gd Q Gd^T                                                (P2)
Correction, batch:
    S = C P C^T + R,  K = P C^T S^-1                                         (C1)
    x = x + K (y - C x)                                                      (C2)
    P = (I - K C) P                                                          (C3)
Correction, one scalar measurement at a time (for a diagonal R the same result as the batch, and
no matrix inverse: what runs on the flight computer):
    s = c^T P c + r,  k = P c / s,  x = x + k (y - c^T x),  P = P - k (P c)^T    (C1'-C3')

References: Marchthaler & Dingler, Kalman-Filter (Springer Vieweg 2017), ch. 5; Simon, Optimal
State Estimation (Wiley 2006), ch. 5 and 6.1 (sequential processing of measurements).
The functions work on float arrays and on object arrays of estimator.flops.Counted scalars. Float
arrays go to the flight code's C steps (estimator/c/ts_kalman.c, the sums in index order); the
numpy expressions below are the same equations, and what the FLOP count runs.
"""

from __future__ import annotations

import numpy as np

from estimator.lazy_module import lazy

flight_code = lazy("estimator.c_calls")  # the C steps: numba loads only when Python calls one

_NO_INPUT = np.empty(0)
_NO_INPUT_B = np.empty((0, 0))


def predict(x, P, Ad, GQG, Bd=None, u=None):
    """(P1)-(P2): returns (x, P)."""
    if x.dtype == np.float64 and P.dtype == np.float64:
        if Bd is None or u is None:
            return flight_code.predict(x, P, Ad, GQG, _NO_INPUT_B, _NO_INPUT)
        return flight_code.predict(x, P, Ad, GQG, np.asarray(Bd, dtype=float), np.asarray(u, dtype=float))
    x = Ad @ x  # (P1)
    if Bd is not None and u is not None:
        x = x + Bd @ u  # (P1), input term
    P = Ad @ P @ Ad.T + GQG  # (P2)
    return x, P


def innovation_scalar(x, P, y, c, r, predicted=None):
    """Innovation and its variance for one scalar measurement: (nu, s, P c)."""
    if x.dtype == np.float64 and P.dtype == np.float64 and isinstance(y, float) and isinstance(r, float):
        return flight_code.innovation_scalar(
            x,
            P,
            y,
            np.asarray(c, dtype=float),
            r,
            0.0 if predicted is None else float(predicted),
            predicted is not None,
        )
    Pc = P @ c  # P c
    s = c @ Pc + r  # (C1') s = c^T P c + r
    nu = y - (c @ x if predicted is None else predicted)  # y - c^T x (or h(x) for an EKF)
    return nu, s, Pc


def update_scalar(x, P, nu, s, Pc):
    """(C1')-(C3') with the innovation from innovation_scalar: returns (x, P, k)."""
    if x.dtype == np.float64 and P.dtype == np.float64 and isinstance(nu, float) and isinstance(s, float):
        return flight_code.update_scalar(x, P, nu, s, Pc)
    k = Pc / s  # (C1') k = P c / s
    x = x + k * nu  # (C2')
    P = P - k[:, None] * Pc[None, :]  # (C3') P = P - k (P c)^T  (outer product)
    return x, P, k


def update(x, P, y, C, R):
    """(C1)-(C3), batch, float arrays only: returns (x, P, K, innovation, S)."""
    nu = y - C @ x
    S = C @ P @ C.T + R  # (C1)
    K = np.linalg.solve(S.T, (P @ C.T).T).T  # (C1) K = P C^T S^-1
    x = x + K @ nu  # (C2)
    P = (np.eye(len(x)) - K @ C) @ P  # (C3)
    return x, P, K, nu, S


def check_covariance(name: str, M, size: int | None = None) -> np.ndarray:
    """A covariance must be square, finite, symmetric and positive definite; errors name it."""
    from estimator.errors import EstimatorConfigError

    M = np.atleast_2d(np.asarray(M, dtype=float))
    if M.ndim != 2 or M.shape[0] != M.shape[1]:
        raise EstimatorConfigError(f"{name} must be a square matrix, got shape {M.shape}")
    if size is not None and M.shape[0] != size:
        raise EstimatorConfigError(f"{name} must be {size}x{size}, got {M.shape[0]}x{M.shape[1]}")
    if not np.all(np.isfinite(M)):
        raise EstimatorConfigError(f"{name} has NaN or infinite entries")
    if not np.allclose(M, M.T, rtol=1e-9, atol=1e-12):
        raise EstimatorConfigError(f"{name} must be symmetric")
    eig = np.linalg.eigvalsh(M)
    if eig.min() <= 0:
        raise EstimatorConfigError(f"{name} must be positive definite (smallest eigenvalue {eig.min():.3g})")
    return M
