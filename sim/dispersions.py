"""Dispersed launch conditions for campaigns: one flight's parameters from (campaign seed, index).

`draw_flight(config, campaign_seed, index)` uses SeedSequence([campaign_seed, index]) alone, so
any flight can be re-flown by its index, whatever ran before it. The configuration is a TOML
(sim/configs/dispersions.toml documents the defaults and where they come from).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from sim.config_reader import Section, read_toml
from sim.errors import TellsimError

DRY_ADIABATIC_K_PER_M = 0.0098  # g0 / cp: a column cannot stay steeper than this for long
DEFAULT_DISPERSIONS = Path(__file__).resolve().parent / "configs" / "dispersions.toml"


@dataclass(frozen=True)
class DispersionConfig:
    wind_speed_mean_mps: float = 4.0
    wind_speed_std_mps: float = 2.0
    wind_speed_max_mps: float = 8.9
    wind_from_deg: tuple[float, float] = (0.0, 360.0)
    wind_exponent: tuple[float, float] = (0.10, 0.20)
    turbulence: tuple[int, ...] = (0, 1, 2)
    impulse_std: float = 0.02
    burn_time_std: float = 0.02
    mass_std: float = 0.01
    cg_std_m: float = 0.01
    drag_std: float = 0.04
    rail_elevation_deg: float = 84.0
    rail_elevation_std_deg: float = 0.5
    rail_azimuth_deg: float = 0.0
    rail_azimuth_std_deg: float = 3.0
    launch_hour: tuple[float, float] = (8.0, 17.0)  # local time of launch, uniform
    morning_hour: float = 8.0
    morning_temperature_k: float = 295.0
    morning_lapse_rate_k_per_m: float = 0.0065
    afternoon_hour: float = 16.0
    afternoon_temperature_k: float = 304.0
    afternoon_lapse_rate_k_per_m: float = 0.0098
    temperature_std_k: float = 2.0
    lapse_rate_std_k_per_m: float = 0.0005
    ground_pressure_anomaly_pa: float = 540.0  # pad pressure minus ISA's at the pad's elevation
    ground_pressure_std_pa: float = 150.0

    def profile_at(self, hour: float) -> tuple[float, float]:
        """(ground temperature, lapse rate) at a launch hour: linear between the morning and the
        afternoon profile, held before and after them."""
        span = self.afternoon_hour - self.morning_hour
        f = min(max((hour - self.morning_hour) / span, 0.0), 1.0) if span > 0 else 1.0
        return (
            self.morning_temperature_k + f * (self.afternoon_temperature_k - self.morning_temperature_k),
            self.morning_lapse_rate_k_per_m + f * (self.afternoon_lapse_rate_k_per_m - self.morning_lapse_rate_k_per_m),
        )

    def mean_day(self) -> tuple[float, float, float]:
        """(ground temperature, pad pressure anomaly, lapse rate) of the campaign's mean day: the
        profile at the mean launch hour and the mean anomaly (the default day of `tellsim fly`)."""
        temperature, lapse = self.profile_at(0.5 * (self.launch_hour[0] + self.launch_hour[1]))
        return temperature, self.ground_pressure_anomaly_pa, lapse

    servo_rate_std: float = 0.05  # the servo's no-load rate / nominal, 1 sigma
    servo_torque_std: float = 0.10  # its stall torque / nominal, 1 sigma
    servo_backlash: tuple[float, float] = (0.002, 0.006)  # uniform
    failure_probability: float = 0.0
    failure_window_s: tuple[float, float] = (0.0, 20.0)


@dataclass(frozen=True)
class FlightParameters:
    index: int
    wind_speed_mps: float
    wind_from_deg: float
    wind_exponent: float
    turbulence: int
    impulse_scale: float
    burn_time_scale: float
    mass_scale: float
    cg_shift_m: float
    drag_scale: float
    rail_elevation_deg: float
    rail_azimuth_deg: float
    launch_hour: float
    ground_temperature_k: float
    ground_pressure_anomaly_pa: float  # the pad's pressure minus ISA's at its elevation
    lapse_rate_k_per_m: float
    sensor_seed: int
    failures: str  # "sensor@time;sensor@time" (empty: none)
    servo_rate_scale: float = 1.0
    servo_torque_scale: float = 1.0
    servo_backlash: float = 0.004

    def row(self) -> dict:
        return asdict(self)


_MAXIMA = {"morning_lapse_rate_k_per_m": DRY_ADIABATIC_K_PER_M, "afternoon_lapse_rate_k_per_m": DRY_ADIABATIC_K_PER_M}
_SUBTABLES = {
    "atmosphere": {
        "morning": {
            "hour": "morning_hour",
            "ground_temperature_k": "morning_temperature_k",
            "lapse_rate_k_per_m": "morning_lapse_rate_k_per_m",
        },
        "afternoon": {
            "hour": "afternoon_hour",
            "ground_temperature_k": "afternoon_temperature_k",
            "lapse_rate_k_per_m": "afternoon_lapse_rate_k_per_m",
        },
    }
}


def _read_keys(sec: Section, keys: dict[str, str], d: DispersionConfig, values: dict) -> None:
    for key, field_name in keys.items():
        if not sec.has(key):
            continue
        default = getattr(d, field_name)
        if isinstance(default, tuple):
            items = sec.number_list(key, min_length=1)
            values[field_name] = tuple(int(x) for x in items) if field_name == "turbulence" else tuple(items)
            if field_name != "turbulence" and (len(items) != 2 or items[1] < items[0]):
                raise sec.error(key, "must be [low, high] with low <= high")
        else:
            values[field_name] = sec.number(
                key, minimum=0.0 if ("std" in key or key == "probability") else None, maximum=_MAXIMA.get(field_name)
            )


def load_dispersions(path: Path | None = None) -> DispersionConfig:
    path = Path(path or DEFAULT_DISPERSIONS)
    doc = Section(read_toml(path), "", path)
    d = DispersionConfig()
    values = {}
    for table, keys in (
        (
            "wind",
            {
                "speed_mean_mps": "wind_speed_mean_mps",
                "speed_std_mps": "wind_speed_std_mps",
                "speed_max_mps": "wind_speed_max_mps",
                "from_deg": "wind_from_deg",
                "exponent": "wind_exponent",
                "turbulence": "turbulence",
            },
        ),
        ("motor", {"impulse_std": "impulse_std", "burn_time_std": "burn_time_std"}),
        ("airframe", {"mass_std": "mass_std", "cg_std_m": "cg_std_m", "drag_std": "drag_std"}),
        (
            "rail",
            {
                "elevation_deg": "rail_elevation_deg",
                "elevation_std_deg": "rail_elevation_std_deg",
                "azimuth_deg": "rail_azimuth_deg",
                "azimuth_std_deg": "rail_azimuth_std_deg",
            },
        ),
        (
            "atmosphere",
            {
                "launch_hour": "launch_hour",
                "temperature_std_k": "temperature_std_k",
                "lapse_rate_std_k_per_m": "lapse_rate_std_k_per_m",
                "ground_pressure_anomaly_pa": "ground_pressure_anomaly_pa",
                "ground_pressure_std_pa": "ground_pressure_std_pa",
            },
        ),
        (
            "airbrake_servo",
            {"rate_std": "servo_rate_std", "torque_std": "servo_torque_std", "backlash": "servo_backlash"},
        ),
        ("failures", {"probability": "failure_probability", "window_s": "failure_window_s"}),
    ):
        if not doc.has(table):
            continue
        sec = doc.section(table)
        _read_keys(sec, keys, d, values)
        for sub, sub_keys in _SUBTABLES.get(table, {}).items():
            if sec.has(sub):
                part = sec.section(sub)
                _read_keys(part, sub_keys, d, values)
                part.finish()
        sec.finish()
    doc.finish()
    hours = values.get("launch_hour", d.launch_hour)
    if values.get("afternoon_hour", d.afternoon_hour) <= values.get("morning_hour", d.morning_hour):
        raise TellsimError(f"{path}: atmosphere.afternoon.hour must be later than atmosphere.morning.hour")
    if not 0.0 <= hours[0] <= hours[1] <= 24.0:
        raise TellsimError(f"{path}: atmosphere.launch_hour must be [first, last] within 0..24 h")
    if values.get("failure_probability", 0.0) > 1.0:
        raise TellsimError(f"{path}: failures.probability must be within 0..1")
    return DispersionConfig(**{**asdict(d), **values})


def day_atmosphere(
    ground_temperature_k: float, pressure_anomaly_pa: float, lapse_rate_k_per_m: float, pad_elevation_m: float
):
    """The launch day's Atmosphere at a pad: its pressure is ISA's at the pad's elevation plus the anomaly."""
    from sim.atmosphere import Atmosphere

    isa = Atmosphere.isa(pad_elevation_m)
    return Atmosphere(
        ground_temperature_k, isa.ground_pressure_pa + pressure_anomaly_pa, lapse_rate_k_per_m, pad_elevation_m
    )


