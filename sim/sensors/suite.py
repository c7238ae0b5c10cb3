"""A sensor suite is configuration: a TOML file with one table per sensor, keyed by the sensor id.

    [suite]
    name = "tell2018"

    [sensors.accel]                      # id: also the CSV name, DIR/sensors/accel.csv
    kind = "accelerometer"               # accelerometer | gyroscope | barometer | gps
    part = "ADXL357"
    rate_hz = 1000.0
    position_m = [1.20, 0.0, 0.0]        # structural frame: x aft of the nose tip, y right, z up
    noise_density_per_rthz = 7.355e-4    # white noise: density * sqrt(bandwidth_hz) ...
    bandwidth_hz = 250.0
    # noise_std = 0.01                   # ... or a standard deviation directly
    bias = 0.0                           # fixed offset, bias_std random per flight, bias_walk drift
    bias_std = 0.1
    bias_walk_per_rts = 1e-4
    range = 392.3                        # saturation at +-range (barometer: range = [min, max])
    resolution = 7.66e-4                 # quantisation step
    coloured = { model = "hedy_2025", scale = 1.0, phases = ["boost", "coast"] }
    faults = [{ kind = "dropout", start_s = 12.0 }]

Any sensor takes `enabled = false` to leave it out (the optional magnetometer ships so).
Magnetometers take field_ned_t = [north, east, down], the site's Earth field in tesla.
Barometers may add static_port = { mach = [...], cp = [...] }: a pressure error cp(M) * qbar.
Barometers add temperature_noise_std_k and temperature_resolution_k; GPS takes horizontal_std_m,
velocity_std_mps, height_error_std_m, height_error_tau_s, max_acceleration_g, reacquire_s,
latency_s. Units are those of the sensor's channels (SI: m/s^2, rad/s, Pa, K, m).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

from sim.config_reader import Section, read_toml
from sim.errors import TellsimError
from sim.sensors.faults import FAULT_KINDS, Fault
from sim.sensors.models import KINDS, Channel, Sensor, SensorSpec
from sim.sensors.noise import ARModel

SUITES_DIR = Path(__file__).resolve().parent / "suites"
NOISE_MODELS_DIR = Path(__file__).resolve().parent / "noise_models"
DEFAULT_SUITE = SUITES_DIR / "tell2018.toml"
CHANNELS = {
    "accelerometer": ("accel_x_mps2", "accel_y_mps2", "accel_z_mps2"),
    "gyroscope": ("gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s"),
    "barometer": ("pressure_pa",),
    "magnetometer": ("mag_x_t", "mag_y_t", "mag_z_t"),
}


@dataclass(frozen=True)
class SensorSuite:
    name: str
    source: Path
    sensors: tuple[Sensor, ...]


def load_noise_models(name: str) -> dict:
    path = NOISE_MODELS_DIR / f"{name}.toml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in NOISE_MODELS_DIR.glob("*.toml")))
        raise TellsimError(f"noise model {name!r} not found (known: {known})")
    with path.open("rb") as handle:
        return tomllib.load(handle)


def _coloured(sec: Section, channel: str) -> tuple[dict[str, ARModel], str, float]:
    """Per-phase AR models of one channel, the noise model's name and the amplitude scale."""
    if not sec.has("coloured"):
        return {}, "", 1.0
    sub = sec.section("coloured")
    name = sub.string("model")
    models = load_noise_models(name)
    scale = sub.number("scale", positive=True, default=1.0)
    phases = sub.raw("phases") if sub.has("phases") else ["pad", "boost", "coast"]
    if not isinstance(phases, list) or any(phase not in ("pad", "boost", "coast") for phase in phases):
        raise sub.error("phases", f"must be a list of flight phases out of pad, boost and coast, got {phases!r}")
    sub.finish()
    out = {}
    for phase in phases:
        entry = models.get(channel, {}).get(phase)
        if entry is not None:
            base = ARModel(tuple(entry["a"]), entry["innovation_variance"], entry["sample_rate_hz"])
            out[phase] = ARModel(base.a, base.innovation_variance * scale**2, base.sample_rate_hz)
    return out, name, scale


