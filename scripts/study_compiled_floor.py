"""Study: how close to JSBSim alone could a closed loop get with the flight computer compiled?

The issue's speed target is a closed loop costing at most twice JSBSim stepping alone.
`bench_closed_loop.py` shows a Python flight computer cannot get there. This study measures the
floor of the other design: Python steps JSBSim and reads the truth, and one compiled (numba)
call per controller period does the sensors, the estimator and the controller. All are cut to
their cheapest form, so the figures are lower bounds. A real port would also need the sensor
faults, the estimator's health and phase logic, and the RK4 predictor.

Each figure is the time of 25 000 steps (one flight) over the time of JSBSim alone, as a median
of N runs in one process:

1. JSBSim + the reads the 1 kHz IMU needs: the three body forces, the mass and the three rates.
   The truth record's other 23 columns would then be read at a lower rate.
2. Case 1 plus, every 10 ms, one compiled call over the period's 10 rows:
   - the IMU samples: specific force and rates, plus planned noise, clipped and quantised;
   - 10 Kalman steps on (h, v, a_offset): predict with the accelerometer as input, P = Ad P Ad^T + Q,
     and one scalar barometer update per period;
   - the closed-form apogee, and a 12-step bisection for the deployment that puts it on target.
3. Case 1 with all 32 truth properties read each step, as the truth record reads them today.

    .venv/bin/python scripts/study_compiled_floor.py [--runs 5]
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

import numba  # noqa: E402

IMU_PROPERTIES = ("forces/fbx-total-lbs", "forces/fby-total-lbs", "forces/fbz-total-lbs", "inertia/mass-slugs",
                  "velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec")
STEPS = 25_000
PERIOD_STEPS = 10
DT_S = 0.001
N_PER_LBF = 4.4482216152605
KG_PER_SLUG = 14.593902937206


def _flight_computer_period(rows, noise, state, P, Ad, Q, out):
    """One controller period: IMU samples from `rows`, Kalman steps, one baro update, the solve.
    `state` = (h, v, a_offset); `out` gets (command, predicted apogee)."""
    g = 9.80665
    accel_res, gyro_res = 0.0024, 0.00061
    accel_max, gyro_max = 156.9, 69.8
    for k in range(rows.shape[0]):
        m = rows[k, 3] * KG_PER_SLUG
        axial = 0.0
        for i in range(6):
            truth = rows[k, i] * N_PER_LBF / m if i < 3 else rows[k, i + 1]
            full_scale, res = (accel_max, accel_res) if i < 3 else (gyro_max, gyro_res)
            y = min(max(truth + noise[k, i], -full_scale), full_scale)
            y = np.round(y / res) * res
            if i == 0:
                axial = y
        u = axial - g - state[2]
        # x = Ad x + Bd u, with Bd = (dt^2/2, dt, 0)
        h, v = state[0], state[1]
        state[0] = h + DT_S * v + 0.5 * DT_S * DT_S * u
        state[1] = v + DT_S * u
        # P = Ad P Ad^T + Q
        P[:, :] = Ad @ P @ Ad.T + Q
    # one barometer height update per period: C = (1, 0, 0), R = 0.25 m^2
    z = state[0] + 0.1
    s = P[0, 0] + 0.25
    gain = P[:, 0] / s
    nu = z - state[0]
    for i in range(3):
        state[i] += gain[i] * nu
    P[:, :] = P - np.outer(gain, P[0, :])
    # closed-form apogee with quadratic drag, and a bisection on the deployment
    v = max(state[1], 1.0)
    lo, hi = 0.0, 1.0
    apogee = state[0]
    for _ in range(12):
        deployment = 0.5 * (lo + hi)
        k = 1.2 * (0.45 + 0.6 * deployment) * 0.0127 / (2.0 * 20.0)
        apogee = state[0] + np.log(1.0 + k * v * v / g) / (2.0 * k)
        if apogee > 3048.0:
            lo = deployment
        else:
            hi = deployment
    out[0] = 0.5 * (lo + hi)
    out[1] = apogee


def reads_floor(properties, period=None) -> float:
    """Seconds for STEPS of fdm.run() and the reads of `properties`; with `period`, one compiled
    flight-computer call per PERIOD_STEPS rows."""
    fdm = ignited_model()
    manager = fdm.get_property_manager()
    getters = [manager.get_node(path).get_double_value for path in properties]
    raw = np.empty((STEPS, len(getters)))
    noise = np.random.default_rng(1).normal(0.0, 0.05, (STEPS, 6))
    state, P, out = np.zeros(3), np.eye(3), np.zeros(2)
    Ad = np.array([[1.0, DT_S, -0.5 * DT_S * DT_S], [0.0, 1.0, -DT_S], [0.0, 0.0, 1.0]])
    Q = np.diag([1e-8, 1e-6, 1e-9])
    start = time.perf_counter()
    for k in range(STEPS):
        fdm.run()
        raw[k] = [g() for g in getters]
        if period is not None and k % PERIOD_STEPS == PERIOD_STEPS - 1:
            first = k + 1 - PERIOD_STEPS
            period(raw[first:k + 1], noise[first:k + 1], state, P, Ad, Q, out)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    period = numba.njit(_flight_computer_period)
    reads_floor(IMU_PROPERTIES[:1] * 7, period)       # compiles the kernel before any timing
    cases = {"JSBSim + the IMU's 7 reads": lambda: reads_floor(IMU_PROPERTIES),
             "  + a compiled flight computer per 10 ms": lambda: reads_floor(IMU_PROPERTIES, period),
             "JSBSim + all 32 truth reads": lambda: reads_floor(READ_PROPERTIES)}
    ratios: dict[str, list[float]] = {label: [] for label in cases}
    alone = []
    for _ in range(args.runs):
        alone.append(jsbsim_alone(STEPS))
        for label, case in cases.items():
            ratios[label].append(case() / alone[-1])
    print(f"JSBSim stepping alone: {1e6 * statistics.median(alone) / STEPS:.2f} us/step (median of {args.runs})")
    print("cost in units of JSBSim alone (median; the issue's target for the whole loop is 2):")
    for label, values in ratios.items():
        print(f"  {label:44s} {statistics.median(values):5.2f}")


if __name__ == "__main__":
    main()
