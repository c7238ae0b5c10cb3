"""Estimator configuration: one frozen record, validated once, from a preset name or a TOML file.

    [estimator]
    model = "offset"             # estimator.models: point_mass, offset, pressure, pitch, accel_input
    filter = "kalman"            # kalman, ekf, ukf, hinf, rose, steady_state
    projection = "attitude"      # how body specific force becomes vertical: axial, pitch, attitude
    discretization = "zoh"       # zoh or impulse (Bd = Ad B)

    [process_noise.boost]        # continuous densities q_c of the model's noise inputs, per phase
    jerk = 1e4                   # (m/s^3)^2/Hz
    # matrix = [[...]]           # or the full q_c matrix (positive definite, one row per input)

    [measurement_std.coast]      # per phase (pad, boost, coast); missing phases take the defaults
    accel_mps2 = 0.2
    baro_pa = 10.0

Every number is checked: an unknown key, a non-positive variance, a matrix that is not positive
definite or has the wrong size gets an EstimatorConfigError naming the key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from estimator.discretize import METHODS
from estimator.errors import EstimatorConfigError
from estimator.kalman import check_covariance
from estimator.models import MODELS

PHASES = ("pad", "boost", "coast")
FILTERS = ("kalman", "ekf", "ukf", "hinf", "rose", "steady_state")
PROJECTIONS = ("axial", "pitch", "attitude")
MEASUREMENTS = ("accel_mps2", "baro_pa", "gps_height_m", "gps_vz_mps", "pitch_rad")

DEFAULT_PROCESS_NOISE = {
    # (m/s^3)^2/Hz for jerk, (m/s^2)^2/s for offset drift, Pa^2/s for pressure, rad^2/s for pitch rate,
    # (m/s^2)^2/Hz for accel_noise (accel_input: the accelerometer's own noise density squared)
    "pad": {"jerk": 1e-2, "offset_drift": 1e-6, "pressure": 1.0, "pitch_rate": 1e-6, "accel_noise": 0.05},
    "boost": {"jerk": 3e4, "offset_drift": 1e-4, "pressure": 1e3, "pitch_rate": 1e-3, "accel_noise": 2.0},
    "coast": {"jerk": 30.0, "offset_drift": 1e-4, "pressure": 100.0, "pitch_rate": 1e-2, "accel_noise": 0.2},
}
DEFAULT_MEASUREMENT_STD = {
    "pad": {"accel_mps2": 0.05, "baro_pa": 2.0, "gps_height_m": 3.0, "gps_vz_mps": 0.2, "pitch_rad": 0.01},
    "boost": {"accel_mps2": 1.0, "baro_pa": 15.0, "gps_height_m": 5.0, "gps_vz_mps": 0.5, "pitch_rad": 0.02},
    "coast": {"accel_mps2": 0.25, "baro_pa": 12.0, "gps_height_m": 4.0, "gps_vz_mps": 0.3, "pitch_rad": 0.02},
}


@dataclass(frozen=True)
class EstimatorConfig:
    name: str = "custom"
    model: str = "offset"
    filter: str = "kalman"
    projection: str = "attitude"
    discretization: str = "zoh"
    dt_s: float = 0.001
    process_noise: dict = field(default_factory=lambda: {p: dict(v) for p, v in DEFAULT_PROCESS_NOISE.items()})
    process_noise_matrix: dict = field(default_factory=dict)  # phase -> q_c matrix (overrides)
    measurement_std: dict = field(default_factory=lambda: {p: dict(v) for p, v in DEFAULT_MEASUREMENT_STD.items()})
    q_schedule_time_s: tuple[float, ...] = ()  # jerk density vs time since launch
    q_schedule_jerk: tuple[float, ...] = ()
    gate_nis: float = 16.0  # normalised innovation bound (chi-square 1 dof, ~4 sigma)
    drop_after: int = 20  # consecutive rejections before a source is dropped
    readmit_after: int = 50  # consecutive agreeing samples to take it back
    baro_deweight_mach: float = 0.5  # above this estimated Mach, barometers are de-weighted
    baro_deweight_factor: float = 1e4  # variance factor while de-weighted (100x the std)
    launch_accel_mps2: float = 25.0  # axial specific force that means lift-off
    launch_height_m: float = 30.0  # barometric lift-off detection without accelerometer
    gps_latency_s: float = 0.1
    accel_range_mps2: float = 392.0  # full scale: samples at it are saturated and dropped
    gyro_range_rad_s: float = 69.8  # full scale of the gyroscope (+-4000 deg/s)
    pressure_range_pa: tuple[float, float] = (1000.0, 120000.0)
    lapse_rate_k_per_m: float = 0.0065
    pad_elevation_m: float = 0.0  # launch site above sea level (geometric <-> geopotential)
    ground_temperature_k: float = 0.0  # air temperature at the pad; 0: the barometers' mean
    max_accel_offset_mps2: float = 2.0  # |a_off| constraint (ADXL357: +-25 mg = 0.25 m/s^2 spec)
    hinf_theta: float = 1e-3  # H-infinity performance bound parameter (1/gamma^2)
    rose_gamma: float = 0.002  # ROSE: smoothing of the measurement-noise estimate
    rose_beta: float = 0.001  # ROSE: smoothing of the process-noise scale

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise EstimatorConfigError(f"model must be one of {', '.join(MODELS)}; got {self.model!r}")
        for key, value, choices in (
            ("filter", self.filter, FILTERS),
            ("projection", self.projection, PROJECTIONS),
            ("discretization", self.discretization, METHODS),
        ):
            if value not in choices:
                raise EstimatorConfigError(f"{key} must be one of {', '.join(choices)}; got {value!r}")
        if self.filter in ("ekf", "ukf") and self.model not in ("offset", "point_mass"):
            raise EstimatorConfigError(
                f"filter {self.filter} measures pressure through h: model must be "
                f"offset or point_mass, got {self.model!r}"
            )
        if self.projection == "pitch" and self.model != "pitch":
            raise EstimatorConfigError("projection 'pitch' needs model 'pitch' (the pitch angle is a state)")
        for key in (
            "dt_s",
            "gate_nis",
            "baro_deweight_factor",
            "launch_accel_mps2",
            "launch_height_m",
            "accel_range_mps2",
            "gyro_range_rad_s",
            "lapse_rate_k_per_m",
            "baro_deweight_mach",
            "max_accel_offset_mps2",
        ):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise EstimatorConfigError(f"{key} must be a positive number, got {value!r}")
        for key in ("hinf_theta", "rose_gamma", "rose_beta", "gps_latency_s", "ground_temperature_k"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0):
                raise EstimatorConfigError(f"{key} must be a number >= 0, got {value!r}")
        for key in ("drop_after", "readmit_after"):
            if not (isinstance(getattr(self, key), int) and getattr(self, key) >= 1):
                raise EstimatorConfigError(f"{key} must be a whole number >= 1")
        inputs = MODELS[self.model]().noise_inputs
        for phase in PHASES:
            q = self.process_noise.get(phase, {})
            for name in inputs:
                value = q.get(name)
                if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                    raise EstimatorConfigError(
                        f"process_noise.{phase}.{name} must be a positive number (Q positive definite), got {value!r}"
                    )
            if phase in self.process_noise_matrix:
                check_covariance(f"process_noise.{phase}.matrix", self.process_noise_matrix[phase], len(inputs))
            r = self.measurement_std.get(phase, {})
            for name in MEASUREMENTS:
                value = r.get(name)
                if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                    raise EstimatorConfigError(
                        f"measurement_std.{phase}.{name} must be a positive number (R positive definite), got {value!r}"
                    )
        if len(self.q_schedule_time_s) != len(self.q_schedule_jerk):
            raise EstimatorConfigError("q_schedule: time_s and jerk must have the same length")
        if self.q_schedule_time_s:
            t = np.asarray(self.q_schedule_time_s)
            if np.any(np.diff(t) <= 0) or np.any(np.asarray(self.q_schedule_jerk) <= 0):
                raise EstimatorConfigError("q_schedule: time_s must increase and jerk densities be positive")
        lo, hi = self.pressure_range_pa
        if not 0 < lo < hi:
            raise EstimatorConfigError("pressure_range_pa must be [low, high] with 0 < low < high")

    def q_c(self, phase: str) -> np.ndarray:
        """Continuous process-noise density matrix of the model's noise inputs in a phase."""
        if phase in self.process_noise_matrix:
            return np.asarray(self.process_noise_matrix[phase], dtype=float)
        inputs = MODELS[self.model]().noise_inputs
        return np.diag([float(self.process_noise[phase][name]) for name in inputs])

    def r_std(self, phase: str, measurement: str) -> float:
        return float(self.measurement_std[phase][measurement])