def _white_std(sec: Section) -> float:
    if sec.has("noise_std"):
        return sec.number("noise_std", minimum=0.0)
    if sec.has("noise_density_per_rthz"):
        return sec.number("noise_density_per_rthz", minimum=0.0) * math.sqrt(sec.number("bandwidth_hz", positive=True))
    raise sec.error("noise_std", "is missing (give noise_std, or noise_density_per_rthz with bandwidth_hz)")


def _faults(sec: Section) -> tuple[Fault, ...]:
    if not sec.has("faults"):
        return ()
    raw = sec.raw("faults")
    if not isinstance(raw, list):
        raise sec.error("faults", "must be a list of tables")
    out = []
    for i, item in enumerate(raw):
        f = sec.item_section("faults", i, item)
        window = tuple(f.number_list("start_window_s", min_length=2)[:2]) if f.has("start_window_s") else None
        if window is None and not f.has("start_s"):
            raise f.error("start_s", "is missing (give start_s, or start_window_s for a random start)")
        start = f.number("start_s") if f.has("start_s") else window[0]
        out.append(
            Fault(
                kind=f.string("kind", choices=FAULT_KINDS),
                start_s=start,
                end_s=start + f.number("duration_s", positive=True)
                if f.has("duration_s")
                else (f.number("end_s") if f.has("end_s") else math.inf),
                value=f.number("value", default=0.0),
                probability=f.number("probability", minimum=0.0, maximum=1.0) if f.has("probability") else 0.0,
                chance=f.number("chance", minimum=0.0, maximum=1.0, default=1.0),
                start_window_s=window,
            )
        )
        f.finish()
    return tuple(out)


