"""Sensor faults, scheduled from a start time (and optionally until an end time).

| kind       | effect on the samples from start_s on                                      |
|------------|-----------------------------------------------------------------------------|
| dropout    | no samples at all (not zeros)                                               |
| stuck      | every channel holds its last value before start_s                           |
| bias_step  | `value` added to every channel                                              |
| spikes     | with probability `probability` per sample, +-`value` added                  |
| nan        | every channel reads NaN                                                     |
| saturation | every channel reads its range maximum                                       |
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.errors import TellsimError

FAULT_KINDS = ("dropout", "stuck", "bias_step", "spikes", "nan", "saturation")


@dataclass(frozen=True)
class Fault:
    kind: str
    start_s: float
    end_s: float = math.inf
    value: float = 0.0
    probability: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise TellsimError(f"fault kind must be one of {', '.join(FAULT_KINDS)}; got {self.kind!r}")
        if not (math.isfinite(self.start_s) and self.end_s > self.start_s):
            raise TellsimError(f"fault {self.kind}: need finite start_s < end_s")
        if self.kind == "spikes" and not 0 < self.probability <= 1:
            raise TellsimError("fault spikes: probability must be in (0, 1]")


def apply_faults(samples: dict[str, np.ndarray], faults, ranges: dict[str, tuple[float, float]],
                 rng: np.random.Generator) -> dict[str, np.ndarray]:
    out = {k: v.copy() for k, v in samples.items()}
    channels = [k for k in out if k != "time_s"]
    for fault in faults:
        t = out["time_s"]
        active = (t >= fault.start_s) & (t < fault.end_s)
        if not active.any():
            continue
        if fault.kind == "dropout":
            out = {k: v[~active] for k, v in out.items()}
            continue
        for ch in channels:
            y = out[ch]
            if fault.kind == "stuck":
                before = np.nonzero(t < fault.start_s)[0]
                y[active] = y[before[-1]] if len(before) else np.nan
            elif fault.kind == "bias_step":
                y[active] += fault.value
            elif fault.kind == "spikes":
                hit = active & (rng.random(len(y)) < fault.probability)
                y[hit] += fault.value * rng.choice([-1.0, 1.0], hit.sum())
            elif fault.kind == "nan":
                y[active] = np.nan
            elif fault.kind == "saturation":
                y[active] = ranges.get(ch, (-np.inf, np.inf))[1]
    return out
