"""Study: what reading the truth record costs, and what reading less of it would save.

The closed loop's floor is JSBSim stepping plus reading the truth record each step. This study
gives the figures the decision on the record needs (README Speed, "What 2 would take"). Each
figure is the time of one flight's steps over the time of JSBSim alone, as a median of N runs in
one process. The rows are stored the way TruthFlight stores them (a list per step, into a numpy
array every 10 steps).

1. all 32 truth properties every step (the record today);
2. the 18 the sensors and the events need every step (time, height, vertical speed, the body
   forces, mass, rates, CG, thrust, the air data, theta, u), and the other 14 (latitude,
   longitude, north and east speed, the airflow, the brakes, the wind, phi, psi) every 10th
   step, to be interpolated in between;
3. the 7 the 1 kHz IMU needs (the body forces, the mass, the rates).

A run gave 1.59, 1.41 and 1.28: the stepping loop and the storing cost more than the reads.

    .venv/bin/python scripts/study_read_floor.py [--runs 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from scripts.bench_truth import ignited_model, jsbsim_alone  # noqa: E402
from sim.jsbsim_adapter import READ_PROPERTIES  # noqa: E402

SLOW = ("position/lat-geod-rad", "position/long-gc-rad", "velocities/v-north-fps", "velocities/v-east-fps",
        "velocities/u-aero-fps", "velocities/v-aero-fps", "velocities/w-aero-fps", "fcs/airbrake-cmd-norm",
        "fcs/airbrake-pos-norm", "atmosphere/total-wind-north-fps", "atmosphere/total-wind-east-fps",
        "atmosphere/total-wind-down-fps", "attitude/phi-rad", "attitude/psi-rad")
IMU = ("forces/fbx-total-lbs", "forces/fby-total-lbs", "forces/fbz-total-lbs", "inertia/mass-slugs",
       "velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec")


def stepping(steps: int, every_step: tuple[str, ...], every_tenth: tuple[str, ...]) -> float:
    """Seconds for `steps` of fdm.run() reading `every_step` each step and `every_tenth` each
    10th, stored as TruthFlight stores its rows."""
    fdm = ignited_model()
    manager = fdm.get_property_manager()
    fast = [manager.get_node(p).get_double_value for p in every_step]
    slow = [manager.get_node(p).get_double_value for p in every_tenth]
    raw = np.empty((steps, len(fast)))
    raw_slow = np.empty((steps // 10 + 1, max(1, len(slow))))
    run = fdm.run
    unstored: list[list[float]] = []
    stored = 0
    start = time.perf_counter()
    for k in range(steps):
        run()
        unstored.append([g() for g in fast])
        if k % 10 == 9:
            raw[stored:k + 1] = unstored
            stored, unstored = k + 1, []
            if slow:
                raw_slow[k // 10] = [g() for g in slow]
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--steps", type=int, default=25000)
    args = parser.parse_args()
    slow = tuple(p for p in READ_PROPERTIES if p in SLOW)
    needed = tuple(p for p in READ_PROPERTIES if p not in SLOW)
    cases = (("all 32 every step (the record today)", READ_PROPERTIES, ()),
             (f"{len(needed)} every step, {len(slow)} every 10th", needed, slow),
             ("the IMU's 7 every step", IMU, ()))
    ratios: dict[str, list[float]] = {label: [] for label, _, _ in cases}
    for _ in range(args.runs):
        alone = jsbsim_alone(args.steps)
        for label, fast, tenth in cases:
            ratios[label].append(stepping(args.steps, fast, tenth) / alone)
    print(f"JSBSim + reading the truth, in units of JSBSim stepping alone (median of {args.runs}):")
    for label, values in ratios.items():
        print(f"  {label:42s} {statistics.median(values):5.2f}")


if __name__ == "__main__":
    main()
