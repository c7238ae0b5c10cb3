"""Telemetry as the flight is simulated: an observer of sim.loop.fly.

After each controller period it builds the messages that fall due in that period (the same
message set as sim.telemetry.messages, from the same quantities: the estimate, the sensor samples
of the period, the brake decision, the truth rows of the period) and hands each to the sinks:
a Streamer (paced) and/or a tlog file written packet by packet.
"""

from __future__ import annotations

import math
import struct

import numpy as np
from pymavlink.dialects.v20 import common as mav

from sim.telemetry.messages import EPOCH_UNIX_S, PHASES, TelemetryRates, _clamp, _i16, _i32, _u16
from sim.telemetry.tlog import packer

LANDED_BEACON_S = 5.0
# the official reading goes out this many times, 1 s apart: a radio (or a busy ground station's
# UDP socket) loses packets, and a value sent once at the very end is lost with one of them
FINAL_REPEATS = 3
"""After touchdown the stream goes on at 1 Hz for this long (HEARTBEAT landed, the landing
position), as a flight computer beacons for its recovery crew: a ground station that loses one
datagram still sees the landing and where it was."""


class TlogSink:
    def __init__(self, path, system_id: int = 1, component_id: int = 1, signing_key: bytes | None = None):
        self.handle = open(path, "wb")  # noqa: SIM115 - closed by close()
        self.link = packer(system_id, component_id)
        self.count = 0
        self._signing_key = signing_key

    def send(self, ts: float, message) -> None:
        if self._signing_key is not None and not self.link.signing.sign_outgoing:
            from sim.telemetry.signing import enable

            enable(self.link, self._signing_key)
        self.handle.write(struct.pack(">Q", int((EPOCH_UNIX_S + ts) * 1e6)))
        self.handle.write(message.pack(self.link))
        self.count += 1

    def close(self) -> int:
        self.handle.close()
        return self.count


