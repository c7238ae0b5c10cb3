"""A sensor's faults as seeded data, applied sample by sample: the one implementation of the
fault rules (sim.sensors.faults lists them), for the sensor bank's compiled emission
(sim.sensors.bank_kernels.emit) and for a SensorStream (the GPS, the magnetometer, the open loop).
This module plans them and holds the plan's layout; the rules are compiled in
sim/sensors/fault_plan_kernels.py (fault_sample, apply_fault_plan).

A flight's faults are planned when its stream is made (SensorStream): one FAULT_PLAN record per
fault, and for each `spikes` fault one row of what its spike adds to every planned sample
(value * sign where the sample's uniform draw is below the probability, 0 elsewhere). Then, for a
sample at time t with the readings y (after range and quantisation), the faults act in their
order, each only while start_s <= t < end_s:

    dropout     the sample does not exist (its values are left as they are)
    stuck       y = held, the last readings of a sample that was neither dropped nor stuck
    bias_step   y = y + value
    spikes      y = y + spike (its planned row)
    nan         y = NaN
    saturation  y = range_max (per channel)

and a sample that is neither dropped nor stuck becomes the held one (its readings; where a
reading is NaN, the one beneath the faults). Before any such sample, `held` is NaN.
"""

from __future__ import annotations

import numpy as np

from sim.sensors.faults import FAULT_KINDS, Fault

DROPOUT, STUCK, BIAS_STEP, SPIKES, NAN, SATURATION = (
    FAULT_KINDS.index(kind) for kind in ("dropout", "stuck", "bias_step", "spikes", "nan", "saturation")
)

FAULT_PLAN = np.dtype(
    [
        ("kind", np.int64),  # FAULT_KINDS.index
        ("start", np.float64),  # s, the sample's own time
        ("end", np.float64),  # s (inf: to the end)
        ("value", np.float64),  # bias_step's offset
        ("spike_row", np.int64),  # spikes: its row of the spike plan (-1 for the other kinds)
    ],
    align=True,
)


def plan_faults(
    faults: list[Fault], spike_draws: list[tuple[np.ndarray, np.ndarray]], n: int
) -> tuple[np.ndarray, np.ndarray]:
    """The FAULT_PLAN records of a flight's faults and their spike rows (spikes faults x n planned
    samples), from each spikes fault's uniform draws and signs (in the order of the faults)."""
    plan = np.zeros(len(faults), dtype=FAULT_PLAN)
    spikes = np.zeros((len(spike_draws), n))
    draws = iter(spike_draws)
    for i, fault in enumerate(faults):
        plan[i] = (FAULT_KINDS.index(fault.kind), fault.start_s, fault.end_s, fault.value, -1)
        if fault.kind == "spikes":
            row = len([f for f in faults[:i] if f.kind == "spikes"])
            draw, sign = next(draws)
            plan["spike_row"][i] = row
            hit = draw < fault.probability
            spikes[row, hit] = fault.value * sign[hit]
    return plan, spikes
