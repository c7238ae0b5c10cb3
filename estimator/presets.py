"""Named estimators: the thesis's variants and those beyond it, each a configuration.

| name              | model        | filter       | projection | what it is                                     |
|-------------------|--------------|--------------|------------|------------------------------------------------|
| point_mass        | point_mass   | kalman       | axial      | thesis 2.4.2: h, v, a; accelerometer along the axis |
| offset            | offset       | kalman       | axial      | thesis 3.2.2: + accelerometer offset state      |
| pressure          | pressure     | kalman       | axial      | thesis 2.4.3: + pressure state, dp/dh linearised |
| pitch             | pitch        | kalman       | pitch      | thesis 2.4.4 / listing 3.2: + pitch angle from the gyros |
| accel_input       | accel_input  | kalman       | axial      | thesis 3.2.2: h, v; acceleration as input       |
| offset_impulse    | offset       | kalman       | axial      | offset with Bd = Ad B (thesis 2.4.5, impulse)   |
| offset_attitude   | offset       | kalman       | attitude   | offset, specific force turned by the gyro-integrated attitude |
| ekf               | offset       | ekf          | attitude   | barometers as pressure through the barometric formula (default) |
| ukf               | offset       | ukf          | attitude   | the same model, unscented                       |
| hinf              | offset       | hinf         | attitude   | H-infinity, theta = 1e-3                         |
| rose              | offset       | rose         | attitude   | adaptive R and Q                                 |
| steady_state      | offset       | steady_state | attitude   | precomputed gains: the cheapest                  |
| offset_constant_q | offset       | kalman       | attitude   | one Q for the whole flight (no phases)           |
| offset_q_schedule | offset       | kalman       | attitude   | Q from truth flights vs time (configs/q_schedule_tell.toml) |

A Q schedule from truth flights (the thesis's section 3.2.4, `tellsim q-schedule`) is applied to
any of them with `--estimator-config` (a TOML with [q_schedule]).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from estimator.config import DEFAULT_PROCESS_NOISE, EstimatorConfig, load_config
from estimator.errors import EstimatorConfigError

DEFAULT_ESTIMATOR = "ekf"

_CONSTANT_Q = {phase: dict(DEFAULT_PROCESS_NOISE["boost"], jerk=1e3) for phase in ("pad", "boost", "coast")}

PRESETS: dict[str, dict] = {
    "point_mass": dict(model="point_mass", projection="axial"),
    "offset": dict(model="offset", projection="axial"),
    "pressure": dict(model="pressure", projection="axial"),
    "pitch": dict(model="pitch", projection="pitch"),
    "accel_input": dict(model="accel_input", projection="axial"),
    "offset_impulse": dict(model="offset", projection="axial", discretization="impulse"),
    "offset_attitude": dict(model="offset", projection="attitude"),
    "ekf": dict(model="offset", filter="ekf", projection="attitude"),
    "ukf": dict(model="offset", filter="ukf", projection="attitude"),
    "hinf": dict(model="offset", filter="hinf", projection="attitude"),
    "rose": dict(model="offset", filter="rose", projection="attitude"),
    "steady_state": dict(model="offset", filter="steady_state", projection="attitude"),
    "offset_constant_q": dict(model="offset", projection="attitude", process_noise=_CONSTANT_Q),
    "offset_q_schedule": dict(model="offset", projection="attitude", config_file="q_schedule_tell.toml"),
}
CONFIGS_DIR = Path(__file__).resolve().parent / "configs"


def preset(name: str, **overrides) -> EstimatorConfig:
    """The named estimator's configuration; overrides (e.g. pad_elevation_m) replace fields."""
    if name not in PRESETS:
        raise EstimatorConfigError(f"unknown estimator {name!r} (known: {', '.join(PRESETS)})")
    fields = dict(PRESETS[name])
    config_file = fields.pop("config_file", None)
    if "process_noise" in fields:
        fields["process_noise"] = {p: dict(v) for p, v in fields["process_noise"].items()}
    config = EstimatorConfig(name=name, **fields)
    if config_file is not None:
        config = replace(load_config(CONFIGS_DIR / config_file, base=config), name=name)
    return replace(config, **overrides)