def draw_flight(
    config: DispersionConfig, campaign_seed: int, index: int, sensor_ids: tuple[str, ...] = ()
) -> FlightParameters:
    rng = np.random.default_rng(np.random.SeedSequence([campaign_seed, index]))
    c = config
    speed = min(max(rng.normal(c.wind_speed_mean_mps, c.wind_speed_std_mps), 0.0), c.wind_speed_max_mps)
    failures = []
    draws = rng.random(len(sensor_ids))
    times = rng.uniform(*c.failure_window_s, len(sensor_ids))
    for sensor_id, u, t in zip(sensor_ids, draws, times):
        if u < c.failure_probability:
            failures.append(f"{sensor_id}@{t:.3f}")
    hour = float(rng.uniform(*c.launch_hour))
    mean_temperature, mean_lapse = c.profile_at(hour)
    return FlightParameters(
        index=index,
        wind_speed_mps=float(speed),
        wind_from_deg=float(rng.uniform(*c.wind_from_deg)),
        wind_exponent=float(rng.uniform(*c.wind_exponent)),
        turbulence=int(rng.choice(c.turbulence)),
        impulse_scale=float(rng.normal(1.0, c.impulse_std)),
        burn_time_scale=float(rng.normal(1.0, c.burn_time_std)),
        mass_scale=float(rng.normal(1.0, c.mass_std)),
        cg_shift_m=float(rng.normal(0.0, c.cg_std_m)),
        drag_scale=float(rng.normal(1.0, c.drag_std)),
        rail_elevation_deg=float(min(rng.normal(c.rail_elevation_deg, c.rail_elevation_std_deg), 90.0)),
        rail_azimuth_deg=float(rng.normal(c.rail_azimuth_deg, c.rail_azimuth_std_deg) % 360.0),
        launch_hour=hour,
        ground_temperature_k=float(rng.normal(mean_temperature, c.temperature_std_k)),
        ground_pressure_anomaly_pa=float(rng.normal(c.ground_pressure_anomaly_pa, c.ground_pressure_std_pa)),
        lapse_rate_k_per_m=float(np.clip(rng.normal(mean_lapse, c.lapse_rate_std_k_per_m), 0.0, DRY_ADIABATIC_K_PER_M)),
        sensor_seed=int(rng.integers(2**31)),
        failures=";".join(failures),
        # drawn last: the earlier draws keep their values for a configuration without a servo
        servo_rate_scale=float(np.clip(rng.normal(1.0, c.servo_rate_std), 0.5, 2.0)),
        servo_torque_scale=float(np.clip(rng.normal(1.0, c.servo_torque_std), 0.5, 2.0)),
        servo_backlash=float(rng.uniform(*c.servo_backlash)),
    )
