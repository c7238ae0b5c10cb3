"""Benchmark: JSBSim stepping Tell alone versus tellsim's full truth recording.

Prints steps per second of each (median of five runs, same process, same number of steps) and
the ratio, so later work can state its cost against JSBSim itself:

    .venv/bin/python scripts/bench_truth.py [--runs 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
os.environ.setdefault("JSBSIM_DEBUG", "0")

import jsbsim  # noqa: E402

from sim.model_files import DEFAULT_ROCKET  # noqa: E402
from sim.rocket import load_rocket  # noqa: E402
from sim.scenario import truth_scenario  # noqa: E402
from sim.truth import fly_truth  # noqa: E402


def ignited_model() -> jsbsim.FGFDMExec:
    """Tell on the pad at dt = 1 ms with the motor lit, ready to step."""
    fdm = jsbsim.FGFDMExec(str(REPO))
    fdm.set_dt(0.001)
    fdm.load_model("tell")
    fdm.load_ic("launch", True)
    fdm.run_ic()
    fdm["fcs/throttle-cmd-norm"] = 1.0
    return fdm


def jsbsim_alone(steps: int) -> float:
    """Seconds for `steps` bare fdm.run() calls of the ignited model (construction excluded)."""
    fdm = ignited_model()
    start = time.perf_counter()
    for _ in range(steps):
        fdm.run()
    return time.perf_counter() - start


def truth_recording(rocket) -> tuple[float, int]:
    """Seconds for one full truth flight (construction, rail, recording, conversion) and its steps."""
    start = time.perf_counter()
    record = fly_truth(REPO, "tell", truth_scenario(rocket))
    return time.perf_counter() - start, len(record)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    rocket = load_rocket(DEFAULT_ROCKET)
    _, steps = truth_recording(rocket)  # warm-up; also fixes the step count
    alone, full = [], []
    for _ in range(args.runs):
        alone.append(jsbsim_alone(steps))
        full.append(truth_recording(rocket)[0])
    t_alone, t_full = statistics.median(alone), statistics.median(full)
    print(f"steps per flight              {steps}")
    print(f"JSBSim stepping alone         {steps / t_alone:10.0f} steps/s  (median of {args.runs})")
    print(f"full truth recording          {steps / t_full:10.0f} steps/s  (median of {args.runs})")
    print(f"cost ratio truth / JSBSim     {t_full / t_alone:10.2f}")


if __name__ == "__main__":
    main()