_TOP_KEYS = {f for f in EstimatorConfig.__dataclass_fields__} - {
    "process_noise",
    "measurement_std",
    "process_noise_matrix",
    "name",
}


def _merge(defaults: dict, given: dict, where: str, allowed: tuple[str, ...] | None) -> dict:
    out = {p: dict(v) for p, v in defaults.items()}
    for phase, values in given.items():
        if phase not in PHASES:
            raise EstimatorConfigError(f"{where}.{phase}: unknown phase (known: {', '.join(PHASES)})")
        if not isinstance(values, dict):
            raise EstimatorConfigError(f"{where}.{phase} must be a table")
        for key, value in values.items():
            if allowed is not None and key not in allowed:
                raise EstimatorConfigError(f"{where}.{phase}.{key}: unknown key (known: {', '.join(allowed)})")
            out[phase][key] = value
    return out


def config_from_mapping(data: dict, base: EstimatorConfig | None = None, name: str = "custom") -> EstimatorConfig:
    """A config from a TOML-like mapping: [estimator] keys, [process_noise.<phase>], [measurement_std.<phase>]."""
    base = base or EstimatorConfig()
    unknown = set(data) - {"estimator", "process_noise", "measurement_std", "q_schedule"}
    if unknown:
        raise EstimatorConfigError(
            f"unknown table [{sorted(unknown)[0]}] (known: estimator, process_noise, measurement_std, q_schedule)"
        )
    top = dict(data.get("estimator", {}))
    for key in top:
        if key not in _TOP_KEYS:
            raise EstimatorConfigError(f"estimator.{key}: unknown key (known: {', '.join(sorted(_TOP_KEYS))})")
    if "pressure_range_pa" in top:
        top["pressure_range_pa"] = tuple(top["pressure_range_pa"])
    model = top.get("model", base.model)
    if model not in MODELS:
        raise EstimatorConfigError(f"estimator.model must be one of {', '.join(MODELS)}; got {model!r}")
    inputs = MODELS[model]().noise_inputs
    q_given = {
        p: {k: v for k, v in t.items() if k != "matrix"}
        for p, t in data.get("process_noise", {}).items()
        if isinstance(t, dict)
    }
    matrices = {
        p: t["matrix"] for p, t in data.get("process_noise", {}).items() if isinstance(t, dict) and "matrix" in t
    }
    process = _merge(
        base.process_noise,
        q_given,
        "process_noise",
        inputs + ("offset_drift", "pressure", "pitch_rate", "accel_noise", "jerk"),
    )
    measurement = _merge(base.measurement_std, data.get("measurement_std", {}), "measurement_std", MEASUREMENTS)
    schedule = data.get("q_schedule", {})
    if schedule:
        extra = set(schedule) - {"time_s", "jerk"}
        if extra:
            raise EstimatorConfigError(f"q_schedule.{sorted(extra)[0]}: unknown key (known: time_s, jerk)")
        top["q_schedule_time_s"] = tuple(float(x) for x in schedule.get("time_s", ()))
        top["q_schedule_jerk"] = tuple(float(x) for x in schedule.get("jerk", ()))
    try:
        return replace(
            base,
            name=name,
            process_noise=process,
            measurement_std=measurement,
            process_noise_matrix={**base.process_noise_matrix, **matrices},
            **top,
        )
    except TypeError as exc:
        raise EstimatorConfigError(f"estimator configuration: {exc}") from None


def load_config(path: Path, base: EstimatorConfig | None = None) -> EstimatorConfig:
    path = Path(path)
    if not path.is_file():
        raise EstimatorConfigError(f"estimator configuration not found: {path}")
    try:
        with path.open("rb") as handle:
            data = tomllib.load(handle)
    except tomllib.TOMLDecodeError as exc:
        raise EstimatorConfigError(f"{path}: not valid TOML ({exc})") from None
    try:
        return config_from_mapping(data, base, name=path.stem)
    except EstimatorConfigError as exc:
        raise EstimatorConfigError(f"{path}: {exc}") from None
