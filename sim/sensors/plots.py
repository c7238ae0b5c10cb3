"""Plots of a sensor suite's samples against truth, and of coloured noise against its source.

- `plot_sensor(...)`: one figure per sensor (the thesis's figures 3.5-3.8): each channel's samples
  over the truth value the sensor would read without error, and below it the error
  (sample - ideal), so bias, noise level, saturation, quantisation and faults are visible.
- `plot_noise_psd(...)`: for every AR noise model a suite uses, the Welch PSD of the source noise
  record (re-extracted from the shipped flight log, scaled as the suite scales it) against the
  Welch PSD of noise regenerated from the fitted model and the model's own analytic PSD
      S(f) = sigma_w^2 / fs / |1 + sum_k a_k exp(-i 2 pi f k / fs)|^2   (one-sided: x2).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.signal import freqz, welch  # noqa: E402

from sim.plots import _mark_events, save_with_margins  # noqa: E402
from sim.sensors.fit_noise import phase_noise, read_log, resolve_log  # noqa: E402
from sim.sensors.models import Sensor  # noqa: E402
from sim.sensors.noise import ARModel  # noqa: E402
from sim.sensors.suite import NOISE_MODELS_DIR, SensorSuite  # noqa: E402
from sim.truth import TruthRecord  # noqa: E402

WELCH_SEGMENT = 64
# samples regenerated per model for its Welch PSD: 1,250 segments of 64, the estimate within about
# 3 % (1/sqrt(segments)) on a log axis (scipy's Welch takes a Python call per segment: 200,000
# samples cost 0.5 s a model)
REGENERATED_SAMPLES = 40_000


M_PER_DEG = 111320.0  # metres per degree of latitude (error display only)
CHANNELS_PER_ROW = 3


def _error(name: str, error: np.ndarray, latitude_deg: float) -> tuple[np.ndarray, str]:
    """Sample - ideal in the unit a person reads: metres for latitude and longitude."""
    if name == "latitude_deg":
        return error * M_PER_DEG, "m"
    if name == "longitude_deg":
        return error * M_PER_DEG * np.cos(np.radians(latitude_deg)), "m"
    return error, name.rsplit("_", 1)[-1] if "_" in name else ""


def plot_sensor(sensor: Sensor, samples: dict[str, np.ndarray], record: TruthRecord, path: Path) -> None:
    spec = sensor.spec
    t = samples["time_s"]
    channels = [ch.name for ch in spec.channels]
    cols = min(CHANNELS_PER_ROW, len(channels))
    blocks = (len(channels) + cols - 1) // cols
    fig, axes = plt.subplots(2 * blocks, cols, figsize=(4.4 * cols, 3.2 * 2 * blocks), squeeze=False)
    fig.suptitle(
        f"sensor {spec.id}: {spec.kind}, {spec.part or 'generic'}, {spec.rate_hz:g} Hz ({len(t)} samples)", fontsize=11
    )
    t_truth = np.clip(t - spec.latency_s, record.columns["time_s"][0], None)
    ideal = sensor.ideal(record, t_truth) if len(t) else {name: np.array([]) for name in channels}
    dense_t = record.columns["time_s"][:: max(1, int(round(1.0 / (record.dt_s * 200))))]
    dense = sensor.ideal(record, dense_t)
    sparse = len(t) < 300
    for k, name in enumerate(channels):
        top, bottom = axes[2 * (k // cols), k % cols], axes[2 * (k // cols) + 1, k % cols]
        top.plot(dense_t, dense[name], color="k", lw=0.8, label="truth", zorder=3)  # over the samples
        if sparse:
            top.plot(t, samples[name], "o", ms=3, color="tab:blue", label="sensor")
        else:  # thousands of samples: a thin line draws the same band as their dots, in a tenth of the time
            top.plot(t, samples[name], "-", lw=0.5, color="tab:blue", label="sensor")
        top.set_title(name, fontsize=9, pad=12)  # room for an axis offset (the GPS longitude)
        error, unit = _error(name, samples[name] - ideal[name], float(record.columns["latitude_deg"][0]))
        bottom.plot(t, error, ".-" if sparse else "-", lw=0.8 if sparse else 0.5, color="tab:red")
        finite = error[np.isfinite(error)]
        if finite.size:
            bottom.set_title(f"error [{unit}]: mean {finite.mean():.3g}, std {finite.std():.3g}", fontsize=8)
        if np.isnan(error).any():
            nan_t = t[np.isnan(error)]
            bottom.axvspan(nan_t[0], nan_t[-1], color="tab:orange", alpha=0.2, label="NaN output")
            bottom.legend(fontsize=7)
        bottom.set_xlabel("time since ignition [s]")
        for ax in (top, bottom):
            _mark_events(ax, record.events, with_labels=(ax is top and k == 0))
            ax.grid(True, alpha=0.3)
        if k == 0:
            top.legend(fontsize=7, loc="best")
        if k % cols == 0:
            bottom.set_ylabel("sample - truth")
    for k in range(len(channels), blocks * cols):
        axes[2 * (k // cols), k % cols].set_visible(False)
        axes[2 * (k // cols) + 1, k % cols].set_visible(False)
    save_with_margins(fig, path, dpi=100, left_in=0.8, right_in=0.2, top_in=0.75, wspace_in=0.95, hspace_in=1.0)


def ar_psd(model: ARModel, frequencies_hz: np.ndarray) -> np.ndarray:
    """One-sided analytic PSD of the AR model (unit^2/Hz) at the given frequencies."""
    _, h = freqz([1.0], np.concatenate([[1.0], model.a]), worN=frequencies_hz, fs=model.sample_rate_hz)
    return 2.0 * model.innovation_variance / model.sample_rate_hz * np.abs(h) ** 2


def coloured_models(suite: SensorSuite) -> list[tuple[str, str, str, float, ARModel, str]]:
    """(sensor id, channel, phase, scale, scaled model, source name) for every coloured model in the suite."""
    out = []
    for sensor in suite.sensors:
        for ch in sensor.spec.channels:
            for phase, model in ch.coloured.items():
                out.append((sensor.spec.id, ch.name, phase, ch.coloured_scale, model, ch.coloured_source))
    return out


def plot_noise_psd(suite: SensorSuite, path: Path, rng: np.random.Generator) -> bool:
    """One panel per (noise source, channel, phase) used by the suite; False if it uses none."""
    seen: dict[tuple[str, str, str], tuple[float, ARModel, list[str]]] = {}
    for sensor_id, channel, phase, scale, model, source in coloured_models(suite):
        key = (source, channel, phase)
        entry = seen.setdefault(key, (scale, model, []))
        entry[2].append(sensor_id)
    if not seen:
        return False
    logs = {}
    n = len(seen)
    cols = min(4, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    fig.suptitle(f"suite {suite.name}: coloured noise, source log vs regenerated from the fitted AR model", fontsize=11)
    for ax, ((source, channel, phase), (scale, model, sensor_ids)) in zip(axes.flat, sorted(seen.items())):
        with (NOISE_MODELS_DIR / f"{source}.toml").open("rb") as handle:
            doc = tomllib.load(handle)
        fs = model.sample_rate_hz
        generated = model.generate(REGENERATED_SAMPLES, rng)
        f, p_gen = welch(generated, fs, nperseg=WELCH_SEGMENT)
        ax.semilogy(f[1:], p_gen[1:], color="tab:blue", label="regenerated (Welch)")
        ax.semilogy(f[1:], ar_psd(model, f[1:]), color="k", lw=0.8, ls="--", label=f"AR({model.order}) model")
        if "log_dir" in doc:
            key = (doc["log_dir"], doc.get("log_format", "cats"))
            if key not in logs:
                logs[key] = read_log(resolve_log(key[0]), key[1])
            record = phase_noise(logs[key], channel, phase) if channel in logs[key].channels else None
            if record is not None:
                noise, rate = record
                f_src, p_src = welch(noise * scale, rate, nperseg=WELCH_SEGMENT)
                ax.semilogy(f_src[1:], p_src[1:], color="tab:orange", label=f"source x{scale:g} (Welch)")
        ax.set_title(f"{channel} {phase} ({source}; {', '.join(sensor_ids)})", fontsize=8)
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("PSD [unit^2/Hz]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    save_with_margins(fig, path, dpi=100, left_in=0.8, right_in=0.2, top_in=0.6, wspace_in=0.8, hspace_in=0.75)
    return True
