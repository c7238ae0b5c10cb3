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
from scipy.spatial.transform import Rotation

from sim.errors import TellsimError
from sim.sensors.faults import Fault, apply_faults
from sim.sensors.noise import ARModel
from sim.truth import TruthRecord

G0 = 9.80665
R_AIR = 287.05287  # J/(kg K), dry air
M_PER_DEG_LAT = 111320.0  # metres per degree of latitude (spherical approximation, GPS noise only)


@dataclass(frozen=True)
class Channel:
    """One measured quantity: truth column or computed ideal, noise, range, resolution."""

    name: str                      # output column name with unit, e.g. accel_x_mps2
    white_std: float = 0.0
    bias: float = 0.0
    bias_std: float = 0.0          # random per-flight offset, drawn from the sensor's rng
    bias_walk_per_rts: float = 0.0  # random-walk drift density (unit per sqrt(s))
    range_min: float = -math.inf
    range_max: float = math.inf
    resolution: float = 0.0
    coloured: dict[str, ARModel] = field(default_factory=dict)  # phase -> AR model (already scaled)
    coloured_source: str = ""      # noise model name the AR models came from (noise_models/<name>.toml)
    coloured_scale: float = 1.0    # amplitude scale applied to them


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


def flight_phase(time_s: np.ndarray, events: dict) -> np.ndarray:
    """'pad' before ignition, 'boost' until burnout, then 'coast'."""
    phase = np.full(len(time_s), "coast", dtype=object)
    phase[time_s < events.get("burnout_time_s", np.inf)] = "boost"
    phase[time_s < 0.0] = "pad"
    return phase


def sample_times(record: TruthRecord, rate_hz: float) -> np.ndarray:
    t = record.columns["time_s"]
    n = int(math.floor((t[-1] - t[0]) * rate_hz + 1e-9)) + 1
    return t[0] + np.arange(n) / rate_hz


def _interp(record: TruthRecord, column: str, times: np.ndarray) -> np.ndarray:
    return np.interp(times, record.columns["time_s"], record.columns[column])


def _body_lever_arm(spec: SensorSpec, cg_x_m: np.ndarray) -> np.ndarray:
    """Mounting point relative to the CG in body axes (x forward, y right, z down), per sample."""
    x, y, z = spec.position_m
    r = np.empty((len(cg_x_m), 3))
    r[:, 0] = cg_x_m - x
    r[:, 1] = y
    r[:, 2] = -z
    return r


class Sensor:
    """Base class: the shared noise/fault chain. Subclasses give `ideal(record, times)`."""

    def __init__(self, spec: SensorSpec):
        if spec.rate_hz <= 0:
            raise TellsimError(f"sensor {spec.id}: rate must be positive")
        self.spec = spec

    def ideal(self, record: TruthRecord, times: np.ndarray) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def valid(self, record: TruthRecord, times: np.ndarray) -> np.ndarray:
        """Which samples the sensor produces at all (GPS fix); all by default."""
        return np.ones(len(times), dtype=bool)

    def faults_for_flight(self, rng: np.random.Generator) -> list[Fault]:
        """This flight's faults: scheduled ones, and random ones that came up. Must get the sensor's
        fresh Generator (sample() calls it first), so the faults depend on the seed alone."""
        fault_rng = np.random.default_rng(rng.integers(2**63))
        realised = (fault.realise(fault_rng) for fault in self.spec.faults)
        return [f for f in realised if f is not None]

    def sample(self, record: TruthRecord, rng: np.random.Generator) -> dict[str, np.ndarray]:
        spec = self.spec
        faults = self.faults_for_flight(rng)
        if spec.rate_hz > 1.0 / record.dt_s + 1e-9:
            raise TellsimError(f"sensor {spec.id}: rate {spec.rate_hz} Hz is above the truth rate {1 / record.dt_s:g} Hz")
        times = sample_times(record, spec.rate_hz)
        truth_times = np.clip(times - spec.latency_s, record.columns["time_s"][0], None)
        values = self.ideal(record, truth_times)
        phase = flight_phase(truth_times, record.events)
        dt = 1.0 / spec.rate_hz
        out: dict[str, np.ndarray] = {"time_s": times}
        for ch in spec.channels:
            y = values[ch.name].astype(float).copy()
            y += ch.bias + (rng.normal(0.0, ch.bias_std) if ch.bias_std > 0 else 0.0)
            if ch.bias_walk_per_rts > 0:
                y += np.cumsum(rng.normal(0.0, ch.bias_walk_per_rts * math.sqrt(dt), len(y)))
            if ch.white_std > 0:
                y += rng.normal(0.0, ch.white_std, len(y))
            for name, model in ch.coloured.items():
                mask = phase == name
                if mask.any():
                    y[mask] += _coloured(model, times[mask], rng)
            y = np.clip(y, ch.range_min, ch.range_max)
            if ch.resolution > 0:
                y = np.round(y / ch.resolution) * ch.resolution
            out[ch.name] = y
        keep = self.valid(record, truth_times)
        out = apply_faults(out, faults, {ch.name: (ch.range_min, ch.range_max) for ch in spec.channels}, rng)
        keep = keep[np.isin(times, out["time_s"])]
        return {k: v[keep] for k, v in out.items()}


