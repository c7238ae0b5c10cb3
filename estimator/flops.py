"""Counting the floating-point operations an estimator step really executes.

`Counted` wraps a float; every +, -, *, /, comparison-free arithmetic, ** and the functions of
estimator.fmath add to the counter of the `counting()` block they run in. An estimator is counted
by running its own step code with its arrays converted to object arrays of Counted
(`as_counted`), so the figure comes from the code that runs, not from a formula.

Costs: + - * / negation and abs count 1; sqrt counts 1 (the Cortex-M4 FPU has VSQRT); cos, sin
and a ** b with a non-integer b count POW_COST (a libm call costs tens of operations; 20 is the
figure used for the flight computer's budget); x ** 2 counts 1. Comparisons and copies are free,
as on the FPU they are not floating-point arithmetic.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np

POW_COST = 20


@dataclass
class FlopCounter:
    count: int = 0


_ACTIVE: list[FlopCounter] = []


def _tick(n: int = 1) -> None:
    if _ACTIVE:
        _ACTIVE[-1].count += n


@contextlib.contextmanager
def counting():
    counter = FlopCounter()
    _ACTIVE.append(counter)
    try:
        yield counter
    finally:
        _ACTIVE.pop()


def _v(x):
    return x.value if isinstance(x, Counted) else x


class Counted:
    __slots__ = ("value",)

    def __init__(self, value):
        self.value = float(_v(value))

    def __float__(self):
        return self.value

    def __repr__(self):
        return f"Counted({self.value!r})"

    def _op(self, other, fn):
        if isinstance(other, np.ndarray):
            return NotImplemented  # let numpy broadcast (it calls us element by element)
        _tick()
        return Counted(fn(self.value, _v(other)))

    def __add__(self, o):
        return self._op(o, lambda a, b: a + b)

    def __radd__(self, o):
        return self._op(o, lambda a, b: b + a)

    def __sub__(self, o):
        return self._op(o, lambda a, b: a - b)

    def __rsub__(self, o):
        return self._op(o, lambda a, b: b - a)

    def __mul__(self, o):
        return self._op(o, lambda a, b: a * b)

    def __rmul__(self, o):
        return self._op(o, lambda a, b: b * a)

    def __truediv__(self, o):
        return self._op(o, lambda a, b: a / b)

    def __rtruediv__(self, o):
        return self._op(o, lambda a, b: b / a)

    def __pow__(self, o):
        e = _v(o)
        _tick(1 if e == 2 else POW_COST)
        return Counted(self.value**e)

    def __rpow__(self, o):
        _tick(POW_COST)
        return Counted(_v(o) ** self.value)

    def __neg__(self):
        _tick()
        return Counted(-self.value)

    def __abs__(self):
        _tick()
        return Counted(abs(self.value))

    def apply(self, name: str, fn):
        _tick(1 if name == "sqrt" else POW_COST)
        return Counted(fn(self.value))

    # comparisons: free, return plain bools
    def __lt__(self, o):
        return self.value < _v(o)

    def __le__(self, o):
        return self.value <= _v(o)

    def __gt__(self, o):
        return self.value > _v(o)

    def __ge__(self, o):
        return self.value >= _v(o)

    def __eq__(self, o):
        return self.value == _v(o)

    def __hash__(self):
        return hash(self.value)

    def __bool__(self):
        return self.value != 0.0


def as_counted(array) -> np.ndarray:
    """A float array (or scalar) as an object array of Counted."""
    a = np.asarray(array, dtype=float)
    out = np.empty(a.shape, dtype=object)
    for idx in np.ndindex(a.shape):
        out[idx] = Counted(a[idx])
    return out


def as_float(array) -> np.ndarray:
    a = np.asarray(array, dtype=object)
    return np.vectorize(lambda v: float(_v(v)), otypes=[float])(a) if a.size else a.astype(float)


def count_step_flops(estimator, steps) -> list[int]:
    """Flops of each FlightEstimator.step over `steps` = [(t_s, [Sample, ...]), ...].

    Runs a deep copy of the estimator (its state as it is now) with its state, covariance and
    attitude as Counted arrays and every sample value as a Counted, so everything the step
    computes from data is counted, and the original estimator is left untouched."""
    import copy

    from estimator.samples import Sample

    est = copy.deepcopy(estimator)
    est.core.x = as_counted(est.core.x)
    est.core.P = as_counted(est.core.P)
    est._q = as_counted(est._q)
    counts = []
    for t_s, samples in steps:
        counted = [Sample(s.sensor_id, s.time_s, tuple(Counted(v) for v in s.values)) for s in samples]
        with counting() as counter:
            est.step(t_s, counted)
        counts.append(counter.count)
    return counts
