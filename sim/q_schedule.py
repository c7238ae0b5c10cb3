"""A time-varying process noise Q from truth flights: the thesis's section 3.2.4 made a tool.

The thesis's recipe: differentiate the true acceleration, take its magnitude, low-pass filter it,
and use that as the system noise. Here, in the units the estimators use:

    j(t)    = d a_up / dt                     true vertical jerk [m/s^3] (a_up from -v_down)
    J(t)    = lowpass(|j|)                    2nd-order Butterworth, 2 Hz, forward-backward
    q_c(t)  = J(t)^2 tau + q_floor            jerk density [(m/s^3)^2/Hz]

q_c = J^2 tau is the density of a random walk whose increments over the filter's horizon tau
match a deterministic jerk J held for tau (variance (J tau)^2 = q_c tau). tau = 0.1 s (ten
barometer samples); q_floor keeps Q positive definite where the truth is smooth. The envelope
(maximum) over the given flights is taken, so one schedule covers their spread, on a 20 ms grid
of time since ignition.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.signal import butter, sosfiltfilt

from sim.truth import TruthRecord

TAU_S = 0.1
Q_FLOOR = 1.0
GRID_S = 0.02
CUTOFF_HZ = 2.0


@dataclass(frozen=True)
class QSchedule:
    time_s: tuple[float, ...]
    jerk: tuple[float, ...]


def jerk_density(record: TruthRecord) -> tuple[np.ndarray, np.ndarray]:
    c = record.columns
    t = c["time_s"]
    a_up = np.gradient(-c["v_down_mps"], t)
    j = np.abs(np.gradient(a_up, t))
    sos = butter(2, CUTOFF_HZ, fs=1.0 / record.dt_s, output="sos")
    smooth = np.maximum(sosfiltfilt(sos, j), 0.0)
    return t, smooth**2 * TAU_S + Q_FLOOR


def q_schedule(records: list[TruthRecord]) -> QSchedule:
    end = min(r.events["apogee_time_s"] for r in records)
    grid = np.arange(0.0, end + GRID_S / 2, GRID_S)
    envelope = np.max([np.interp(grid, *jerk_density(r)) for r in records], axis=0)
    return QSchedule(tuple(float(x) for x in grid), tuple(float(x) for x in envelope))


def q_schedule_toml(schedule: QSchedule, source: str) -> str:
    lines = [
        "# Estimator configuration: a time-varying jerk density (Q schedule) from truth flights,",
        "# written by `tellsim q-schedule` (sim/q_schedule.py, the thesis's section 3.2.4).",
        f"# Source: {source}. Use with: tellsim fly --mode open --estimator-config THIS_FILE",
        "",
        "[q_schedule]",
        "time_s = [" + ", ".join(f"{t:.3f}" for t in schedule.time_s) + "]",
        "jerk = [" + ", ".join(f"{q:.4g}" for q in schedule.jerk) + "]",
        "",
    ]
    return "\n".join(lines)


def plot_q_schedule(schedule: QSchedule, records: list[TruthRecord], path: Path, labels=None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.5))
    for k, r in enumerate(records):
        t, q = jerk_density(r)
        keep = (t >= 0) & (t <= schedule.time_s[-1])
        ax.semilogy(t[keep], q[keep], lw=0.6, alpha=0.7, label=labels[k] if labels else None)
    ax.semilogy(schedule.time_s, schedule.jerk, color="k", lw=1.5, label="schedule (envelope)")
    ax.set_xlabel("time since ignition [s]")
    ax.set_ylabel("jerk density q_c [(m/s^3)^2/Hz]")
    ax.set_title("process noise from truth: lowpass(|d a/dt|)^2 tau + floor", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
