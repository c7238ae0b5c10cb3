"""Sensor faults: scheduled from a start time, or random (occurring with a chance per flight).

| kind       | effect on the samples from start_s on                                      |
|------------|-----------------------------------------------------------------------------|
| dropout    | no samples at all (not zeros)                                               |
| stuck      | every channel holds the last value of a sample neither dropped nor stuck    |
| bias_step  | `value` added to every channel                                              |
| spikes     | with probability `probability` per sample, +-`value` added                  |
| nan        | every channel reads NaN                                                     |
| saturation | every channel reads its range maximum                                       |

A random fault has `chance` < 1 (the probability that it happens in a flight) and/or a start
window `start_window_s = (earliest, latest)`; `realise(rng)` draws whether and when it happens,
giving a scheduled fault or None. A duration, if given, keeps its length from the drawn start.
A flight's faults act through their plan (sim.sensors.fault_plan: the one implementation, for the
sensor bank and the streams alike).

On the command line a fault is `SENSOR:KIND@START_S[-END_S][=VALUE]` (see `parse_fault`), e.g.
`baro1:stuck@5`, `accel:bias_step@4=0.5`, `gps:dropout@10-20`, `baro2:spikes@3=200`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace

import numpy as np

from sim.errors import TellsimError

FAULT_KINDS = ("dropout", "stuck", "bias_step", "spikes", "nan", "saturation")
DEFAULT_SPIKE_PROBABILITY = 0.01
_NUMBER = r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?"
_CLI_FAULT = re.compile(
    rf"^(?P<sensor>[A-Za-z0-9_]+):(?P<kind>[a-z_]+)@(?P<start>{_NUMBER})(?:-(?P<end>{_NUMBER}))?"
    rf"(?:=(?P<value>{_NUMBER}))?$"
)


@dataclass(frozen=True)
class Fault:
    kind: str
    start_s: float
    end_s: float = math.inf
    value: float = 0.0
    probability: float = 0.0  # spikes: chance per sample
    chance: float = 1.0  # chance that the fault happens in a flight
    start_window_s: tuple[float, float] | None = None  # random start, uniform in this window

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise TellsimError(f"fault kind must be one of {', '.join(FAULT_KINDS)}; got {self.kind!r}")
        if not (math.isfinite(self.start_s) and self.end_s > self.start_s):
            raise TellsimError(f"fault {self.kind}: need finite start_s < end_s")
        if self.kind == "spikes" and not 0 < self.probability <= 1:
            raise TellsimError("fault spikes: probability must be in (0, 1]")
        if not 0.0 <= self.chance <= 1.0:
            raise TellsimError(f"fault {self.kind}: chance must be within 0..1, got {self.chance}")
        if self.start_window_s is not None:
            lo, hi = self.start_window_s
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise TellsimError(f"fault {self.kind}: start_window_s must be [earliest, latest]")

    def summary(self) -> dict:
        """The scheduled fault as summary.json records it (an open end as null)."""
        return {
            "kind": self.kind,
            "start_s": self.start_s,
            "end_s": self.end_s if math.isfinite(self.end_s) else None,
            "value": self.value,
        }

    @property
    def is_random(self) -> bool:
        return self.chance < 1.0 or self.start_window_s is not None

    def realise(self, rng: np.random.Generator) -> Fault | None:
        """This flight's fault: None if it does not happen, else a scheduled copy."""
        if not self.is_random:
            return self
        happens = rng.random() < self.chance
        start = rng.uniform(*self.start_window_s) if self.start_window_s is not None else self.start_s
        if not happens:
            return None
        duration = self.end_s - self.start_s
        return replace(self, start_s=start, end_s=start + duration, chance=1.0, start_window_s=None)


def parse_fault(text: str) -> tuple[str, Fault]:
    """`SENSOR:KIND@START_S[-END_S][=VALUE]` -> (sensor id, scheduled fault)."""
    match = _CLI_FAULT.match(text.strip())
    if match is None:
        raise TellsimError(
            f"fault {text!r}: expected SENSOR:KIND@START_S[-END_S][=VALUE], e.g. baro1:stuck@5 or accel:bias_step@4=0.5"
        )
    kind = match["kind"]
    if kind not in FAULT_KINDS:
        raise TellsimError(f"fault {text!r}: kind must be one of {', '.join(FAULT_KINDS)}")
    try:
        start = float(match["start"])
        end = float(match["end"]) if match["end"] else math.inf
        value = float(match["value"]) if match["value"] else 0.0
    except ValueError:
        raise TellsimError(f"fault {text!r}: start, end and value must be numbers") from None
    if kind in ("bias_step", "spikes") and not match["value"]:
        raise TellsimError(f"fault {text!r}: {kind} needs a size, e.g. {match['sensor']}:{kind}@{start:g}=1.0")
    probability = DEFAULT_SPIKE_PROBABILITY if kind == "spikes" else 0.0
    return match["sensor"], Fault(kind, start, end, value, probability)


def fault_text(sensor_id: str, fault: Fault) -> str:
    """The command-line form of a fault that happened (parse_fault's input): SENSOR:KIND@START[-END][=VALUE]."""
    text = f"{sensor_id}:{fault.kind}@{fault.start_s:.3f}"
    if math.isfinite(fault.end_s):
        text += f"-{fault.end_s:.3f}"
    if fault.kind in ("bias_step", "spikes"):
        text += f"={fault.value:g}"
    return text
