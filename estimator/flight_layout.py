"""The layout of the flight computer's state arrays, as estimator/c/ts_estimator.h declares it.

The C flight steps (ts_flight_steps, ts_pad_steps) keep their state in arrays the caller owns:
the flight state `memory` (q, the scalars, the IMU's last values, a row per barometer, the gyro
bias), the pad state (the scalars, the last values, a row per barometer, the calibration's
blocks), their constants and the steps' log. Which slot holds what is written once, as the
header's enums; the names here are read from it (estimator.c_library.enums), so Python and C
cannot disagree on an index. The packing helpers below put a flight's numbers in that order.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from estimator.c_library import ESTIMATOR_HEADERS, enums

_LAYOUT = enums(*ESTIMATOR_HEADERS)

# the flight state's scalars (the memory after q)
ACC_LAST_T = _LAYOUT["TS_ACC_LAST_T"]
ACC_REPEATS = _LAYOUT["TS_ACC_REPEATS"]
ACC_USED = _LAYOUT["TS_ACC_USED"]
ACC_LAST_ACCEPT = _LAYOUT["TS_ACC_LAST_ACCEPT"]
GYRO_LAST_T = _LAYOUT["TS_GYRO_LAST_T"]
GYRO_REPEATS = _LAYOUT["TS_GYRO_REPEATS"]
GYRO_USED = _LAYOUT["TS_GYRO_USED"]
LAST_ACCEL_S = _LAYOUT["TS_LAST_ACCEL_S"]
BURNOUT_COUNT = _LAYOUT["TS_BURNOUT_COUNT"]
PHASE = _LAYOUT["TS_PHASE"]
BURNOUT_T = _LAYOUT["TS_BURNOUT_T"]
APOGEE_T = _LAYOUT["TS_APOGEE_T"]
RATIO_ACCEL = _LAYOUT["TS_RATIO_ACCEL"]
ACCEL_FRESH = _LAYOUT["TS_ACCEL_FRESH"]
RATIO_HEIGHT = _LAYOUT["TS_RATIO_HEIGHT"]
ACC_HEALTH = _LAYOUT["TS_ACC_DROPPED"]  # the accelerometer's health (HEALTH_FIELDS) from here
GPS_LAST_ACCEPT = _LAYOUT["TS_GPS_LAST_ACCEPT"]  # the last use of a GPS height
ACC_INVALID = _LAYOUT["TS_ACC_INVALID"]
ACC_LAST_VALID = _LAYOUT["TS_ACC_LAST_VALID"]
GYRO_INVALID = _LAYOUT["TS_GYRO_INVALID"]
GYRO_LAST_VALID = _LAYOUT["TS_GYRO_LAST_VALID"]
GYRO_LAST_ACCEPT = _LAYOUT["TS_GYRO_LAST_ACCEPT"]
LAUNCH_T = _LAYOUT["TS_LAUNCH_T"]
STEPS = _LAYOUT["TS_STEPS"]  # steps run since the state was made
GPS_LAST_T = _LAYOUT["TS_GPS_LAST_T"]
GPS_REPEATS = _LAYOUT["TS_GPS_REPEATS"]
GPS_USED = _LAYOUT["TS_GPS_USED"]
GPS_INVALID = _LAYOUT["TS_GPS_INVALID"]
GPS_LAST_VALID = _LAYOUT["TS_GPS_LAST_VALID"]
GPS_H0 = _LAYOUT["TS_GPS_H0"]  # the pad's GPS height (NaN until the first fix)
GPS_HEALTH = _LAYOUT["TS_GPS_DROPPED"]  # the GPS's health (HEALTH_FIELDS) from here
RATIO_VELOCITY = _LAYOUT["TS_RATIO_VELOCITY"]
T0_K = _LAYOUT["TS_T0_K"]  # the pad temperature of the barometric formula (from lift-off)
N_SCALARS = _LAYOUT["TS_N_SCALARS"]
# a barometer's row of the flight state
BARO_LAST_T = _LAYOUT["TS_BARO_LAST_T"]
BARO_REPEATS = _LAYOUT["TS_BARO_REPEATS"]
BARO_USED = _LAYOUT["TS_BARO_USED"]
BARO_LAST_ACCEPT = _LAYOUT["TS_BARO_LAST_ACCEPT"]
BARO_LAST_P = _LAYOUT["TS_BARO_LAST_P"]
BARO_LAST_T_K = _LAYOUT["TS_BARO_LAST_T_K"]
BARO_P0 = _LAYOUT["TS_BARO_P0"]
BARO_HEALTH = _LAYOUT["TS_BARO_DROPPED"]  # a barometer's health (HEALTH_FIELDS) from here
BARO_INVALID = _LAYOUT["TS_BARO_INVALID"]
BARO_LAST_VALID = _LAYOUT["TS_BARO_LAST_VALID"]
N_BARO = _LAYOUT["TS_N_BARO"]
# a source's health as the C keeps it (enum ts_health): estimator.flight.SourceHealth's fields
HEALTH_FIELDS = tuple(
    name[len("TS_H_") :].lower()
    for name, _ in sorted(((n, v) for n, v in _LAYOUT.items() if n.startswith("TS_H_")), key=lambda item: item[1])
)
assert HEALTH_FIELDS == ("dropped", "forced", "agreeing", "rejected_in_row", "rejected")
# the phase codes
BOOST = _LAYOUT["TS_BOOST"]
COAST = _LAYOUT["TS_COAST"]
# the pad state's scalars
PAD_LAUNCH_COUNT = _LAYOUT["TS_PAD_LAUNCH_COUNT"]
PAD_BLOCK_START = _LAYOUT["TS_PAD_BLOCK_START"]
PAD_N_BLOCKS = _LAYOUT["TS_PAD_N_BLOCKS"]
PAD_DT_S = _LAYOUT["TS_PAD_DT_S"]
PAD_LIFTED_OFF = _LAYOUT["TS_PAD_LIFTED_OFF"]  # lifted off: the flight state holds the estimator's
N_PAD_SCALARS = _LAYOUT["TS_N_PAD_SCALARS"]
CAL_SLOTS = _LAYOUT["TS_CAL_SLOTS"]  # the calibration's older blocks' total, the second-newest block, the newest
# the pad constants (then the pad's Ad and GQG)
PK_DT_BLOCK = _LAYOUT["TS_PK_DT_BLOCK"]
PK_LAUNCH_ACCEL = _LAYOUT["TS_PK_LAUNCH_ACCEL"]
PK_LAUNCH_SAMPLES = _LAYOUT["TS_PK_LAUNCH_SAMPLES"]
PK_ACCEL_RANGE = _LAYOUT["TS_PK_ACCEL_RANGE"]
PK_GYRO_RANGE = _LAYOUT["TS_PK_GYRO_RANGE"]
PK_P_MIN = _LAYOUT["TS_PK_P_MIN"]
PK_P_MAX = _LAYOUT["TS_PK_P_MAX"]
PK_ZUPT_R = _LAYOUT["TS_PK_ZUPT_R"]
PK_V_INDEX = _LAYOUT["TS_PK_V_INDEX"]
PK_A_INDEX = _LAYOUT["TS_PK_A_INDEX"]
PK_BARO_R = _LAYOUT["TS_PK_BARO_R"]
PK_GATE = _LAYOUT["TS_PK_GATE"]
PK_T0 = _LAYOUT["TS_PK_T0"]
PK_LAPSE = _LAYOUT["TS_PK_LAPSE"]
PK_PAD_ELEVATION = _LAYOUT["TS_PK_PAD_ELEVATION"]
PK_G0 = _LAYOUT["TS_PK_G0"]
PK_R_AIR = _LAYOUT["TS_PK_R_AIR"]
PK_EARTH_R = _LAYOUT["TS_PK_EARTH_R"]
PK_OFFSET_INDEX = _LAYOUT["TS_PK_OFFSET_INDEX"]
PK_OFFSET_LIMIT = _LAYOUT["TS_PK_OFFSET_LIMIT"]
PK_GROUND_T = _LAYOUT["TS_PK_GROUND_T"]
PK_LIFT_OFF = _LAYOUT["TS_PK_LIFT_OFF"]
PK_GPS_R_HEIGHT = _LAYOUT["TS_PK_GPS_R_HEIGHT"]  # the GPS's R on the pad (the flight constants have its latency)
PK_GPS_R_VZ = _LAYOUT["TS_PK_GPS_R_VZ"]
# sizes the C has room for
MAX_STATES = _LAYOUT["TS_MAX_STATES"]
MAX_BARO = _LAYOUT["TS_MAX_BARO"]
N_PAD_CONSTANTS = _LAYOUT["TS_N_PAD_CONSTANTS"]  # the pad constants' scalars, before Ad and GQG


class ImuConstants(NamedTuple):
    """What the flight steps need that is fixed for a flight (estimator.flight.FlightEstimator._imu_plan)."""

    dt: float
    Ad_boost: np.ndarray  # the phases' Ad and Gd Q Gd^T
    GQG_boost: np.ndarray
    Ad_coast: np.ndarray
    GQG_coast: np.ndarray
    c_accel: np.ndarray  # the accelerometer's C row
    r_accel_boost: float  # its R per phase
    r_accel_coast: float
    g0: float
    gate_nis: float
    accel_range: float
    gyro_range: float
    stuck_min_speed: float
    accel_stuck_samples: int
    gyro_stuck_samples: int
    accel_stale_s: float
    offset_index: int  # of a_off in x, -1 without one
    offset_limit: float
    burnout_samples: int
    baro_r_boost: float  # a barometer's R (Pa^2) per phase
    baro_r_coast: float
    lapse: float
    pad_elevation_m: float
    r_air: float
    earth_radius_m: float
    deweight_mach: float
    deweight_factor: float
    p_min: float  # the pressure range a barometer sample must be in
    p_max: float
    baro_stuck_samples: int
    drop_after: int  # the health rules: rejections in a row before a source is dropped or forced
    readmit_after: int  # agreeing samples in a row before a dropped source is taken back
    a_index: int  # of the acceleration in x (burnout without the accelerometer)
    gps_latency_s: float  # the GPS's fix is this old when it arrives
    gps_r_height_boost: float  # its height's and vertical speed's R per phase
    gps_r_height_coast: float
    gps_r_vz_boost: float
    gps_r_vz_coast: float
    gps_stuck_samples: int
    c_height: np.ndarray  # the height's C row (the GPS height)
    c_velocity: np.ndarray  # the vertical speed's (the GPS vertical speed)


# the constants' scalars in the header's order (TS_K_DT ... as dt ...), then these matrices
SCALAR_FIELDS = tuple(
    name[len("TS_K_") :].lower()
    for name, _ in sorted(((n, v) for n, v in _LAYOUT.items() if n.startswith("TS_K_")), key=lambda item: item[1])
)
MATRIX_FIELDS = ("Ad_boost", "GQG_boost", "Ad_coast", "GQG_coast", "c_accel", "c_height", "c_velocity")
assert len(SCALAR_FIELDS) == _LAYOUT["TS_N_CONSTANTS"]
assert set(SCALAR_FIELDS) | set(MATRIX_FIELDS) == set(ImuConstants._fields), "ts_estimator.h and ImuConstants differ"


def pack_constants(c: ImuConstants) -> np.ndarray:
    """The constants as one array: SCALAR_FIELDS, then each of MATRIX_FIELDS flattened."""
    return np.concatenate(
        [np.array([float(getattr(c, name)) for name in SCALAR_FIELDS])]
        + [np.ravel(getattr(c, name)).astype(float) for name in MATRIX_FIELDS]
    )


O_Q, O_SCALARS = 0, 4  # where q and the scalars start in the flight state


def memory_layout(n_baro: int) -> tuple[int, ...]:
    """Offsets in the flight state of q (4), the scalars, the accelerometer's and the gyro's last
    values (3 each), the barometers' rows (n_baro x N_BARO), the gyro bias (3) and the GPS's last
    values (6), and its size."""
    o_accel_last = O_SCALARS + N_SCALARS
    o_gyro_last = o_accel_last + 3
    o_baro = o_gyro_last + 3
    o_bias = o_baro + n_baro * N_BARO
    o_gps_last = o_bias + 3
    return O_Q, O_SCALARS, o_accel_last, o_gyro_last, o_baro, o_bias, o_gps_last, o_gps_last + 6


def pad_memory_layout(n_baro: int) -> tuple[int, ...]:
    """Offsets in the pad state of the calibration's counts (CAL_SLOTS x keys) and sums
    (CAL_SLOTS x keys x 3), and its size (the flight state follows it: ts_estimator.h)."""
    keys = 2 + n_baro
    o_counts = N_PAD_SCALARS
    o_sums = o_counts + CAL_SLOTS * keys
    return o_counts, o_sums, o_sums + 3 * CAL_SLOTS * keys


def log_width(n: int, n_baro: int) -> int:
    """Columns of the steps' log (TS_LOG_WIDTH): x (n), P's diagonal (n), the accelerometer's and
    the height's test ratios, a used flag per barometer (n_baro), then the step's time, the
    accelerometer's and the gyro's used flags, the vertical speed's test ratio and the GPS's used flag."""
    return 2 * n + 2 + n_baro + 5


def log_time_column(n: int, n_baro: int) -> int:
    return 2 * n + 2 + n_baro
