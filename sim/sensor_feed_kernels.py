"""One controller period's sensors and estimator steps in one compiled call (period_kernel; sim.sensor_feed
holds the feed around it and the estimator's arrays' record)."""

from __future__ import annotations

from numba import njit

from estimator.c_calls import flight_steps, flight_steps_into, pad_steps, pad_steps_into
from estimator.flight import COMPILED_FLIGHT, COMPILED_PAD
from sim.sensors.bank_kernels import emit, imu_step_samples


@njit(cache=True)
def period_kernel(columns, steps, t_until, burnout_s, bank, estimator, x, P, row, in_place):
    """One period's sensor side in one call, from the truth rows' SENSOR_COLUMNS (sim.truth): the
    bank's samples (sim.sensors.bank_kernels.emit) and the compiled estimator steps over them when
    every step is the common case (sim.sensors.bank_kernels.imu_step_samples): `estimator.mode` is
    FlightEstimator.compiled_entry's, COMPILED_FLIGHT (the C flight steps, estimator.c_calls.flight_steps), COMPILED_PAD
    (c_calls.pad_steps) or 0 (none). Returns the columns, each bank sensor's first new sample, the
    steps run, x and P (x and P themselves, stepped, when in_place: c_calls.flight_steps_into)."""
    step_times = columns[0, columns.shape[1] - steps :]
    starts = emit(columns, t_until, burnout_s, bank)
    done = 0
    mode = estimator.mode
    if mode != 0:
        ok, accel, accel_t, gyro, gyro_t, baro, baro_t, present, gps, gps_t = imu_step_samples(step_times, starts, bank)
        samples = (step_times, accel, accel_t, gyro, gyro_t, baro, baro_t, present, gps, gps_t)
        memory, constants, log = estimator.memory, estimator.constants, estimator.log
        if ok and mode == COMPILED_FLIGHT:
            if in_place:
                done, x, P = flight_steps_into(samples, x, P, memory, constants, log, row)
            else:
                done, x, P = flight_steps(samples, x, P, memory, constants, log, row)
        elif ok and mode == COMPILED_PAD:
            if in_place:
                done, x, P = pad_steps_into(samples, x, P, memory, constants, log, row)
            else:
                done, x, P = pad_steps(samples, x, P, memory, constants, log, row)
    return columns, starts, done, x, P