def _sensor(sec: Section, sensor_id: str, truth_rate_hz: float) -> Sensor:
    kind = sec.string("kind", choices=tuple(KINDS))
    rate = sec.number("rate_hz", positive=True)
    if rate > truth_rate_hz:
        raise sec.error("rate_hz", f"({rate} Hz) is above the truth rate of {truth_rate_hz:g} Hz")
    position = tuple(sec.number_list("position_m", min_length=3)) if sec.has("position_m") else (0.0, 0.0, 0.0)
    part = sec.string("part", default="")
    options: dict = {}
    latency = 0.0
    if kind == "gps":
        horizontal = sec.number("horizontal_std_m", minimum=0.0)
        velocity = sec.number("velocity_std_mps", minimum=0.0)
        options = {
            "height_error_std_m": sec.number("height_error_std_m", minimum=0.0),
            "height_error_tau_s": sec.number("height_error_tau_s", positive=True),
            "max_acceleration_g": sec.number("max_acceleration_g", positive=True),
            "reacquire_s": sec.number("reacquire_s", minimum=0.0),
            "horizontal_std_m": horizontal,
        }
        latency = sec.number("latency_s", minimum=0.0, default=0.0)
        channels = (
            Channel("latitude_deg"),  # horizontal noise is added in metres by Gps.sample
            Channel("longitude_deg"),
            Channel("height_msl_m", white_std=sec.number("height_white_std_m", minimum=0.0, default=0.0)),
            Channel("v_north_mps", white_std=velocity),
            Channel("v_east_mps", white_std=velocity),
            Channel("v_down_mps", white_std=velocity),
        )
    else:
        if kind == "magnetometer":
            field = sec.number_list("field_ned_t", min_length=3)
            if len(field) != 3:
                raise sec.error("field_ned_t", f"needs 3 numbers (north, east, down) in tesla, got {len(field)}")
            options = {"field_ned_t": tuple(field)}
        white = _white_std(sec)
        bias = sec.number("bias", default=0.0)
        bias_std = sec.number("bias_std", minimum=0.0, default=0.0)
        walk = sec.number("bias_walk_per_rts", minimum=0.0, default=0.0)
        resolution = sec.number("resolution", minimum=0.0, default=0.0)
        if kind == "barometer":
            lo, hi = sec.number_list("range", min_length=2)[:2]
            if not 0.0 <= lo < hi:
                raise sec.error(
                    "range", f"must be [lowest, highest] pressure with 0 <= lowest < highest, got [{lo:g}, {hi:g}]"
                )
        else:
            hi = sec.number("range", positive=True)
            lo = -hi
        channels = []
        for name in CHANNELS[kind]:
            coloured, source, scale = _coloured(sec, name)
            channels.append(
                Channel(
                    name,
                    white_std=white,
                    bias=bias,
                    bias_std=bias_std,
                    bias_walk_per_rts=walk,
                    range_min=lo,
                    range_max=hi,
                    resolution=resolution,
                    coloured=coloured,
                    coloured_source=source,
                    coloured_scale=scale,
                )
            )
        channels = tuple(channels)
        if kind == "barometer" and sec.has("static_port"):
            port = sec.section("static_port")
            mach = port.number_list("mach", min_length=2)
            cp = port.number_list("cp", min_length=2)
            port.finish()
            if len(mach) != len(cp) or any(b <= a for a, b in zip(mach, mach[1:])):
                raise sec.error("static_port", "needs increasing mach and as many cp values")
            options = {"static_port": {"mach": tuple(mach), "cp": tuple(cp)}}
        if kind == "barometer":
            channels += (
                Channel(
                    "temperature_k",
                    white_std=sec.number("temperature_noise_std_k", minimum=0.0),
                    resolution=sec.number("temperature_resolution_k", minimum=0.0, default=0.0),
                    range_min=200.0,
                    range_max=360.0,
                ),
            )
    spec = SensorSpec(sensor_id, kind, part, rate, channels, position, _faults(sec), latency, options)
    sec.finish()
    return KINDS[kind](spec)


def with_faults(suite: SensorSuite, extra: list[tuple[str, Fault]]) -> SensorSuite:
    """The suite with more faults (e.g. from the command line), by sensor id."""
    ids = {s.spec.id for s in suite.sensors}
    for sensor_id, _ in extra:
        if sensor_id not in ids:
            raise TellsimError(
                f"fault for unknown sensor {sensor_id!r}: suite {suite.name} has {', '.join(sorted(ids))}"
            )
    sensors = []
    for sensor in suite.sensors:
        added = tuple(f for sid, f in extra if sid == sensor.spec.id)
        sensors.append(type(sensor)(replace(sensor.spec, faults=sensor.spec.faults + added)) if added else sensor)
    return SensorSuite(suite.name, suite.source, tuple(sensors))


def load_suite(path: Path, truth_rate_hz: float = 1000.0) -> SensorSuite:
    path = Path(path)
    doc = Section(read_toml(path), "", path)
    head = doc.section("suite")
    name = head.string("name")
    head.string("description", default="")
    head.finish()
    table = doc.section("sensors")
    ids = table.keys()
    if not ids:
        raise TellsimError(f"{path}: [sensors] has no sensor")
    sensors = []
    for sensor_id in ids:
        if not sensor_id.replace("_", "").isalnum():
            raise TellsimError(f"{path}: sensor id {sensor_id!r} must be letters, digits and _")
        sec = table.section(sensor_id)
        enabled = sec.boolean("enabled", default=True)
        sensor = _sensor(sec, sensor_id, truth_rate_hz)  # a disabled sensor is still checked
        if enabled:
            sensors.append(sensor)
    if not sensors:
        raise TellsimError(f"{path}: every sensor is disabled")
    table.finish()
    doc.finish()
    return SensorSuite(name, path, tuple(sensors))
