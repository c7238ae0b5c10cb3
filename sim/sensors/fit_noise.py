"""Fit per-phase AR noise models from a real flight log (the thesis, sections 2.3 and 3.1.2).

Method, per channel and flight phase:
1. cut the phase (pad, boost, coast) from the log; boundaries come from the log itself
   (ignition at t = 0, burnout where the acceleration estimate turns negative or the velocity
   peaks, apogee where the height peaks);
2. remove the smooth signal with a local least-squares polynomial (Savitzky-Golay, cubic over
   0.51 s), the thesis's "polynomials fitted per phase" applied in short windows so that the
   fast pressure change of the boost is removed as well;
3. fit AR(N) by Yule-Walker, N by AIC (sim.sensors.noise).

A phase shorter than four smoothing windows is skipped (Hedy's pad segment is 0.75 s, Juno's
log starts at lift-off), so neither log gives a pad model: on the pad the suites use the
datasheet white noise, which is what a resting sensor shows without flow or vibration.

Log formats (`LOG_FORMATS`):
- `cats`: the CATS flight computer (TU Wien Space Team "Hedy", EuRoC 2025): baro.csv
  (ts, id, T, P in Pa), imu.csv (ts, id, Ax, Ay, Az in m/s^2, Gx, Gy, Gz in deg/s),
  flightInfo.csv (ts, height, velocity, acceleration), all at 100 Hz.
- `rrc3`: an RRC3 altimeter export (Projeto Jupiter "Juno III", SA Cup 2023): cots_altimeter.csv
  (time, altitude m, pressure hPa, velocity m/s, ...) at 20 Hz; rows after the last valid one
  (altitude jumps of more than 500 m in one sample) are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.signal import savgol_filter

from sim.errors import TellsimError
from sim.sensors.noise import ARModel, fit_ar_aic

FLIGHT_LOGS_DIR = Path(__file__).resolve().parent.parent / "data" / "flights"
SMOOTH_WINDOW_S = 0.51
SMOOTH_ORDER = 3


@dataclass(frozen=True)
class NoiseLog:
    """Raw channels of a log, channel -> (time_s, values in SI), and its phase windows."""

    name: str
    channels: dict[str, tuple[np.ndarray, np.ndarray]]
    phases: dict[str, tuple[float, float]]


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
    from sim.flight_logs import _read_csv

    return _read_csv(path)  # one reader of log CSVs: empty, truncated and non-UTF-8 files refused


def _column(table: np.ndarray, name: str, path: Path) -> np.ndarray:
    if name not in (table.dtype.names or ()):
        raise TellsimError(f"{path}: column {name!r} missing (have {', '.join(table.dtype.names or ())})")
    return table[name].astype(float)


def read_cats(log_dir: Path) -> NoiseLog:
    log_dir = Path(log_dir)
    info = _read(log_dir / "flightInfo.csv")
    t, accel, height = (_column(info, c, log_dir / "flightInfo.csv") for c in ("ts", "acceleration", "height"))
    t_apogee = float(t[np.argmax(height)])
    after = (t > 0.5) & (accel < 0)
    if not np.any(after):
        raise TellsimError(f"{log_dir}: no coast phase found in flightInfo.csv")
    t_burnout = float(t[np.argmax(after)])
    channels = {}
    baro = _read(log_dir / "baro.csv")
    channels["pressure_pa"] = (_column(baro, "ts", log_dir / "baro.csv"), _column(baro, "P", log_dir / "baro.csv"))
    imu = _read(log_dir / "imu.csv")
    t_imu = _column(imu, "ts", log_dir / "imu.csv")
    for axis in "xyz":
        channels[f"accel_{axis}_mps2"] = (t_imu, _column(imu, f"A{axis}", log_dir / "imu.csv"))
        channels[f"gyro_{axis}_rad_s"] = (t_imu, np.radians(_column(imu, f"G{axis}", log_dir / "imu.csv")))
    phases = {"pad": (float(t[0]), 0.0), "boost": (0.0, t_burnout), "coast": (t_burnout + 0.5, t_apogee - 0.5)}
    return NoiseLog(f"cats:{log_dir.name}", channels, phases)


def read_rrc3(log_dir: Path) -> NoiseLog:
    path = Path(log_dir) / "cots_altimeter.csv"
    table = _read(path)
    t, alt, p_hpa, vel = (_column(table, c, path) for c in ("time", "altitude", "pressure", "velocity"))
    jumps = np.nonzero(np.abs(np.diff(alt)) > 500.0)[0]
    if len(jumps):
        t, alt, p_hpa, vel = (x[: jumps[0] + 1] for x in (t, alt, p_hpa, vel))
    t_burnout = float(t[np.argmax(vel)])
    t_apogee = float(t[np.argmax(alt)])
    phases = {"boost": (0.0, t_burnout), "coast": (t_burnout + 0.5, t_apogee - 0.5)}
    return NoiseLog(f"rrc3:{Path(log_dir).name}", {"pressure_pa": (t, p_hpa * 100.0)}, phases)


LOG_FORMATS = {"cats": read_cats, "rrc3": read_rrc3}


def read_log(log_dir: Path, log_format: str = "cats") -> NoiseLog:
    if log_format not in LOG_FORMATS:
        raise TellsimError(f"log format must be one of {', '.join(LOG_FORMATS)}; got {log_format!r}")
    if not Path(log_dir).is_dir():
        raise TellsimError(f"flight log directory not found: {log_dir}")
    return LOG_FORMATS[log_format](Path(log_dir))


def smooth_window(sample_rate_hz: float) -> int:
    n = int(round(SMOOTH_WINDOW_S * sample_rate_hz))
    return max(n | 1, SMOOTH_ORDER + 2 | 1)


def extract_noise(values: np.ndarray, sample_rate_hz: float) -> np.ndarray:
    """The record minus its local cubic fit (Savitzky-Golay over SMOOTH_WINDOW_S)."""
    return values - savgol_filter(values, smooth_window(sample_rate_hz), SMOOTH_ORDER)


def phase_noise(log: NoiseLog, channel: str, phase: str) -> tuple[np.ndarray, float] | None:
    """Noise record of one channel in one phase and its sample rate, or None if too short."""
    t, values = log.channels[channel]
    rate = 1.0 / float(np.median(np.diff(t)))
    t0, t1 = log.phases[phase]
    cut = (t >= t0) & (t < t1)
    if cut.sum() < 4 * smooth_window(rate):
        return None
    return extract_noise(values[cut], rate), rate


def fit_log(log: NoiseLog, max_order: int = 12) -> list[FittedNoise]:
    if max_order < 0:
        raise TellsimError(f"max order must be >= 0, got {max_order}")
    fitted = []
    for channel in log.channels:
        for phase, (t0, t1) in log.phases.items():
            record = phase_noise(log, channel, phase)
            if record is None:
                continue
            noise, rate = record
            model = fit_ar_aic(noise, rate, max_order)
            fitted.append(FittedNoise(channel, phase, model, float(np.std(noise)), len(noise), t0, t1))
    return fitted


def log_reference(log_dir: Path) -> str:
    """How a noise model file names its log: relative to FLIGHT_LOGS_DIR when shipped, else absolute."""
    path = Path(log_dir).resolve()
    try:
        return path.relative_to(FLIGHT_LOGS_DIR).as_posix()
    except ValueError:
        return str(path)


def resolve_log(reference: str) -> Path:
    path = Path(reference)
    return path if path.is_absolute() else FLIGHT_LOGS_DIR / path


def noise_models_toml(fitted: list[FittedNoise], source: str, log_dir: Path, log_format: str) -> str:
    lines = [
        "# Per-phase AR noise models fitted by `tellsim fit-noise` (sim/sensors/fit_noise.py).",
        f"# Source log: {source}",
        f"# Method: Savitzky-Golay (cubic, {SMOOTH_WINDOW_S} s) smooth fit removed, Yule-Walker AR, order by AIC.",
        "# a: y[n] = w[n] - sum a_k y[n-k]; innovation_variance = var(w); std = std of the noise record.",
        "# log_dir (relative to sim/data/flights) and log_format let the PSD plots re-read the source noise.",
        f'log_dir = "{log_reference(log_dir)}"',
        f'log_format = "{log_format}"',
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
