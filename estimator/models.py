"""The thesis's vertical-motion models (sections 2.4 and 3.2.2) as continuous A, B, G and C rows.

States (SI): h height above the pad [m], v vertical speed [m/s], a vertical acceleration [m/s^2],
a_off accelerometer offset [m/s^2], p static pressure [Pa], phi pitch from vertical [rad].

| model            | x                        | A (non-zero)                | q (G columns)          | measurement rows           |
|------------------|--------------------------|-----------------------------|------------------------|----------------------------|
| point_mass       | h, v, a                  | h'=v, v'=a                  | jerk -> a              | height: h; accel: a        |
| offset           | h, v, a, a_off           | h'=v, v'=a                  | jerk -> a, drift -> a_off | height: h; accel: a + a_off |
| pressure         | h, v, a, p               | h'=v, v'=a, p'=(dp/dh) v    | jerk -> a, dp -> p     | height: h; accel: a; pressure: p |
| pitch            | h, v, a, a_off, phi      | h'=v, v'=a                  | jerk, drift, pitch rate | height: h; accel: a + a_off; pitch: phi |
| accel_input      | h, v                     | h'=v; B: v'=u               | accel noise -> v (G=B) | height: h                  |

In `pressure`, dp/dh is linearised about the current estimate (the thesis's KP_h): the model is
discretised at dp/dh = 0 and 1 and Ad(k) = Ad(0) + k (Ad(1) - Ad(0)), which is exact here because
every power of A is linear in k (A is nilpotent and p feeds nothing back).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class ModelSpec:
    name: str
    states: tuple[str, ...]
    A: np.ndarray
    B: np.ndarray
    G: np.ndarray
    noise_inputs: tuple[str, ...]  # names of the q components (columns of G)
    rows: dict[str, np.ndarray]  # measurement kind -> C row
    A_scheduled: np.ndarray | None = None  # dA/dk for a scheduled parameter k (pressure model)
    input_kind: str | None = None  # "accel" when the acceleration is the input u
    description: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.states)

    def index(self, state: str) -> int:
        return self.states.index(state)


def _chain(n: int) -> np.ndarray:
    A = np.zeros((n, n))
    A[0, 1] = 1.0  # h' = v
    if n > 2:
        A[1, 2] = 1.0  # v' = a
    return A


def _row(n: int, *entries: tuple[int, float]) -> np.ndarray:
    c = np.zeros(n)
    for i, value in entries:
        c[i] = value
    return c


def point_mass() -> ModelSpec:
    n = 3
    G = np.zeros((n, 1))
    G[2, 0] = 1.0
    return ModelSpec(
        "point_mass",
        ("h", "v", "a"),
        _chain(n),
        np.zeros((n, 1)),
        G,
        ("jerk",),
        {"height": _row(n, (0, 1.0)), "accel": _row(n, (2, 1.0))},
        description="point mass h, v, a (thesis 2.4.2)",
    )


def offset() -> ModelSpec:
    n = 4
    G = np.zeros((n, 2))
    G[2, 0] = 1.0
    G[3, 1] = 1.0
    return ModelSpec(
        "offset",
        ("h", "v", "a", "a_off"),
        _chain(n),
        np.zeros((n, 1)),
        G,
        ("jerk", "offset_drift"),
        {"height": _row(n, (0, 1.0)), "accel": _row(n, (2, 1.0), (3, 1.0))},
        description="point mass with accelerometer offset (thesis 3.2.2)",
    )


def pressure() -> ModelSpec:
    n = 4
    G = np.zeros((n, 2))
    G[2, 0] = 1.0
    G[3, 1] = 1.0
    dA = np.zeros((n, n))
    dA[3, 1] = 1.0  # p' = (dp/dh) v
    return ModelSpec(
        "pressure",
        ("h", "v", "a", "p"),
        _chain(n),
        np.zeros((n, 1)),
        G,
        ("jerk", "pressure"),
        {"height": _row(n, (0, 1.0)), "accel": _row(n, (2, 1.0)), "pressure": _row(n, (3, 1.0))},
        A_scheduled=dA,
        description="point mass with pressure state, dp/dh linearised (thesis 2.4.3)",
    )


def pitch() -> ModelSpec:
    n = 5
    G = np.zeros((n, 3))
    G[2, 0] = 1.0
    G[3, 1] = 1.0
    G[4, 2] = 1.0
    return ModelSpec(
        "pitch",
        ("h", "v", "a", "a_off", "phi"),
        _chain(n),
        np.zeros((n, 1)),
        G,
        ("jerk", "offset_drift", "pitch_rate"),
        {"height": _row(n, (0, 1.0)), "accel": _row(n, (2, 1.0), (3, 1.0)), "pitch": _row(n, (4, 1.0))},
        description="point mass with offset and pitch angle (thesis 2.4.4, listing 3.2)",
    )


def accel_input() -> ModelSpec:
    n = 2
    B = np.array([[0.0], [1.0]])
    return ModelSpec(
        "accel_input",
        ("h", "v"),
        _chain(n),
        B,
        B.copy(),
        ("accel_noise",),
        {"height": _row(n, (0, 1.0))},
        input_kind="accel",
        description="h, v with the measured acceleration as input u (thesis 3.2.2)",
    )


MODELS = {"point_mass": point_mass, "offset": offset, "pressure": pressure, "pitch": pitch, "accel_input": accel_input}
