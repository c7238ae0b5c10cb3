"""What the flight computer receives: timestamped samples from sensors it knows by id and kind.

Channel order per kind (SI units):
    accelerometer  (f_x, f_y, f_z)                      specific force, body axes [m/s^2]
    gyroscope      (p, q, r)                            body rates [rad/s]
    barometer      (pressure, temperature)              [Pa], [K]
    gps            (lat, lon, height_msl, v_n, v_e, v_d) [deg], [deg], [m], [m/s]
    magnetometer   (b_x, b_y, b_z)                      [T] (not used by the estimators)
Body axes: x out of the nose, y right, z down.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

SENSOR_KINDS = ("accelerometer", "gyroscope", "barometer", "gps", "magnetometer")


@dataclass(frozen=True)
class SensorInfo:
    id: str
    kind: str
    rate_hz: float


class Sample(NamedTuple):
    """One sample (a named tuple: a thousand and more are made per second of flight)."""

    sensor_id: str
    time_s: float
    values: tuple[float, ...]
