"""Campaign report plots: the points histogram and the apogee error against each dispersed parameter."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sim.campaign import numeric  # noqa: E402

PARAMETERS = (
    "wind_speed_mps",
    "wind_from_deg",
    "impulse_scale",
    "burn_time_scale",
    "mass_scale",
    "drag_scale",
    "rail_elevation_deg",
    "ground_temperature_k",
    "lapse_rate_k_per_m",
    "turbulence",
)


def plot_campaign(rows: list[dict], path: Path, title: str) -> None:
    ok = [r for r in rows if r["status"] == "ok"]
    points = numeric(ok, "points")
    error = numeric(ok, "apogee_error_m")
    lost = numeric(ok, "points_lost_to_estimation")
    fig = plt.figure(figsize=(15, 11))
    fig.suptitle(title, fontsize=11)
    ax = fig.add_subplot(3, 4, 1)
    ax.hist(points, bins=30, color="tab:blue")
    for q, style in ((5, ":"), (50, "--")):
        ax.axvline(np.nanpercentile(points, q), color="k", ls=style, lw=0.8, label=f"{q}th percentile")
    ax.axvline(np.nanmean(points), color="tab:red", lw=0.8, label="mean")
    ax.set_xlabel("points")
    ax.set_ylabel("flights")
    ax.legend(fontsize=7)
    ax = fig.add_subplot(3, 4, 2)
    if np.isfinite(lost).any():
        ax.hist(lost[np.isfinite(lost)], bins=30, color="tab:orange")
        ax.set_xlabel("points lost to estimation (oracle - closed)")
    else:
        ax.text(0.5, 0.5, "no oracle twins", ha="center", transform=ax.transAxes)
    for k, name in enumerate(PARAMETERS):
        ax = fig.add_subplot(3, 4, k + 3)
        ax.plot(numeric(ok, name), error, ".", ms=3)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_xlabel(name, fontsize=8)
        ax.set_ylabel("apogee - target [m]", fontsize=8)
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
