"""A sensor's planned faults applied to its samples, compiled (sim.sensors.fault_plan plans them and
holds the plan's layout): fault_sample for one sample, inside the sensor bank's kernels, and
apply_fault_plan for a window of samples."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim.sensors.fault_plan import BIAS_STEP, DROPOUT, NAN, SATURATION, SPIKES, STUCK


@njit(cache=True, inline="always")
def fault_sample(t, y, beneath, channels, plan, spikes, column, held, range_max):
    """One sample at time t, readings y[:channels] changed in place by the faults of `plan`
    (spikes[row, column] is this sample's spike), `held` updated; `beneath` is scratch room for
    the readings before the faults (no array made per sample). Returns whether it exists."""
    exists = True
    frozen = False
    for i in range(channels):
        beneath[i] = y[i]
    for f in range(plan.shape[0]):
        fault = plan[f]
        if t < fault.start or t >= fault.end:
            continue
        kind = fault.kind
        if kind == DROPOUT:
            exists = False
            frozen = True
            continue
        if kind == STUCK:
            frozen = True
        spike = spikes[fault.spike_row, column] if kind == SPIKES else 0.0
        for i in range(channels):
            if kind == STUCK:
                y[i] = held[i]
            elif kind == BIAS_STEP:
                y[i] += fault.value
            elif kind == SPIKES:
                if spike != 0.0:
                    y[i] += spike
            elif kind == NAN:
                y[i] = math.nan
            elif kind == SATURATION:
                y[i] = range_max[i]
    if not frozen:
        for i in range(channels):
            held[i] = beneath[i] if math.isnan(y[i]) else y[i]
    return exists


@njit(cache=True)
def apply_fault_plan(times, y, start, plan, spikes, held, range_max):
    """The faults on a window of samples: times and y (channels x samples, changed in place) are
    planned samples start.. of the stream. Returns the mask of the samples that exist."""
    n = len(times)
    keep = np.ones(n, dtype=np.bool_)
    channels = y.shape[0]
    values, beneath = np.empty(channels), np.empty(channels)
    for k in range(n):
        for i in range(channels):
            values[i] = y[i, k]
        keep[k] = fault_sample(times[k], values, beneath, channels, plan, spikes, start + k, held, range_max)
        for i in range(channels):
            y[i, k] = values[i]
    return keep
