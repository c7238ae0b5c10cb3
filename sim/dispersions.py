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
    temperature_k: float = 305.0
    temperature_std_k: float = 5.0
    lapse_rate_k_per_m: float = 0.0075
    lapse_rate_std_k_per_m: float = 0.001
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
    ground_temperature_k: float
    lapse_rate_k_per_m: float
    sensor_seed: int
    failures: str                  # "sensor@time;sensor@time" (empty: none)

    def row(self) -> dict:
        return asdict(self)


def load_dispersions(path: Path | None = None) -> DispersionConfig:
    path = Path(path or DEFAULT_DISPERSIONS)
    doc = Section(read_toml(path), "", path)
    d = DispersionConfig()
    values = {}
    for table, keys in (
        ("wind", {"speed_mean_mps": "wind_speed_mean_mps", "speed_std_mps": "wind_speed_std_mps",
                  "speed_max_mps": "wind_speed_max_mps", "from_deg": "wind_from_deg", "exponent": "wind_exponent",
                  "turbulence": "turbulence"}),
        ("motor", {"impulse_std": "impulse_std", "burn_time_std": "burn_time_std"}),
        ("airframe", {"mass_std": "mass_std", "cg_std_m": "cg_std_m", "drag_std": "drag_std"}),
        ("rail", {"elevation_deg": "rail_elevation_deg", "elevation_std_deg": "rail_elevation_std_deg",
                  "azimuth_deg": "rail_azimuth_deg", "azimuth_std_deg": "rail_azimuth_std_deg"}),
        ("atmosphere", {"temperature_k": "temperature_k", "temperature_std_k": "temperature_std_k",
                        "lapse_rate_k_per_m": "lapse_rate_k_per_m", "lapse_rate_std_k_per_m": "lapse_rate_std_k_per_m"}),
        ("failures", {"probability": "failure_probability", "window_s": "failure_window_s"}),
    ):
        if not doc.has(table):
            continue
        sec = doc.section(table)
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
                values[field_name] = sec.number(key, minimum=0.0 if ("std" in key or key == "probability") else None)
        sec.finish()
    doc.finish()
    if values.get("failure_probability", 0.0) > 1.0:
        raise TellsimError(f"{path}: failures.probability must be within 0..1")
    return DispersionConfig(**{**asdict(d), **values})


def draw_flight(config: DispersionConfig, campaign_seed: int, index: int, sensor_ids: tuple[str, ...] = ()) -> FlightParameters:
    rng = np.random.default_rng(np.random.SeedSequence([campaign_seed, index]))
    c = config
    speed = min(max(rng.normal(c.wind_speed_mean_mps, c.wind_speed_std_mps), 0.0), c.wind_speed_max_mps)
    failures = []
    draws = rng.random(len(sensor_ids))
    times = rng.uniform(*c.failure_window_s, len(sensor_ids))
    for sensor_id, u, t in zip(sensor_ids, draws, times):
        if u < c.failure_probability:
            failures.append(f"{sensor_id}@{t:.3f}")
    lapse = float(np.clip(rng.normal(c.lapse_rate_k_per_m, c.lapse_rate_std_k_per_m), 0.0, 0.0095))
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
        ground_temperature_k=float(rng.normal(c.temperature_k, c.temperature_std_k)),
        lapse_rate_k_per_m=lapse,
        sensor_seed=int(rng.integers(2**31)),
        failures=";".join(failures),
    )

