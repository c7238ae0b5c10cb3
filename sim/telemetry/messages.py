"""The MAVLink 2 messages (common dialect) a ground station expects from a flight; built as the
flight is simulated by sim.telemetry.live. Times are simulation time since boot (the first
recorded step); integer fields are clamped to their range (vertical speed in cm/s overflows int16
in boost).

| message              | rate            | from                                                        |
|----------------------|-----------------|-------------------------------------------------------------|
| HEARTBEAT            | 1 Hz            | MAV_TYPE_ROCKET; standby on the pad, active in flight; armed from launch; phase in custom_mode |
| SYSTEM_TIME          | 1 Hz            | sim time since boot; unix time = EPOCH + sim time           |
| ATTITUDE             | `rate_hz`       | truth attitude (the estimators track vertical motion only)  |
| ALTITUDE             | `rate_hz`       | the estimate (relative), pad elevation + estimate (AMSL)     |
| GLOBAL_POSITION_INT  | `rate_hz`       | the pad's latitude/longitude, the estimate's height and speed |
| LOCAL_POSITION_NED   | `rate_hz`       | z = -h, vz = -v from the estimate                           |
| VFR_HUD              | `rate_hz`       | estimate climb and altitude, truth airspeed                 |
| HIGHRES_IMU          | `rate_hz`       | accelerometer, gyro, first barometer samples                 |
| SCALED_PRESSURE(2,3) | each barometer  | every sample of the first three barometers                   |
| GPS_RAW_INT          | the GPS rate    | fix 3 when the receiver gave a sample that second, else 1 (no fix, boost) |
| ESTIMATOR_STATUS     | `rate_hz`       | test ratios sqrt(NIS / gate) of height (pos_vert, hagl) and GPS vertical speed (vel); vertical accuracy |
| NAMED_VALUE_FLOAT    | `rate_hz`       | brake_cmd, brake_pos, apo_pred                               |
| NAMED_VALUE_FLOAT    | at the end, 3 times 1 s apart | apo_offic (the official altimeter's apogee), apo_geo (geometric), each with a STATUSTEXT |
| STATUSTEXT           | on each event   | lift-off, rail exit, burnout, brakes enabled, apogee (with its altitude) |
| descent (1 Hz)       | after apogee    | HEARTBEAT (descent, landed), GLOBAL_POSITION_INT, GPS_RAW_INT, ALTITUDE; STATUSTEXT at the drogue, the main, touchdown; 5 s of landed beacon after it |
"""

from __future__ import annotations

import math
from dataclasses import dataclass

EPOCH_UNIX_S = 1528977600.0  # 2018-06-14 12:00 UTC: Tell's Spaceport America Cup
PHASES = {"pad": 0, "boost": 1, "coast": 2, "descent": 3, "landed": 4}


@dataclass(frozen=True)
class TelemetryRates:
    rate_hz: float = 20.0


def _clamp(value: float, lo: int, hi: int) -> int:
    if not math.isfinite(value):
        return 0
    return int(max(lo, min(hi, round(value))))


def _i16(v):
    return _clamp(v, -32768, 32767)


def _u16(v):
    return _clamp(v, 0, 65535)


def _i32(v):
    return _clamp(v, -(2**31), 2**31 - 1)
