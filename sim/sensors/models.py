"""Sensor models: truth record + seeded Generator -> samples at the sensor's own rate and times.

Every sensor runs the same chain on the truth interpolated at its sample times
t_k = t_first + k / rate (no zero-order hold onto 1 kHz):

    ideal (kind-specific)  -> + bias (fixed + random per flight) + bias random walk
                           -> + white noise (density * sqrt(bandwidth), or std)
                           -> + coloured noise (per-phase AR model, sim.sensors.noise)
                           -> saturation at +-range -> quantisation -> faults

Kinds (one small class each, `ideal()` is all a new kind writes):
- accelerometer: specific force at the mounting point, f = f_cg + alpha x r + w x (w x r)
- gyroscope: body rates
- barometer: static pressure at the mounting height (hydrostatic offset from the CG) and temperature,
  plus an optional static-port error cp(Mach) * dynamic pressure (transonic excursions)
- magnetometer: the site's Earth field (NED) rotated into body axes by the attitude quaternion
- gps: position and height with a slow Gauss-Markov height error; no fix above the receiver's
  acceleration limit (u-blox airborne <4g) and for `reacquire_s` after it
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from estimator.constants import G0_MPS2, R_AIR_ISO_J_PER_KG_K
from sim.errors import TellsimError
from sim.precompiled import kernels_of
from sim.sensors.faults import Fault
from sim.sensors.noise import ARModel
from sim.truth import TruthRecord

kernels = kernels_of("sim.sensors.kernels")  # compiled (sim.precompiled)

G0 = G0_MPS2
R_AIR = R_AIR_ISO_J_PER_KG_K  # the world's air (ISO 2533's R), not the flight computer's
M_PER_DEG_LAT = 111320.0  # metres per degree of latitude (spherical approximation, GPS noise only)
# each kind's channels in the order the flight computer takes them (estimator.samples)
CHANNEL_ORDER = {
    "accelerometer": ("accel_x_mps2", "accel_y_mps2", "accel_z_mps2"),
    "gyroscope": ("gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s"),
    "barometer": ("pressure_pa", "temperature_k"),
    "gps": ("latitude_deg", "longitude_deg", "height_msl_m", "v_north_mps", "v_east_mps", "v_down_mps"),
    "magnetometer": ("mag_x_t", "mag_y_t", "mag_z_t"),
}


@dataclass(frozen=True)
class Channel:
    """One measured quantity: truth column or computed ideal, noise, range, resolution."""

    name: str  # output column name with unit, e.g. accel_x_mps2
    white_std: float = 0.0
    bias: float = 0.0
    bias_std: float = 0.0  # random per-flight offset, drawn from the sensor's rng
    bias_walk_per_rts: float = 0.0  # random-walk drift density (unit per sqrt(s))
    range_min: float = -math.inf
    range_max: float = math.inf
    resolution: float = 0.0
    coloured: dict[str, ARModel] = field(default_factory=dict)  # phase -> AR model (already scaled)
    coloured_source: str = ""  # noise model name the AR models came from (noise_models/<name>.toml)
    coloured_scale: float = 1.0  # amplitude scale applied to them


@dataclass(frozen=True)
class SensorSpec:
    id: str
    kind: str
    part: str
    rate_hz: float
    channels: tuple[Channel, ...]
    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # structural: x aft of nose, y right, z up
    faults: tuple[Fault, ...] = ()
    latency_s: float = 0.0
    options: dict = field(default_factory=dict)


def _interp(record: TruthRecord, column: str, times: np.ndarray) -> np.ndarray:
    return np.interp(times, record.columns["time_s"], record.columns[column])


class Sensor:
    """Base class: the shared noise/fault chain. Subclasses give `ideal(record, times)`."""

    def __init__(self, spec: SensorSpec):
        if spec.rate_hz <= 0:
            raise TellsimError(f"sensor {spec.id}: rate must be positive")
        self.spec = spec

    def ideal(self, record: TruthRecord, times: np.ndarray) -> dict[str, np.ndarray]:
        """Error-free readings at `times`, channel name -> values. A kind gives this or `ideal_rows`."""
        rows = self.ideal_rows(record, times)
        return {ch.name: rows[i] for i, ch in enumerate(self.spec.channels)}

    def ideal_rows(
        self, record: TruthRecord, times: np.ndarray, extra: dict | None = None, window: slice | None = None
    ) -> np.ndarray:
        """The ideal readings as channels x samples (channel order of the spec), with the kind's
        planned extra error (`plan_extra`) of samples `window` added when given."""
        if type(self).ideal is Sensor.ideal:
            raise NotImplementedError(f"{type(self).__name__} gives neither ideal() nor ideal_rows()")
        values = self.ideal(record, times)
        if extra is not None:
            values = self.add_extra(values, extra, window)
        return np.array([values[ch.name] for ch in self.spec.channels], dtype=float)

    def faults_for_flight(self, rng: np.random.Generator) -> list[Fault]:
        """This flight's faults: scheduled ones, and random ones that came up. Must get the sensor's
        fresh Generator (sample() calls it first), so the faults depend on the seed alone."""
        fault_rng = np.random.default_rng(rng.integers(2**63))
        realised = (fault.realise(fault_rng) for fault in self.spec.faults)
        return [f for f in realised if f is not None]

    def sample(self, record: TruthRecord, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """All samples over a whole truth record: the one-window case of SensorStream."""
        from sim.sensors.stream import SensorStream

        if self.spec.rate_hz > 1.0 / record.dt_s + 1e-9:
            raise TellsimError(
                f"sensor {self.spec.id}: rate {self.spec.rate_hz} Hz is above the truth rate {1 / record.dt_s:g} Hz"
            )
        t = record.columns["time_s"]
        stream = SensorStream(self, rng, float(t[0]), float(t[-1]))
        return stream.emit(record, float(t[-1]))

    # hooks for kinds with more than the shared chain (GPS); the defaults do nothing
    def plan_extra(self, times: np.ndarray, rng: np.random.Generator) -> dict:
        return {}

    def add_extra(self, values: dict, extra: dict, window: slice) -> dict:
        return values

    def observe_rows(self, stream, record: TruthRecord) -> None:
        pass

    def valid_now(self, stream, truth_times: np.ndarray) -> np.ndarray | None:
        """Mask of the samples the sensor can give now; None: all of them."""
        return None


class Accelerometer(Sensor):
    """f = f_cg + alpha x r + w x (w x r) at the mounting point r from the CG (body axes), alpha
    from the rates by a backward difference: causal, so a window of the flight gives the same
    values as the whole record (arithmetic in sim.sensors.kernels.accelerometer)."""

    def ideal_rows(self, record, times, extra=None, window=None):
        c = record.columns
        x, y, z = self.spec.position_m
        return kernels.accelerometer(
            times,
            c["time_s"],
            (c["specific_force_x_mps2"], c["specific_force_y_mps2"], c["specific_force_z_mps2"]),
            (c["p_rad_s"], c["q_rad_s"], c["r_rad_s"]),
            c["cg_x_m"],
            (float(x), float(y), float(z)),
        )


class Gyroscope(Sensor):
    def ideal_rows(self, record, times, extra=None, window=None):
        c = record.columns
        return kernels.gyroscope(times, c["time_s"], c["p_rad_s"], c["q_rad_s"], c["r_rad_s"])


class Barometer(Sensor):
    """Static pressure at the sensor's height: p_cg exp(-g0 dh / (R T)), dh the mounting point's
    height above the CG (its body-x offset times the cosine of the pitch from vertical), plus the
    static-port error cp(Mach) q when configured (arithmetic in sim.sensors.kernels.barometer)."""

    _NO_PORT = np.empty(0)

    def ideal_rows(self, record, times, extra=None, window=None):
        c = record.columns
        port = self.spec.options.get("static_port")
        if port is not None:
            port_mach, port_cp = np.asarray(port["mach"], dtype=float), np.asarray(port["cp"], dtype=float)
            mach, qbar = c["mach"], c["dynamic_pressure_pa"]
        else:
            port_mach = port_cp = mach = qbar = self._NO_PORT
        return kernels.barometer(
            times,
            c["time_s"],
            (c["pressure_pa"], c["temperature_k"], mach, qbar),
            (c["pitch_from_vertical_deg"], c["cg_x_m"]),
            float(self.spec.position_m[0]),
            (G0, R_AIR),
            (port_mach, port_cp),
        )


class Magnetometer(Sensor):
    """Earth's field, fixed in NED at the site (`field_ned_t`), seen in body axes: b = R(q)^T m_ned."""

    def ideal(self, record, times):
        q = np.column_stack([_interp(record, f"q_{a}", times) for a in "xyzw"])  # scipy: scalar last
        field_ned = np.asarray(self.spec.options["field_ned_t"], dtype=float)
        from scipy.spatial.transform import Rotation  # here: scipy.spatial costs 0.4 s to import

        b = Rotation.from_quat(q).inv().apply(field_ned)
        return {"mag_x_t": b[:, 0], "mag_y_t": b[:, 1], "mag_z_t": b[:, 2]}


