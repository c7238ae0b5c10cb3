"""Continuous state-space models to the 1 ms flight-computer step (the thesis, section 2.4.5).

    x' = A x + B u + G q          ->          x[k+1] = Ad x[k] + Bd u[k] + Gd q[k]

    Ad = e^(A Ts)
    Bd = int_0^Ts e^(A v) dv B     (zero-order hold, "zoh": python-control's c2d)
    Bd = Ad B                      (impulse sampling, "impulse": the thesis's cheaper variant)

Gd is discretised like Bd. Q is the covariance of q[k] per step (the thesis's Q[k]), so the
prediction is P = Ad P Ad^T + Gd Q Gd^T. Configurations give the continuous white-noise density
q_c of q instead, so a tuning means the same under either method:

    zoh:      q[k] is q held over the step,  Q = q_c / Ts   (increment Ts q[k]: variance q_c Ts)
    impulse:  q[k] is the increment itself,  Q = q_c Ts
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimator.errors import EstimatorConfigError

METHODS = ("zoh", "impulse")


@dataclass(frozen=True)
class DiscreteModel:
    Ad: np.ndarray
    Bd: np.ndarray
    Gd: np.ndarray
    dt_s: float


def discretize(A, B, G, dt_s: float, method: str = "zoh") -> DiscreteModel:
    A, B, G = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, G))
    n = A.shape[0]
    if A.shape != (n, n):
        raise EstimatorConfigError(f"A must be square, got shape {A.shape}")
    for name, m in (("B", B), ("G", G)):
        if m.shape[0] != n:
            raise EstimatorConfigError(f"{name} must have {n} rows (like A), got shape {m.shape}")
    if not dt_s > 0:
        raise EstimatorConfigError(f"step must be positive, got {dt_s}")
    if method not in METHODS:
        raise EstimatorConfigError(f"discretisation must be one of {', '.join(METHODS)}; got {method!r}")
    inputs = np.hstack([B, G])
    import control  # here, not at import: python-control loads matplotlib.pyplot (over 2 s)

    sys_d = control.c2d(control.ss(A, inputs, np.eye(n), np.zeros((n, inputs.shape[1]))), dt_s, method="zoh")
    Ad = np.asarray(sys_d.A)
    if method == "zoh":
        Bd_all = np.asarray(sys_d.B)
    else:
        Bd_all = Ad @ inputs
    return DiscreteModel(Ad, Bd_all[:, : B.shape[1]], Bd_all[:, B.shape[1] :], dt_s)


def discrete_q(q_c: np.ndarray, dt_s: float, method: str = "zoh") -> np.ndarray:
    """Q per step from the continuous density q_c (matrix or vector of diagonal entries)."""
    q_c = np.asarray(q_c, dtype=float)
    q_c = np.diag(q_c) if q_c.ndim == 1 else q_c
    return q_c / dt_s if method == "zoh" else q_c * dt_s
