"""The all-pole filter that colours the sensor noise (sim.sensors.noise), compiled.

    y[n] = x[n] - a_1 y[n-1] - ... - a_N y[n-N]            i.e. 1 / (1 + a_1 z^-1 + ... + a_N z^-N)

in the transposed direct form II that scipy.signal.lfilter([1.0], [1.0, *a], x) uses, operation for
operation (with b = (1, 0, ..., 0)):

    y[n]   = z_0 + 1 x[n]
    z_i    = z_{i+1} + 0 x[n] - a_{i+1} y[n]      (i = 0 .. N-2)
    z_N-1  = 0 x[n] - a_N y[n]

so the noise is the same to the last bit (tests/test_noise.py). Written here because importing
scipy.signal costs 0.7-1.9 s, which every closed-loop `fly` paid for one filter.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def all_pole_filter(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """lfilter([1.0], [1.0, *a], x) from rest, bit for bit."""
    order = a.shape[0]
    y = np.empty(x.shape[0])
    z = np.zeros(max(order, 1))
    for k in range(x.shape[0]):
        xn = x[k]
        if order == 0:
            y[k] = xn * 1.0
            continue
        yn = z[0] + 1.0 * xn
        for i in range(order - 1):
            z[i] = z[i + 1] + xn * 0.0 - yn * a[i]
        z[order - 1] = xn * 0.0 - yn * a[order - 1]
        y[k] = yn
    return y
