"""Benchmark: campaign throughput with 1 and 2 local workers, and the Dask path's overhead.

Flies the same dispersed flights (closed loop, no oracle twin) three ways and prints flights per
minute: serial, a process pool of 2, a Dask LocalCluster of 2 worker processes. Flights are
independent, so 2 workers on 2 cores should give close to 2x. In the same run, JSBSim stepping Tell
alone (bare fdm.run(), the nominal flight's number of steps) gives the serial campaign flight's cost
as a multiple of JSBSim alone, measured in rounds that alternate the two (the median of the rounds' ratios).

Two floors, both bare fdm.run() calls from Python with the motor lit at the first step:
  - the nominal Tell for the nominal flight's steps (the issue's figure: one model, no wind);
  - each campaign flight's own model for that flight's own steps: its dispersed rocket files, its
    turbulence and its seed, so the floor holds the JSBSim work the dispersions add (Tustin
    turbulence on two flights in three). A twin FGFDMExec is loaded beside each flight while its
    files exist; its load is taken off the flight's time, its stepping is timed after the round.

    .venv/bin/python scripts/bench_campaign.py [--flights 12] [--mode closed|truth]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import sim.truth as truth_module  # noqa: E402
from sim.campaign import CampaignSpec, run_campaign  # noqa: E402


class SameFlightTwins:
    """While installed, every TruthFlight made also loads a bare JsbsimRocket of the same files and
    scenario (its twin, truth.scenario_rocket); `seconds_loading` is what those loads took, `bare_seconds()` steps each
    twin, motor lit, for as many steps as its flight recorded and returns the total time."""

    def __init__(self):
        self.pairs: list[tuple[object, object]] = []
        self.seconds_loading = 0.0
        self._original = truth_module.TruthFlight.__init__
        twins = self

        def init(flight, jsbsim_root, model_name, scenario):
            twins._original(flight, jsbsim_root, model_name, scenario)
            began = time.perf_counter()
            twin = truth_module.scenario_rocket(jsbsim_root, model_name, scenario)
            twins.pairs.append((flight, twin))
            twins.seconds_loading += time.perf_counter() - began

        truth_module.TruthFlight.__init__ = init

    def remove(self) -> None:
        truth_module.TruthFlight.__init__ = self._original

    def bare_seconds(self) -> float:
        total = 0.0
        for flight, twin in self.pairs:
            fdm = twin._fdm
            fdm["fcs/throttle-cmd-norm"] = 1.0
            steps = int(flight._n)
            began = time.perf_counter()
            for _ in range(steps):
                fdm.run()
            total += time.perf_counter() - began
        return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flights", type=int, default=12)
    parser.add_argument("--mode", choices=("closed", "truth"), default="closed")
    args = parser.parse_args()
    spec = CampaignSpec.default(seed=2, mode=args.mode, with_oracle=False)
    indices = list(range(args.flights))
    timings = {}
    for label, kwargs in (
        ("serial", dict(workers=1)),
        ("pool x2", dict(workers=2)),
        ("dask local x2", dict(workers=2, dask_local=True)),
    ):
        start = time.perf_counter()
        rows = list(run_campaign(spec, indices, **kwargs))
        timings[label] = time.perf_counter() - start
        failed = sum(r["status"] != "ok" for r in rows)
        print(
            f"{label:14s} {len(rows) / timings[label] * 60:7.1f} flights/min  ({timings[label]:.1f} s, {failed} failed)"
        )
    from scripts.bench_truth import jsbsim_alone, truth_recording
    from sim.model_files import DEFAULT_ROCKET
    from sim.rocket import load_rocket

    _, steps = truth_recording(load_rocket(DEFAULT_ROCKET))
    # the ratio in rounds: JSBSim alone, then a few serial campaign flights, by turns, so that the
    # machine's drift (up to 2x within minutes on a shared machine) moves both sides of each ratio
    ratios, alone_s, flight_s, same_ratios, same_s = [], [], [], [], []
    chunk = 3
    for start in range(0, len(indices), chunk):
        alone = jsbsim_alone(steps)
        part = indices[start : start + chunk]
        twins = SameFlightTwins()
        try:
            began = time.perf_counter()
            list(run_campaign(spec, part, workers=1))
            per_flight = (time.perf_counter() - began - twins.seconds_loading) / len(part)
        finally:
            twins.remove()
        same = twins.bare_seconds() / len(part)
        ratios.append(per_flight / alone)
        same_ratios.append(per_flight / same)
        alone_s.append(alone)
        same_s.append(same)
        flight_s.append(per_flight)
    rounds = f"median of {len(ratios)} rounds of {chunk} flights"
    print(
        f"JSBSim alone, {steps} steps       {statistics.median(alone_s):.3f} s; a serial campaign flight "
        f"{statistics.median(flight_s):.3f} s: {statistics.median(ratios):.2f} times JSBSim alone "
        f"({rounds} by turns with JSBSim alone; rounds {min(ratios):.2f}-{max(ratios):.2f})"
    )
    print(
        f"the same flights' JSBSim alone   {statistics.median(same_s):.3f} s a flight (each flight's own model "
        f"and steps): the flight is {statistics.median(same_ratios):.2f} times it "
        f"({rounds}; rounds {min(same_ratios):.2f}-{max(same_ratios):.2f})"
    )
    print(f"speed-up pool x2 / serial      {timings['serial'] / timings['pool x2']:.2f}")
    print(f"dask overhead vs pool          {timings['dask local x2'] / timings['pool x2'] - 1:+.1%}")


if __name__ == "__main__":
    main()
