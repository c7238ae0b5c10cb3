"""Fit per-phase AR noise models from a real flight log (the thesis, sections 2.3 and 3.1.2).

Method, per channel and flight phase:
1. cut the phase (pad, boost, coast) from the log, using the flight computer's own state estimate
   for the phase boundaries (boost: acceleration > 0 after t = 0; coast: from there to apogee);
2. remove the smooth signal with a local least-squares polynomial (Savitzky-Golay, cubic over
   0.51 s), the thesis's "polynomials fitted per phase" applied in short windows so that the
   fast pressure change of the boost is removed as well;
3. fit AR(N) by Yule-Walker, N by AIC (sim.sensors.noise).

The log supported is the CATS flight computer's (TU Wien Space Team "Hedy", EuRoC 2025): baro.csv
(ts, id, T, P in Pa), imu.csv (ts, id, Ax, Ay, Az in m/s^2, Gx, Gy, Gz in deg/s), flightInfo.csv
(ts, height, velocity, acceleration), all at 100 Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.signal import savgol_filter

from sim.errors import TellsimError
from sim.sensors.noise import ARModel, fit_ar_aic

SMOOTH_WINDOW = 51
SMOOTH_ORDER = 3
CHANNELS = {
    "pressure_pa": ("baro.csv", "P", 1.0),
    "accel_x_mps2": ("imu.csv", "Ax", 1.0),
    "accel_y_mps2": ("imu.csv", "Ay", 1.0),
    "accel_z_mps2": ("imu.csv", "Az", 1.0),
    "gyro_x_rad_s": ("imu.csv", "Gx", math.pi / 180.0),
    "gyro_y_rad_s": ("imu.csv", "Gy", math.pi / 180.0),
    "gyro_z_rad_s": ("imu.csv", "Gz", math.pi / 180.0),
}


@dataclass(frozen=True)
class FittedNoise:
    channel: str
    phase: str
    model: ARModel
    residual_std: float
    samples: int
    t_start_s: float
    t_end_s: float


def _read(path: Path) -> np.ndarray:
    if not path.is_file():
        raise TellsimError(f"flight log file not found: {path}")
    return np.genfromtxt(path, delimiter=",", names=True, dtype=None, encoding=None)


def phase_bounds(log_dir: Path) -> dict[str, tuple[float, float]]:
    info = _read(log_dir / "flightInfo.csv")
    t, accel, height = info["ts"], info["acceleration"], info["height"]
    t_apogee = float(t[np.argmax(height)])
    after = (t > 0.5) & (accel < 0)
    if not np.any(after):
        raise TellsimError(f"{log_dir}: no coast phase found in flightInfo.csv")
    t_burnout = float(t[np.argmax(after)])
    return {"pad": (float(t[0]), 0.0), "boost": (0.0, t_burnout), "coast": (t_burnout + 0.5, t_apogee - 0.5)}


def extract_noise(values: np.ndarray) -> np.ndarray:
    return values - savgol_filter(values, SMOOTH_WINDOW, SMOOTH_ORDER)


def fit_log(log_dir: Path, max_order: int = 12) -> list[FittedNoise]:
    log_dir = Path(log_dir)
    bounds = phase_bounds(log_dir)
    tables = {name: _read(log_dir / name) for name in {"baro.csv", "imu.csv"}}
    fitted = []
    for channel, (file, column, scale) in CHANNELS.items():
        data = tables[file]
        t, values = data["ts"], data[column].astype(float) * scale
        rate = 1.0 / float(np.median(np.diff(t)))
        for phase, (t0, t1) in bounds.items():
            cut = (t >= t0) & (t < t1)
            if cut.sum() < 4 * SMOOTH_WINDOW:
                continue
            noise = extract_noise(values[cut])
            model = fit_ar_aic(noise, rate, max_order)
            fitted.append(FittedNoise(channel, phase, model, float(np.std(noise)), int(cut.sum()), t0, t1))
    return fitted


def noise_models_toml(fitted: list[FittedNoise], source: str) -> str:
    lines = [
        "# Per-phase AR noise models fitted by `tellsim fit-noise` (sim/sensors/fit_noise.py).",
        f"# Source log: {source}",
        "# Method: Savitzky-Golay (cubic, 51 samples) smooth fit removed, Yule-Walker AR, order by AIC.",
        "# a: y[n] = w[n] - sum a_k y[n-k]; innovation_variance = var(w); std = std of the noise record.",
        "",
    ]
    for f in fitted:
        lines += [
            f"[{f.channel}.{f.phase}]",
            f"sample_rate_hz = {f.model.sample_rate_hz:.6g}",
            "a = [" + ", ".join(f"{x:.8f}" for x in f.model.a) + "]",
            f"innovation_variance = {f.model.innovation_variance:.8e}",
            f"std = {f.residual_std:.8e}",
            f"samples = {f.samples}",
            f"window_s = [{f.t_start_s:.3f}, {f.t_end_s:.3f}]",
            "",
        ]
    return "\n".join(lines)
