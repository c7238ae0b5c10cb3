"""Continuous state-space models to the 1 ms flight-computer step (the thesis, section 2.4.5).

    x' = A x + B u + G q          ->          x[k+1] = Ad x[k] + Bd u[k] + Gd q[k]

    Ad = e^(A Ts)
    Bd = int_0^Ts e^(A v) dv B     (zero-order hold, "zoh": python-control's c2d; zero_order_hold)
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
    Ad, Bd_zoh = zero_order_hold(A, inputs, dt_s)
    Bd_all = Bd_zoh if method == "zoh" else Ad @ inputs
    return DiscreteModel(Ad, Bd_all[:, : B.shape[1]], Bd_all[:, B.shape[1] :], dt_s)


def zero_order_hold(A: np.ndarray, B: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Ad = e^(A Ts) and Bd = int_0^Ts e^(A v) dv B, both from one matrix exponential (Van Loan
    1978, "Computing integrals involving the matrix exponential", IEEE TAC 23(3)):

        exp(Ts [[A, B], [0, 0]]) = [[Ad, Bd], [0, I]]

    the construction scipy.signal.cont2discrete's "zoh" uses, and so python-control's c2d, which
    calls it (tests/test_kalman.py holds the two equal). Written here because importing
    python-control loads scipy.signal and matplotlib.pyplot: 2.4 s of every closed-loop `fly`.
    The exponential is scipy.linalg.expm's, kept on disk between runs (estimator.expm_cache: a run
    that finds it there does not import scipy.linalg, 0.2 s)."""
    from estimator.expm_cache import expm

    n, m = A.shape[0], B.shape[1]
    em = np.vstack((np.hstack((A, B)), np.hstack((np.zeros((m, n)), np.zeros((m, m))))))
    ms = expm(dt_s * em)[:n, :]
    return ms[:, :n], ms[:, n:]


def discrete_q(q_c: np.ndarray, dt_s: float, method: str = "zoh") -> np.ndarray:
    """Q per step from the continuous density q_c (matrix or vector of diagonal entries)."""
    q_c = np.asarray(q_c, dtype=float)
    q_c = np.diag(q_c) if q_c.ndim == 1 else q_c
    return q_c / dt_s if method == "zoh" else q_c * dt_s
