"""The MAVLink 2 messages (common dialect) a ground station expects from a flight, in time order.

Built from a finished LoopResult (truth, the estimate, sensor samples, the brake log). Times are
simulation time since boot (the first recorded step); integer fields are clamped to their range
(vertical speed in cm/s overflows int16 in boost).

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
| STATUSTEXT           | on each event   | lift-off, rail exit, burnout, brakes enabled, apogee (with its altitude) |
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mav

EPOCH_UNIX_S = 1528977600.0      # 2018-06-14 12:00 UTC: Tell's Spaceport America Cup
PHASES = {"pad": 0, "boost": 1, "coast": 2, "descent": 3}


@dataclass(frozen=True)
class TelemetryRates:
    rate_hz: float = 20.0


def _clamp(value: float, lo: int, hi: int) -> int:
    if not math.isfinite(value):
        return 0
    return int(max(lo, min(hi, round(value))))


def _i16(v): return _clamp(v, -32768, 32767)
def _u16(v): return _clamp(v, 0, 65535)
def _i32(v): return _clamp(v, -2**31, 2**31 - 1)


def flight_messages(result, pad_latitude_deg: float, pad_longitude_deg: float, pad_elevation_m: float,
                    rates: TelemetryRates = TelemetryRates()) -> list[tuple[float, object]]:
    """[(sim time since boot in s, message)] sorted by time."""
    c = result.record.columns
    t = c["time_s"]
    t0 = float(t[0])
    e = result.estimate.columns if result.estimate is not None else None
    ev = result.record.events
    est_ev = result.estimate.events if result.estimate is not None else {}
    launch = est_ev.get("launch_time_s", ev.get("ignition_time_s", 0.0))
    burnout = est_ev.get("burnout_time_s", ev.get("burnout_time_s", math.inf))
    apogee_t = ev.get("apogee_time_s", math.inf)
    out: list[tuple[float, object]] = []

    def boot_ms(ts: float) -> int:
        return _clamp((ts - t0) * 1000.0, 0, 2**32 - 1)

    def phase(ts: float) -> str:
        return "pad" if ts < launch else "boost" if ts < burnout else "coast" if ts < apogee_t else "descent"

    for ts in np.arange(t0, t[-1], 1.0):
        ph = phase(ts)
        armed = mav.MAV_MODE_FLAG_SAFETY_ARMED if ts >= launch else 0
        out.append((ts, mav.MAVLink_heartbeat_message(
            mav.MAV_TYPE_ROCKET, mav.MAV_AUTOPILOT_GENERIC, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | armed,
            PHASES[ph], mav.MAV_STATE_STANDBY if ph == "pad" else mav.MAV_STATE_ACTIVE, 3)))
        out.append((ts, mav.MAVLink_system_time_message(int((EPOCH_UNIX_S + ts) * 1e6), boot_ms(ts))))

    def at(column, ts, source=c, times=t):
        return float(np.interp(ts, times, source[column]))

    ctl = result.control if result.control else {}
    for ts in np.arange(t0, t[-1], 1.0 / rates.rate_hz):
        ms = boot_ms(ts)
        h = at("h_m", ts, e, e["time_s"]) if e is not None else at("altitude_agl_m", ts)
        v = at("v_mps", ts, e, e["time_s"]) if e is not None else -at("v_down_mps", ts)
        out.append((ts, mav.MAVLink_attitude_message(ms, math.radians(at("roll_deg", ts)),
                                                     math.radians(at("pitch_deg", ts)), math.radians(at("yaw_deg", ts)),
                                                     at("p_rad_s", ts), at("q_rad_s", ts), at("r_rad_s", ts))))
        out.append((ts, mav.MAVLink_altitude_message(int((ts - t0) * 1e6), pad_elevation_m + h, pad_elevation_m + h,
                                                     h, h, h, -1.0)))
        out.append((ts, mav.MAVLink_global_position_int_message(
            ms, _i32(pad_latitude_deg * 1e7), _i32(pad_longitude_deg * 1e7), _i32((pad_elevation_m + h) * 1000),
            _i32(h * 1000), 0, 0, _i16(-v * 100), 65535)))
        out.append((ts, mav.MAVLink_local_position_ned_message(ms, 0.0, 0.0, -h, 0.0, 0.0, -v)))
        out.append((ts, mav.MAVLink_vfr_hud_message(at("airspeed_mps", ts), abs(v), _clamp(at("yaw_deg", ts), -32768, 32767),
                                                    _u16(100 if ts < burnout and ts >= launch else 0), pad_elevation_m + h, v)))
        if e is not None:
            sigma = math.sqrt(max(at("h_var", ts, e, e["time_s"]), 0.0))
            i_e = min(int(np.searchsorted(e["time_s"], ts)), len(e["time_s"]) - 1)
            ratio = (lambda k: float(e[k][i_e]) if k in e else 0.0)  # noqa: E731 - last value, not interpolated
            flags = mav.ESTIMATOR_ATTITUDE | mav.ESTIMATOR_VELOCITY_VERT | mav.ESTIMATOR_POS_VERT_ABS
            out.append((ts, mav.MAVLink_estimator_status_message(
                int((ts - t0) * 1e6), flags, ratio("test_ratio_velocity"), 0.0, ratio("test_ratio_height"), 0.0,
                ratio("test_ratio_height"), 0.0, 0.0, sigma)))
        if len(ctl.get("time_s", [])):
            i = int(np.searchsorted(ctl["time_s"], ts, side="right")) - 1
            command = float(ctl["command"][i]) if i >= 0 else 0.0
            predicted = float(ctl["predicted_apogee_m"][i]) if i >= 0 else float("nan")
        else:
            command, predicted = 0.0, float("nan")
        for name, value in (("brake_cmd", command), ("brake_pos", at("airbrake_pos", ts)), ("apo_pred", predicted)):
            out.append((ts, mav.MAVLink_named_value_float_message(ms, name.encode(), value if math.isfinite(value) else 0.0)))
    _sensor_messages(result, out, t0, rates, boot_ms)
    _events(result, out, t0, launch, burnout)
    out.sort(key=lambda item: item[0])
    return out


def _sensor_messages(result, out, t0, rates, boot_ms) -> None:
    samples = result.samples
    kinds = {}
    for sid, data in samples.items():
        if "accel_x_mps2" in data:
            kinds.setdefault("accel", sid)
        elif "gyro_x_rad_s" in data:
            kinds.setdefault("gyro", sid)
        elif "pressure_pa" in data:
            kinds.setdefault("baros", []).append(sid)
        elif "height_msl_m" in data:
            kinds.setdefault("gps", sid)
    baros = kinds.get("baros", [])
    pressure_messages = (mav.MAVLink_scaled_pressure_message, mav.MAVLink_scaled_pressure2_message,
                         mav.MAVLink_scaled_pressure3_message)
    for sid, make in zip(baros, pressure_messages):
        d = samples[sid]
        for ts, p, temp in zip(d["time_s"], d["pressure_pa"], d["temperature_k"]):
            if math.isfinite(p):
                out.append((float(ts), make(boot_ms(ts), p / 100.0, 0.0, _i16((temp - 273.15) * 100), 0)))
    if "accel" in kinds and "gyro" in kinds:
        a, g = samples[kinds["accel"]], samples[kinds["gyro"]]
        b = samples[baros[0]] if baros else None
        for ts in np.arange(t0, a["time_s"][-1] if len(a["time_s"]) else t0, 1.0 / rates.rate_hz):
            def s(d, k):
                return float(np.interp(ts, d["time_s"], d[k])) if len(d["time_s"]) else 0.0
            pressure = s(b, "pressure_pa") / 100.0 if b is not None else 0.0
            out.append((ts, mav.MAVLink_highres_imu_message(
                int((ts - t0) * 1e6), s(a, "accel_x_mps2"), s(a, "accel_y_mps2"), s(a, "accel_z_mps2"),
                s(g, "gyro_x_rad_s"), s(g, "gyro_y_rad_s"), s(g, "gyro_z_rad_s"), 0.0, 0.0, 0.0, pressure, 0.0, 0.0,
                (s(b, "temperature_k") - 273.15) if b is not None else 0.0, 0b1110111111111)))
    if "gps" in kinds:
        d = samples[kinds["gps"]]
        have = set(np.floor(d["time_s"]).astype(int).tolist())
        for second in range(int(math.floor(t0)), int(result.record.columns["time_s"][-1]) + 1):
            hits = np.nonzero(np.floor(d["time_s"]) == second)[0]
            ts = float(d["time_s"][hits[0]]) if len(hits) else float(second)
            if ts < t0:
                continue
            if second in have and len(hits):
                k = hits[0]
                out.append((ts, mav.MAVLink_gps_raw_int_message(
                    int((ts - t0) * 1e6), 3, _i32(d["latitude_deg"][k] * 1e7), _i32(d["longitude_deg"][k] * 1e7),
                    _i32(d["height_msl_m"][k] * 1000), 120, 200, _u16(math.hypot(d["v_north_mps"][k], d["v_east_mps"][k]) * 100),
                    65535, 12)))
            else:
                out.append((ts, mav.MAVLink_gps_raw_int_message(int((ts - t0) * 1e6), 1, 0, 0, 0, 65535, 65535, 0,
                                                                65535, 0)))


def _events(result, out, t0, launch, burnout) -> None:
    c = result.record.columns
    ev = result.record.events
    texts = [(launch, mav.MAV_SEVERITY_NOTICE, "lift-off detected")]
    if "rail_exit_time_s" in ev:
        texts.append((ev["rail_exit_time_s"], mav.MAV_SEVERITY_INFO, f"rail exit at {ev.get('rail_exit_speed_mps', 0):.1f} m/s"))
    if math.isfinite(burnout):
        texts.append((burnout, mav.MAV_SEVERITY_INFO, "burnout detected"))
    ctl = result.control or {}
    if len(ctl.get("time_s", [])):
        active = np.nonzero(ctl["state"] == 3)[0]
        if len(active):
            texts.append((float(ctl["time_s"][active[0]]), mav.MAV_SEVERITY_INFO, "airbrakes enabled"))
    if "apogee_time_s" in ev:
        texts.append((ev["apogee_time_s"], mav.MAV_SEVERITY_NOTICE,
                      f"apogee {float(np.max(c['altitude_agl_m'])):.1f} m AGL"))
    for ts, severity, text in texts:
        out.append((max(float(ts), t0), mav.MAVLink_statustext_message(severity, text.encode()[:50])))