def _coloured(model: ARModel, times: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """AR noise generated at the model's own rate over the span, interpolated to the sample times."""
    span = times[-1] - times[0]
    n = int(math.ceil(span * model.sample_rate_hz)) + 2
    noise = model.generate(n, rng)
    grid = times[0] + np.arange(n) / model.sample_rate_hz
    return np.interp(times, grid, noise)


class Accelerometer(Sensor):
    def ideal(self, record, times):
        c = record.columns
        f = np.column_stack([_interp(record, f"specific_force_{a}_mps2", times) for a in "xyz"])
        w = np.column_stack([_interp(record, f"{a}_rad_s", times) for a in "pqr"])
        alpha = np.column_stack([np.interp(times, c["time_s"], np.gradient(c[f"{a}_rad_s"], c["time_s"])) for a in "pqr"])
        r = _body_lever_arm(self.spec, _interp(record, "cg_x_m", times))
        f = f + np.cross(alpha, r) + np.cross(w, np.cross(w, r))
        return {"accel_x_mps2": f[:, 0], "accel_y_mps2": f[:, 1], "accel_z_mps2": f[:, 2]}


class Gyroscope(Sensor):
    def ideal(self, record, times):
        return {f"gyro_{a}_rad_s": _interp(record, f"{b}_rad_s", times) for a, b in zip("xyz", "pqr")}


class Barometer(Sensor):
    def ideal(self, record, times):
        p = _interp(record, "pressure_pa", times)
        t = _interp(record, "temperature_k", times)
        # height of the sensor above the CG: body-x "up" component times the offset along the axis
        up = np.cos(np.radians(_interp(record, "pitch_from_vertical_deg", times)))
        dh = (_interp(record, "cg_x_m", times) - self.spec.position_m[0]) * up
        p = p * np.exp(-G0 * dh / (R_AIR * t))
        port = self.spec.options.get("static_port")
        if port is not None:
            # static-port error: the local flow over the ports, cp(Mach) times the dynamic pressure
            mach = _interp(record, "mach", times)
            p = p + np.interp(mach, port["mach"], port["cp"]) * _interp(record, "dynamic_pressure_pa", times)
        return {"pressure_pa": p, "temperature_k": t}


class Magnetometer(Sensor):
    """Earth's field, fixed in NED at the site (`field_ned_t`), seen in body axes: b = R(q)^T m_ned."""

    def ideal(self, record, times):
        q = np.column_stack([_interp(record, f"q_{a}", times) for a in "xyzw"])  # scipy: scalar last
        field_ned = np.asarray(self.spec.options["field_ned_t"], dtype=float)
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

    def valid(self, record, times):
        limit = self.spec.options.get("max_acceleration_g", 4.0) * G0
        reacquire = self.spec.options.get("reacquire_s", 1.0)
        c = record.columns
        accel = np.sqrt(sum(c[f"specific_force_{a}_mps2"] ** 2 for a in "xyz"))
        over = c["time_s"][accel > limit]
        if len(over) == 0:
            return np.ones(len(times), dtype=bool)
        lost_from, lost_until = over[0], over[-1] + reacquire
        return ~((times >= lost_from) & (times < lost_until))

    def sample(self, record, rng):
        out = super().sample(record, rng)
        # slow, correlated height error: first-order Gauss-Markov with time constant tau
        tau = self.spec.options.get("height_error_tau_s", 60.0)
        sigma = self.spec.options.get("height_error_std_m", 3.0)
        n = len(out["time_s"])
        if n and sigma > 0:
            dt = 1.0 / self.spec.rate_hz
            phi = math.exp(-dt / tau)
            w = rng.normal(0.0, sigma * math.sqrt(1 - phi * phi), n)
            e = np.empty(n)
            e[0] = rng.normal(0.0, sigma)
            for k in range(1, n):
                e[k] = phi * e[k - 1] + w[k]
            out["height_msl_m"] = out["height_msl_m"] + e
        horizontal = self.spec.options.get("horizontal_std_m", 0.0)
        if n and horizontal > 0:
            lat = np.radians(out["latitude_deg"])
            out["latitude_deg"] = out["latitude_deg"] + rng.normal(0.0, horizontal, n) / M_PER_DEG_LAT
            out["longitude_deg"] = out["longitude_deg"] + rng.normal(0.0, horizontal, n) / (M_PER_DEG_LAT * np.cos(lat))
        return out


KINDS = {"accelerometer": Accelerometer, "gyroscope": Gyroscope, "barometer": Barometer, "gps": Gps,
         "magnetometer": Magnetometer}
