"""Plots of a truth flight that a team looks at after each run (PNG, matplotlib's Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

from estimator.constants import G0_MPS2 as G0

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sim.truth import TruthRecord  # noqa: E402

EVENT_STYLE = {
    "rail_exit_time_s": ("rail exit", "tab:gray"),
    "burnout_time_s": ("burnout", "tab:red"),
    "apogee_time_s": ("apogee", "tab:green"),
}


MAX_LINE_POINTS = 5000  # a line of a 1 kHz record drawn at most this dense: a figure is ~1400 px wide


def every_nth(n_points: int, max_points: int = MAX_LINE_POINTS) -> slice:
    """The stride that draws a record of n_points with at most about max_points: the figure looks
    the same (several points per pixel column) and legend placement and layout, which scan every
    drawn vertex, cost a fraction (1.2 s of a 1 kHz closed-loop flight's plots)."""
    return slice(None, None, max(1, -(-n_points // max_points)))


def save_with_margins(
    fig, path: Path, dpi: int, left_in=0.85, right_in=0.25, top_in=0.6, bottom_in=0.6, wspace_in=0.9, hspace_in=0.45
) -> None:
    """Save a figure of a regular grid of axes with margins and gaps fixed in inches, then close it.
    Instead of tight_layout, which draws the whole figure once more to measure its labels (0.2-0.4 s
    of each of `fly`'s figures): these figures' labels are known, so their room is too. Gaps are
    between the axes' frames: wspace_in holds the right column's tick labels and y label."""
    (rows, cols) = fig.axes[0].get_subplotspec().get_gridspec().get_geometry()
    width_in, height_in = fig.get_size_inches()
    axes_w = (width_in - left_in - right_in - (cols - 1) * wspace_in) / cols
    axes_h = (height_in - top_in - bottom_in - (rows - 1) * hspace_in) / rows
    fig.subplots_adjust(
        left=left_in / width_in,
        right=1 - right_in / width_in,
        bottom=bottom_in / height_in,
        top=1 - top_in / height_in,
        wspace=wspace_in / axes_w,
        hspace=hspace_in / axes_h,
    )
    # PNG at zlib level 3, not 6: 0.06 s to encode a flight overview, not 0.10 s, and 8 % larger
    fig.savefig(path, dpi=dpi, pil_kwargs={"compress_level": 3})
    plt.close(fig)


def _mark_events(ax, events: dict, with_labels: bool) -> None:
    for key, (label, colour) in EVENT_STYLE.items():
        if key in events:
            ax.axvline(events[key], color=colour, lw=0.8, ls="--", label=label if with_labels else None)


def plot_truth_overview(record: TruthRecord, path: Path, title: str, target_agl_m: float, official=None) -> None:
    """`official`: the flight's sim.official_altimeter.OfficialReading, drawn beside the truth."""
    c, ev = record.columns, record.events
    flying = np.flatnonzero(c["time_s"] >= -0.2)[every_nth(int(np.count_nonzero(c["time_s"] >= -0.2)))]
    t = c["time_s"][flying]
    col = {k: v[flying] for k, v in c.items()}
    fig, axes = plt.subplots(3, 2, figsize=(13, 10.5), sharex=True)
    fig.suptitle(title, fontsize=12)

    ax = axes[0, 0]
    ax.plot(t, col["altitude_agl_m"], label="altitude above pad (geometric)")
    if official is not None:
        a = official.samples
        shown = a["time_s"] >= -0.2
        ax.plot(
            a["time_s"][shown],
            a["altitude_agl_m"][shown],
            color="tab:orange",
            lw=0.9,
            label=f"official altimeter ({official.product})",
        )
        ax.plot(official.apogee_time_s, official.apogee_agl_m, "o", color="tab:orange")
        ax.annotate(
            f"official {official.apogee_agl_m:.1f} m",
            (official.apogee_time_s, official.apogee_agl_m),
            textcoords="offset points",
            xytext=(-120, -60),
            arrowprops=dict(arrowstyle="-", lw=0.5),
        )
    ax.axhline(target_agl_m, color="k", lw=0.8, ls=":", label=f"target {target_agl_m:.0f} m")
    i = record.apogee_index
    ax.plot(c["time_s"][i], c["altitude_agl_m"][i], "o", color="tab:green")
    ax.annotate(
        f"apogee {c['altitude_agl_m'][i]:.1f} m",
        (c["time_s"][i], c["altitude_agl_m"][i]),
        textcoords="offset points",
        xytext=(-120, -30),
        arrowprops=dict(arrowstyle="-", lw=0.5),
    )
    ax.set_ylabel("altitude AGL [m]")

    ax = axes[0, 1]
    ax.plot(t, -col["v_down_mps"], label="vertical speed")
    ax.plot(t, col["airspeed_mps"], lw=0.8, label="airspeed")
    ax.set_ylabel("speed [m/s]")

    ax = axes[1, 0]
    ax.plot(t, col["specific_force_x_mps2"] / G0, label="specific force, body x (accelerometer)")
    ax.plot(
        t,
        np.hypot(col["specific_force_y_mps2"], col["specific_force_z_mps2"]) / G0,
        lw=0.8,
        label="specific force, lateral",
    )
    ax.set_ylabel("specific force [g]")

    ax = axes[1, 1]
    ax.plot(t, col["mach"], label="Mach")
    ax.set_ylabel("Mach [-]")
    ax2 = ax.twinx()
    ax2.plot(t, col["dynamic_pressure_pa"] / 1000.0, color="tab:orange", lw=0.8)
    ax2.set_ylabel("dynamic pressure [kPa]", color="tab:orange")

    ax = axes[2, 0]
    ax.plot(t, col["pitch_from_vertical_deg"], label="body axis from vertical")
    ax.plot(t, col["angle_of_attack_deg"], lw=0.8, label="total angle of attack")
    ax.set_ylabel("angle [deg]")
    ax.set_xlabel("time since ignition [s]")

    ax = axes[2, 1]
    ax.plot(t, col["airbrake_cmd"], ls="--", label="command")
    ax.plot(t, col["airbrake_pos"], label="position")
    ax.set_ylim(-0.05, 1.05)
    ax.set_ylabel("airbrake deployment [-]")
    ax.set_xlabel("time since ignition [s]")

    for k, ax in enumerate(axes.flat):
        _mark_events(ax, ev, with_labels=(k == 0))
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    save_with_margins(fig, path, dpi=110, right_in=0.8, wspace_in=0.95, hspace_in=0.3)


def plot_ground_track(record: TruthRecord, path: Path, title: str, descent=None) -> None:
    """The climb (and, with a sim.descent.Descent, the descent to the landing point) from above
    and from the side."""
    c = record.columns
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 5.5))
    fig.suptitle(title, fontsize=12)
    ax1.plot(c["east_m"], c["north_m"], label="climb")
    ax1.plot(0, 0, "k^", label="pad")
    i = record.apogee_index
    ax1.plot(c["east_m"][i], c["north_m"][i], "o", color="tab:green", label="apogee")
    if descent is not None:
        d = descent.columns
        ax1.plot(d["east_m"], d["north_m"], color="tab:orange", lw=1.0, label="descent")
        ax1.plot(
            descent.landing_east_m,
            descent.landing_north_m,
            "X",
            color="tab:red",
            ms=9,
            label=f"landing, {descent.drift_m:.0f} m from the pad",
        )
        downrange_d = np.hypot(d["north_m"], d["east_m"])
        ax2.plot(downrange_d, d["altitude_agl_m"], color="tab:orange", lw=1.0)
        ax2.plot(np.hypot(descent.landing_north_m, descent.landing_east_m), 0.0, "X", color="tab:red", ms=9)
    wn, we = c["wind_north_mps"][0], c["wind_east_mps"][0]
    if np.hypot(wn, we) > 0.1:
        span = max(np.ptp(c["east_m"]), np.ptp(c["north_m"]), 50.0)
        scale = 0.15 * span / np.hypot(wn, we)
        ax1.annotate("", xy=(we * scale, wn * scale), xytext=(0, 0), arrowprops=dict(arrowstyle="->", color="tab:blue"))
        ax1.text(we * scale, wn * scale, f" wind {np.hypot(wn, we):.1f} m/s (surface)", color="tab:blue", fontsize=8)
    ax1.set_xlabel("east of pad [m]")
    ax1.set_ylabel("north of pad [m]")
    ax1.set_aspect("equal", adjustable="datalim")
    ax1.set_title("ground track")
    ax1.grid(True, alpha=0.3)
    ax1.legend(fontsize=8)
    downrange = np.hypot(c["north_m"], c["east_m"])
    ax2.plot(downrange, c["altitude_agl_m"])
    ax2.plot(downrange[i], c["altitude_agl_m"][i], "o", color="tab:green")
    ax2.set_xlabel("distance from pad [m]")
    ax2.set_ylabel("altitude AGL [m]")
    ax2.set_title("side view")
    ax2.grid(True, alpha=0.3)
    save_with_margins(fig, path, dpi=110, top_in=0.75, wspace_in=0.95)