class Gps(Sensor):
    def ideal(self, record, times):
        out = {
            "latitude_deg": _interp(record, "latitude_deg", times),
            "longitude_deg": _interp(record, "longitude_deg", times),
            "height_msl_m": _interp(record, "altitude_msl_m", times),
        }
        for axis in ("north", "east", "down"):
            out[f"v_{axis}_mps"] = _interp(record, f"v_{axis}_mps", times)
        return out

    def observe_rows(self, stream, record):
        """Remember when the acceleration was over the receiver's limit (from rows not seen yet)."""
        c = record.columns
        t = c["time_s"]
        limit = self.spec.options.get("max_acceleration_g", 4.0) * G0
        stream.over_limit_times.extend(
            kernels.over_limit_times(
                t,
                c["specific_force_x_mps2"],
                c["specific_force_y_mps2"],
                c["specific_force_z_mps2"],
                stream._rows_seen_until,
                limit,
            ).tolist()
        )
        if len(t):
            stream._rows_seen_until = max(stream._rows_seen_until, float(t[-1]))

    def valid_now(self, stream, truth_times):
        """No fix while an over-limit acceleration is less than reacquire_s old."""
        reacquire = self.spec.options.get("reacquire_s", 1.0)
        over = np.asarray(stream.over_limit_times)
        if len(over) == 0:
            return None
        last = np.searchsorted(over, truth_times, side="right") - 1
        recent = (last >= 0) & (truth_times - over[np.maximum(last, 0)] < reacquire)
        return ~recent

    def plan_extra(self, times, rng):
        """Slow, correlated height error (first-order Gauss-Markov, time constant tau) and the
        horizontal noise in metres, for every possible sample."""
        n = len(times)
        tau = self.spec.options.get("height_error_tau_s", 60.0)
        sigma = self.spec.options.get("height_error_std_m", 3.0)
        start_rng, walk_rng, north_rng, east_rng = (np.random.default_rng(rng.integers(2**63)) for _ in range(4))
        e = np.zeros(n)
        if n and sigma > 0:
            phi = math.exp(-1.0 / (self.spec.rate_hz * tau))
            w = walk_rng.normal(0.0, sigma * math.sqrt(1 - phi * phi), n)
            e[0] = start_rng.normal(0.0, sigma)
            for k in range(1, n):
                e[k] = phi * e[k - 1] + w[k]
        horizontal = self.spec.options.get("horizontal_std_m", 0.0)
        north = north_rng.normal(0.0, horizontal, n) if horizontal > 0 else np.zeros(n)
        east = east_rng.normal(0.0, horizontal, n) if horizontal > 0 else np.zeros(n)
        return {"height_m": e, "north_m": north, "east_m": east}

    def add_extra(self, values, extra, window):
        out = dict(values)
        out["height_msl_m"] = values["height_msl_m"] + extra["height_m"][window]
        lat = np.radians(values["latitude_deg"])
        out["latitude_deg"] = values["latitude_deg"] + extra["north_m"][window] / M_PER_DEG_LAT
        out["longitude_deg"] = values["longitude_deg"] + extra["east_m"][window] / (M_PER_DEG_LAT * np.cos(lat))
        return out


KINDS = {
    "accelerometer": Accelerometer,
    "gyroscope": Gyroscope,
    "barometer": Barometer,
    "gps": Gps,
    "magnetometer": Magnetometer,
}
