"""Coloured sensor noise: auto-regressive models fitted with Yule-Walker (the thesis, section 2.3).

AR(N) model, white innovation w[n] ~ N(0, sigma_w^2):

    y[n] = w[n] - sum_{k=1..N} a_k y[n-k]                                   (1)

Yule-Walker: with the biased autocovariance r[k] of the zero-mean record y,

    [r[0]   r[1]  ... r[N-1]] [a_1]      [r[1]]
    [r[1]   r[0]  ... r[N-2]] [a_2]  = - [r[2]]        (Toeplitz, solved by scipy)
    [ ...                   ] [...]      [ ...]
                                         [r[N]]
    sigma_w^2 = r[0] + sum_k a_k r[k]                                        (2)

Order N is chosen by Akaike's information criterion, AIC(N) = n ln(sigma_w^2(N)) + 2N.
Regeneration filters white noise through 1 / (1 + a_1 z^-1 + ... + a_N z^-N) (sim.sensors.ar_filter,
scipy.signal.lfilter's arithmetic)
after a burn-in, so the output is stationary from its first sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.errors import TellsimError
from sim.precompiled import kernels_of

_ar_filter = kernels_of("sim.sensors.ar_filter")  # all_pole_filter: compiled (sim.precompiled)


@dataclass(frozen=True)
class ARModel:
    """a = (a_1 .. a_N) in the sign convention of (1); innovation variance sigma_w^2; rate in Hz."""

    a: tuple[float, ...]
    innovation_variance: float
    sample_rate_hz: float

    def __post_init__(self) -> None:
        if not (self.innovation_variance >= 0 and np.isfinite(self.innovation_variance)):
            raise TellsimError(f"AR model: innovation variance must be >= 0, got {self.innovation_variance}")
        if self.a:
            roots = np.roots(np.concatenate([[1.0], self.a]))
            if np.any(np.abs(roots) >= 1.0):
                raise TellsimError("AR model is unstable (a pole on or outside the unit circle)")

    @property
    def order(self) -> int:
        return len(self.a)

    @property
    def stationary_variance(self) -> float:
        """Variance of y: sigma_w^2 times the power gain of the all-pole filter."""
        return float(self.innovation_variance * _power_gain(np.asarray(self.a)))

    def generate(self, n: int, rng: np.random.Generator, burn_in: int = 2000) -> np.ndarray:
        w = rng.normal(0.0, np.sqrt(self.innovation_variance), n + burn_in)

        return _ar_filter.all_pole_filter(np.asarray(self.a, dtype=float), w)[burn_in:]  # lfilter's, compiled

    def scaled_to_std(self, std: float) -> ARModel:
        """Same spectrum shape, stationary standard deviation `std`."""
        return ARModel(self.a, std**2 / _power_gain(np.asarray(self.a)), self.sample_rate_hz)


def _power_gain(a: np.ndarray) -> float:
    """sum h[k]^2 of the impulse response of 1/A(z) (long enough for any stable fitted model)."""
    if a.size == 0:
        return 1.0
    impulse = np.zeros(20000)
    impulse[0] = 1.0

    h = _ar_filter.all_pole_filter(np.asarray(a, dtype=float), impulse)
    return float(np.sum(h * h))


def autocovariance(y: np.ndarray, max_lag: int) -> np.ndarray:
    y = np.asarray(y, dtype=float) - np.mean(y)
    n = len(y)
    spectrum = np.fft.rfft(y, 2 * n)
    r = np.fft.irfft(spectrum * np.conj(spectrum))[: max_lag + 1] / n
    return r


def fit_ar(y: np.ndarray, order: int, sample_rate_hz: float) -> ARModel:
    """Yule-Walker fit of AR(order) to a noise record, equations (1)-(2)."""
    y = np.asarray(y, dtype=float)
    if y.ndim != 1 or len(y) < 10 * (order + 1):
        raise TellsimError(f"noise record too short for AR({order}): {len(y)} samples")
    if not np.all(np.isfinite(y)):
        raise TellsimError("noise record contains NaN or infinite values")
    r = autocovariance(y, order)
    if r[0] <= 0:
        raise TellsimError("noise record has zero variance")
    if order == 0:
        return ARModel((), float(r[0]), sample_rate_hz)
    from scipy.linalg import solve_toeplitz

    a = solve_toeplitz(r[:order], -r[1 : order + 1])
    variance = float(r[0] + np.dot(a, r[1 : order + 1]))
    return ARModel(tuple(float(x) for x in a), max(variance, 0.0), sample_rate_hz)


def fit_ar_aic(y: np.ndarray, sample_rate_hz: float, max_order: int = 20) -> ARModel:
    """Fit orders 0..max_order (at most len(y)/10 - 1) and keep the one with the smallest AIC."""
    n = len(y)
    best, best_aic = None, np.inf
    for order in range(min(max_order, n // 10 - 1) + 1):
        model = fit_ar(y, order, sample_rate_hz)
        aic = n * np.log(max(model.innovation_variance, 1e-300)) + 2 * order
        if aic < best_aic - 1e-9:
            best, best_aic = model, aic
    return best
