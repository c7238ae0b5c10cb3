"""Benchmark: one closed-loop flight against JSBSim stepping the same model alone.

The closed loop is everything: JSBSim at 1 kHz, six sensors, the default estimator at 1 kHz, the
predictive controller at 100 Hz. Printed, each as a multiple of JSBSim stepping alone (bare
fdm.run() from Python, the same number of steps; median of N runs, same process):

- the closed loop (the issue's target: at most 2);
- where its time goes, from timers around each part (median over the runs): the compiled
  stretches (sim.compiled_periods) fly most periods, the rest (the pad, the rail, the GPS
  periods) goes through the Python parts below them;
- floors: JSBSim plus the truth record's 32 reads each step, from Python and from compiled code
  (sim.jsbsim_native), and the cheapest Kalman step Python can run (3 states, one scalar update,
  unrolled in floats).

    .venv/bin/python scripts/bench_closed_loop.py [--runs 5]
"""

from __future__ import annotations

import argparse
import collections
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import airbrake.computer  # noqa: E402
import estimator.flight  # noqa: E402
import sim.compiled_periods  # noqa: E402
import sim.estimation  # noqa: E402
import sim.loop  # noqa: E402
import sim.sensor_feed  # noqa: E402
import sim.sensors.stream  # noqa: E402
import sim.truth  # noqa: E402
from airbrake.controllers import ControllerConfig  # noqa: E402
from estimator.presets import DEFAULT_ESTIMATOR, preset  # noqa: E402
from scripts.bench_truth import ignited_model, jsbsim_alone  # noqa: E402
from sim.flight_computer import vehicle_model  # noqa: E402
from sim.loop import FlightComputerSetup, fly  # noqa: E402
from sim.model_files import DEFAULT_ROCKET  # noqa: E402
from sim.rocket import load_rocket  # noqa: E402
from sim.scenario import truth_scenario  # noqa: E402
from sim.sensors.suite import DEFAULT_SUITE, load_suite  # noqa: E402

PARTS = (
    ("compiled stretches (JSBSim, sensors, estimator, controller)", sim.compiled_periods.CompiledPeriods, "run"),
    ("JSBSim steps + truth recording (Python periods)", sim.truth.TruthFlight, "advance"),
    ("sensors + compiled estimator (one call a period)", sim.sensor_feed, "period_kernel"),
    ("other sensors (GPS, magnetometer)", sim.sensors.stream.SensorStream, "emit"),
    ("truth rows (Python periods)", sim.truth.TruthFlight, "rows_since"),
    ("samples to Sample lists", sim.sensor_feed.SensorFeed, "_samples_per_step"),
    ("estimator step (Python loop)", estimator.flight.FlightEstimator, "step"),
    ("estimator steps (compiled, from Samples)", estimator.flight.FlightEstimator, "imu_steps"),
    ("estimate recording", sim.estimation.EstimateRecorder, "add"),
    ("controller", airbrake.computer.AirbrakeComputer, "decide"),
)


def closed_loop(rocket, suite, setup) -> tuple[float, int]:
    start = time.perf_counter()
    result = fly(REPO, "tell", truth_scenario(rocket), "closed", suite, 1, setup)
    return time.perf_counter() - start, len(result.record)


def timed_parts(seconds: collections.Counter):
    """Wrap each part's method with a timer adding to `seconds`; returns a function undoing it."""
    originals = []
    for label, owner, name in PARTS:
        method = getattr(owner, name)
        originals.append((owner, name, method))

        def timed(*args, _method=method, _label=label, **kwargs):
            start = time.perf_counter()
            try:
                return _method(*args, **kwargs)
            finally:
                seconds[_label] += time.perf_counter() - start

        setattr(owner, name, timed)

    def undo():
        for owner, name, method in originals:
            setattr(owner, name, method)

    return undo


def truth_reads_floor(steps: int, compiled: bool = False) -> float | None:
    """Seconds for `steps` of fdm.run() plus reading every property the truth record keeps into a
    row: from Python (cached property nodes, the cheapest read there is) or, with `compiled`, from
    compiled code (sim.jsbsim_native_kernels.run_steps, called per 10 steps; None where it is not available)."""
    import numpy as np

    from sim.jsbsim_adapter import READ_PROPERTIES
    from sim.jsbsim_native import native_stepper

    fdm = ignited_model()
    manager = fdm.get_property_manager()
    nodes = [manager.get_node(path) for path in READ_PROPERTIES]
    getters = [node.get_double_value for node in nodes]
    raw = np.empty((steps, len(getters)))
    if compiled:
        stepper, why = native_stepper(fdm, nodes)
        if stepper is None:
            print(f"(JSBSim cannot be stepped from compiled code here: {why})")
            return None
        stepper.run(raw, 0, 1)
        start = time.perf_counter()
        for k in range(1, steps, 10):
            stepper.run(raw, k, min(10, steps - k))
        return time.perf_counter() - start
    start = time.perf_counter()
    for k in range(steps):
        fdm.run()
        raw[k] = [g() for g in getters]
    return time.perf_counter() - start