class LiveTelemetry:
    def __init__(
        self,
        sinks,
        latitude_deg: float,
        longitude_deg: float,
        elevation_m: float,
        rates: TelemetryRates | None = None,
    ):
        rates = rates if rates is not None else TelemetryRates()
        self.sinks = sinks
        self.lat, self.lon, self.elev = latitude_deg, longitude_deg, elevation_m
        self.dt = 1.0 / rates.rate_hz
        self.t0: float | None = None
        self.next_fast = None
        self.next_slow = None
        self.said: set[str] = set()
        self.last: dict[str, tuple] = {}
        self.gps_seen_s = -math.inf
        self._last_sent_s = -math.inf

    def _send(self, ts: float, message) -> None:
        """To every sink at `ts`, or at the last message's time if that is later: an event found
        within a period (a STATUSTEXT at lift-off) goes out after the period's samples, and the
        stream's times must not run backwards (a tlog replays in its times' order)."""
        ts = max(ts, self._last_sent_s)
        self._last_sent_s = ts
        for sink in self.sinks:
            sink.send(ts, message)

    def _ms(self, ts: float) -> int:
        return _clamp((ts - self.t0) * 1000.0, 0, 2**32 - 1)

    def __call__(self, view) -> None:
        c = view.window.columns
        est = view.estimator
        if self.t0 is None:
            self.t0 = float(c["time_s"][0])
            self.next_fast = self.next_slow = self.t0
        t_now = view.t_s
        while self.next_slow <= t_now + 1e-9:  # the first message of all is a HEARTBEAT
            self._slow(self.next_slow, est)
            self.next_slow += 1.0
        self._samples(view)
        while self.next_fast <= t_now + 1e-9:
            self._fast(self.next_fast, view)
            self.next_fast += self.dt
        self._events(view)

    def _phase(self, est, apogee_seen: bool) -> str:
        if est.launch_time_s is None:
            return "pad"
        if est.burnout_time_s is None:
            return "boost"
        return "descent" if apogee_seen else "coast"

    def _slow(self, ts: float, est) -> None:
        phase = self._phase(est, "apogee" in self.said)
        armed = mav.MAV_MODE_FLAG_SAFETY_ARMED if est.launch_time_s is not None else 0
        self._send(
            ts,
            mav.MAVLink_heartbeat_message(
                mav.MAV_TYPE_ROCKET,
                mav.MAV_AUTOPILOT_GENERIC,
                mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | armed,
                PHASES[phase],
                mav.MAV_STATE_STANDBY if phase == "pad" else mav.MAV_STATE_ACTIVE,
                3,
            ),
        )
        self._send(ts, mav.MAVLink_system_time_message(int((EPOCH_UNIX_S + ts) * 1e6), self._ms(ts)))
        gps = self.last.get("gps")
        if gps is not None and ts - self.gps_seen_s < 1.0:
            lat, lon, height, vn, ve = gps
            self._send(
                ts,
                mav.MAVLink_gps_raw_int_message(
                    int((ts - self.t0) * 1e6),
                    3,
                    _i32(lat * 1e7),
                    _i32(lon * 1e7),
                    _i32(height * 1000),
                    120,
                    200,
                    _u16(math.hypot(vn, ve) * 100),
                    65535,
                    12,
                ),
            )
        else:
            self._send(
                ts, mav.MAVLink_gps_raw_int_message(int((ts - self.t0) * 1e6), 1, 0, 0, 0, 65535, 65535, 0, 65535, 0)
            )

    def _fast(self, ts: float, view) -> None:
        c = view.window.columns
        est = view.estimator
        ms = self._ms(ts)
        h, v = est.altitude_m, est.velocity_mps
        row = -1
        self._send(
            ts,
            mav.MAVLink_attitude_message(
                ms,
                math.radians(c["roll_deg"][row]) if "roll_deg" in c else 0.0,
                math.radians(c["pitch_deg"][row]) if "pitch_deg" in c else 0.0,
                math.radians(c["yaw_deg"][row]) if "yaw_deg" in c else 0.0,
                c["p_rad_s"][row],
                c["q_rad_s"][row],
                c["r_rad_s"][row],
            ),
        )
        self._send(
            ts, mav.MAVLink_altitude_message(int((ts - self.t0) * 1e6), self.elev + h, self.elev + h, h, h, h, -1.0)
        )
        self._send(
            ts,
            mav.MAVLink_global_position_int_message(
                ms,
                _i32(self.lat * 1e7),
                _i32(self.lon * 1e7),
                _i32((self.elev + h) * 1000),
                _i32(h * 1000),
                0,
                0,
                _i16(-v * 100),
                65535,
            ),
        )
        self._send(ts, mav.MAVLink_local_position_ned_message(ms, 0.0, 0.0, -h, 0.0, 0.0, -v))
        burning = est.launch_time_s is not None and est.burnout_time_s is None
        self._send(
            ts,
            mav.MAVLink_vfr_hud_message(
                float(c["airspeed_mps"][row]), abs(v), 0, _u16(100 if burning else 0), self.elev + h, v
            ),
        )
        sigma = math.sqrt(max(float(est.P[0, 0]), 0.0))
        ratio = est.innovation_ratio
        self._send(
            ts,
            mav.MAVLink_estimator_status_message(
                int((ts - self.t0) * 1e6),
                mav.ESTIMATOR_ATTITUDE | mav.ESTIMATOR_VELOCITY_VERT | mav.ESTIMATOR_POS_VERT_ABS,
                ratio["velocity"],
                0.0,
                ratio["height"],
                0.0,
                ratio["height"],
                0.0,
                0.0,
                sigma,
            ),
        )
        predicted = view.predicted_apogee_m if math.isfinite(view.predicted_apogee_m) else 0.0
        for name, value in (
            ("brake_cmd", view.command),
            ("brake_pos", float(c["airbrake_pos"][row])),
            ("apo_pred", predicted),
        ):
            self._send(ts, mav.MAVLink_named_value_float_message(ms, name.encode(), float(value)))
        accel, gyro, baro = self.last.get("accel"), self.last.get("gyro"), self.last.get("baro")
        if accel is not None and gyro is not None:
            pressure, temp = (baro[0] / 100.0, baro[1] - 273.15) if baro is not None else (0.0, 0.0)
            self._send(
                ts,
                mav.MAVLink_highres_imu_message(
                    int((ts - self.t0) * 1e6), *accel, *gyro, 0.0, 0.0, 0.0, pressure, 0.0, 0.0, temp, 0b1110111111111
                ),
            )

    def descent(self, descent, t_s: float) -> None:
        """The descent to the landing (sim.descent.Descent): at 1 Hz a HEARTBEAT (phase descent,
        then landed), GLOBAL_POSITION_INT and GPS_RAW_INT of the position (a GPS fix under
        canopy), ALTITUDE; a STATUSTEXT at each deployment and at touchdown; then the landed
        beacon for LANDED_BEACON_S."""
        if self.t0 is None:
            return
        from sim.landing import to_lat_lon

        c = descent.columns
        events = [
            (descent.drogue_fire_s, "drogue fired"),
            (descent.main_fire_s, "main fired"),
            (descent.touchdown_s, f"landed {descent.drift_m:.0f} m from the pad"),
        ]
        said = set()
        ts = self.next_slow  # on the heartbeat's 1 Hz grid, where the flight left it
        while ts <= descent.touchdown_s + LANDED_BEACON_S:
            k = min(int(np.searchsorted(c["time_s"], ts)), len(c["time_s"]) - 1)
            for when, text in events:
                if math.isfinite(when) and when <= ts and text not in said:
                    said.add(text)
                    self._send(
                        max(when, self.t0), mav.MAVLink_statustext_message(mav.MAV_SEVERITY_NOTICE, text.encode()[:50])
                    )
            landed = ts >= descent.touchdown_s
            h = 0.0 if landed else float(c["altitude_agl_m"][k])
            lat, lon = to_lat_lon(float(c["north_m"][k]), float(c["east_m"][k]), self.lat, self.lon)
            ms = self._ms(ts)
            self._send(
                ts,
                mav.MAVLink_heartbeat_message(
                    mav.MAV_TYPE_ROCKET,
                    mav.MAV_AUTOPILOT_GENERIC,
                    mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (0 if landed else mav.MAV_MODE_FLAG_SAFETY_ARMED),
                    PHASES["landed" if landed else "descent"],
                    mav.MAV_STATE_STANDBY if landed else mav.MAV_STATE_ACTIVE,
                    3,
                ),
            )
            vz = 0.0 if landed else float(c["v_down_mps"][k])
            self._send(
                ts,
                mav.MAVLink_global_position_int_message(
                    ms,
                    _i32(float(lat) * 1e7),
                    _i32(float(lon) * 1e7),
                    _i32((self.elev + h) * 1000),
                    _i32(h * 1000),
                    _i16(float(c["v_north_mps"][k]) * 100),
                    _i16(float(c["v_east_mps"][k]) * 100),
                    _i16(vz * 100),
                    65535,
                ),
            )
            self._send(
                ts,
                mav.MAVLink_gps_raw_int_message(
                    int((ts - self.t0) * 1e6),
                    3,
                    _i32(float(lat) * 1e7),
                    _i32(float(lon) * 1e7),
                    _i32((self.elev + h) * 1000),
                    120,
                    200,
                    0,
                    65535,
                    12,
                ),
            )
            self._send(
                ts, mav.MAVLink_altitude_message(int((ts - self.t0) * 1e6), self.elev + h, self.elev + h, h, h, h, -1.0)
            )
            ts += 1.0
        self.next_slow = ts

    def finish(self, official, geometric_apogee_m: float, t_s: float) -> None:
        """After the flight: the official altimeter's reading (the apogee the judges score) and the
        geometric apogee as NAMED_VALUE_FLOAT `apo_offic` and `apo_geo`, and a STATUSTEXT saying it,
        FINAL_REPEATS times 1 s apart. The reading is known only once the altimeter's record is
        complete, so it comes last: on the 1 Hz grid after everything already sent (the descent and
        its landed beacon), never stamped back at the flight's end `t_s`, which a paced link would
        send in one burst and a ground station would see as time running backwards."""
        if self.t0 is None:
            return
        text = f"official {official.apogee_agl_m:.1f} m ({official.product}), geometric {geometric_apogee_m:.1f} m"
        first_s = max(float(t_s), self.t0, self.next_slow)
        for repeat in range(FINAL_REPEATS):
            ts = first_s + repeat
            ms = self._ms(ts)
            for name, value in (("apo_offic", official.apogee_agl_m), ("apo_geo", geometric_apogee_m)):
                self._send(ts, mav.MAVLink_named_value_float_message(ms, name.encode(), float(value)))
            self._send(ts, mav.MAVLink_statustext_message(mav.MAV_SEVERITY_NOTICE, text.encode()[:50]))

    def _samples(self, view) -> None:
        makers = (
            mav.MAVLink_scaled_pressure_message,
            mav.MAVLink_scaled_pressure2_message,
            mav.MAVLink_scaled_pressure3_message,
        )
        baro_index = 0
        for data in view.emitted.values():
            if len(data["time_s"]) == 0:
                if "pressure_pa" in data:
                    baro_index += 1
                continue
            if "accel_x_mps2" in data:
                self.last["accel"] = tuple(float(data[f"accel_{a}_mps2"][-1]) for a in "xyz")
            elif "gyro_x_rad_s" in data:
                self.last["gyro"] = tuple(float(data[f"gyro_{a}_rad_s"][-1]) for a in "xyz")
            elif "pressure_pa" in data:
                if baro_index < len(makers):
                    for ts, p, temp in zip(data["time_s"], data["pressure_pa"], data["temperature_k"]):
                        if math.isfinite(p):
                            self._send(
                                float(ts),
                                makers[baro_index](self._ms(ts), p / 100.0, 0.0, _i16((temp - 273.15) * 100), 0),
                            )
                if baro_index == 0:
                    self.last["baro"] = (float(data["pressure_pa"][-1]), float(data["temperature_k"][-1]))
                baro_index += 1
            elif "height_msl_m" in data:
                self.last["gps"] = tuple(
                    float(data[k][-1])
                    for k in ("latitude_deg", "longitude_deg", "height_msl_m", "v_north_mps", "v_east_mps")
                )
                self.gps_seen_s = float(data["time_s"][-1])

    def _events(self, view) -> None:
        est = view.estimator
        ev = view.window.events
        c = view.window.columns
        candidates = [
            ("launch", est.launch_time_s, mav.MAV_SEVERITY_NOTICE, "lift-off detected"),
            (
                "rail",
                ev.get("rail_exit_time_s"),
                mav.MAV_SEVERITY_INFO,
                f"rail exit at {ev.get('rail_exit_speed_mps', 0.0):.1f} m/s",
            ),
            ("burnout", est.burnout_time_s, mav.MAV_SEVERITY_INFO, "burnout detected"),
            (
                "brakes",
                view.t_s if view.control_state == "control" else None,
                mav.MAV_SEVERITY_INFO,
                "airbrakes enabled",
            ),
            (
                "apogee",
                ev.get("apogee_time_s"),
                mav.MAV_SEVERITY_NOTICE,
                f"apogee {float(max(c['altitude_agl_m'])):.1f} m AGL",
            ),
        ]
        for key, ts, severity, text in candidates:
            if ts is not None and key not in self.said:
                self.said.add(key)
                self._send(max(float(ts), self.t0), mav.MAVLink_statustext_message(severity, text.encode()[:50]))