def python_kalman_floor(steps: int) -> float:
    """Seconds for `steps` of the cheapest Kalman filter step Python runs: states (h, v, a) with a
    constant-acceleration model, one scalar height update per step, every product unrolled in
    floats (P symmetric, 6 entries). A real flight-computer step does far more than this."""
    dt, q, r = 0.001, 1e-3, 0.25
    h = v = a = 0.0
    p_hh, p_hv, p_ha, p_vv, p_va, p_aa = 1.0, 0.0, 0.0, 1.0, 0.0, 1.0
    half_dt2 = 0.5 * dt * dt
    start = time.perf_counter()
    for k in range(steps):
        z = 0.001 * k
        # x = Ad x
        h, v = h + dt * v + half_dt2 * a, v + dt * a
        # P = Ad P Ad^T + Q (jerk noise on a only)
        p_ha2 = p_ha + dt * p_va + half_dt2 * p_aa
        p_va2 = p_va + dt * p_aa
        p_hv2 = p_hv + dt * p_vv + half_dt2 * p_va + dt * p_ha2
        p_hh = (
            p_hh
            + 2 * dt * p_hv
            + dt * dt * p_vv
            + 2 * half_dt2 * p_ha
            + 2 * dt * half_dt2 * p_va
            + half_dt2 * half_dt2 * p_aa
        )
        p_vv = p_vv + 2 * dt * p_va + dt * dt * p_aa
        p_hv, p_ha, p_va, p_aa = p_hv2, p_ha2, p_va2, p_aa + q
        # scalar update with c = (1, 0, 0)
        s = p_hh + r
        kh, kv, ka = p_hh / s, p_hv / s, p_ha / s
        nu = z - h
        h, v, a = h + kh * nu, v + kv * nu, a + ka * nu
        p_aa -= ka * p_ha
        p_va -= kv * p_ha
        p_vv -= kv * p_hv
        p_ha -= kh * p_ha
        p_hv -= kh * p_hv
        p_hh -= kh * p_hh
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    rocket = load_rocket(DEFAULT_ROCKET)
    suite = load_suite(DEFAULT_SUITE)
    setup = FlightComputerSetup(
        preset(DEFAULT_ESTIMATOR, pad_elevation_m=rocket.launch.elevation_m),
        ControllerConfig(target_agl_m=rocket.target_apogee_agl_m),
        vehicle_model(rocket),
        rocket.launch.latitude_deg,
        rocket.launch.elevation_m,
    )
    _, steps = closed_loop(rocket, suite, setup)  # warm-up; fixes the step count
    alone, loop, reads, native_reads, kalman, shares = [], [], [], [], [], []
    for _ in range(args.runs):
        alone.append(jsbsim_alone(steps))
        loop.append(closed_loop(rocket, suite, setup)[0])
        reads.append(truth_reads_floor(steps))
        native_reads.append(truth_reads_floor(steps, compiled=True))
        kalman.append(python_kalman_floor(steps))
        seconds: collections.Counter = collections.Counter()
        undo = timed_parts(seconds)
        try:
            timed_total = closed_loop(rocket, suite, setup)[0]
        finally:
            undo()
        seconds["the loop itself (queues, samples, bookkeeping)"] = timed_total - sum(seconds.values())
        shares.append({label: t / alone[-1] for label, t in seconds.items()})
    t_alone = statistics.median(alone)
    print(f"steps per flight                        {steps}")
    print(
        f"JSBSim stepping alone                   {t_alone:8.3f} s  {1e6 * t_alone / steps:6.2f} us/step"
        f"  (median of {args.runs})"
    )
    print(f"closed loop                             {statistics.median(loop):8.3f} s")
    print(
        f"cost ratio closed loop / JSBSim         {statistics.median(c / a for c, a in zip(loop, alone)):8.2f}"
        "   (target <= 2)"
    )
    print("\nwhere the closed loop's time goes, in units of JSBSim alone (timers, median of the runs):")
    for label in shares[0]:
        print(f"  {label:62s} {statistics.median(s[label] for s in shares):6.2f}")
    print("\nfloors, in units of JSBSim alone:")
    print(f"  JSBSim + the truth's 32 reads, Python     {statistics.median(r / a for r, a in zip(reads, alone)):6.2f}")
    if None not in native_reads:
        print(
            f"  the same from compiled code               "
            f"{statistics.median(r / a for r, a in zip(native_reads, alone)):6.2f}"
        )
    print(f"  cheapest Python Kalman step (alone)       {statistics.median(k / a for k, a in zip(kalman, alone)):6.2f}")


if __name__ == "__main__":
    main()
