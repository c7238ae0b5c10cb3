"""Plots of an estimate against truth, and of the estimator comparison."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sim.estimation import PRECISION_M, EstimateRecord  # noqa: E402
from sim.plots import _mark_events, every_nth, save_with_margins  # noqa: E402
from sim.truth import TruthRecord  # noqa: E402


def plot_estimate(est: EstimateRecord, record: TruthRecord, path: Path, title: str) -> None:
    c = est.columns
    t = c["time_s"]
    flying = t >= -0.2
    truth_h = np.interp(t, record.columns["time_s"], record.columns["altitude_agl_m"])
    truth_v = np.interp(t, record.columns["time_s"], -record.columns["v_down_mps"])
    fig, axes = plt.subplots(3, 1, figsize=(11, 10), sharex=True)
    fig.suptitle(title, fontsize=11)
    ax = axes[0]
    ax.plot(t[flying], truth_h[flying], color="k", lw=1.0, label="truth (CG height above pad)")
    ax.plot(t[flying], c["h_m"][flying], color="tab:blue", lw=0.8, ls="--", label="estimate")
    ax.set_ylabel("altitude [m]")
    for ax, err, var, unit, bound in (
        (axes[1], c["h_m"] - truth_h, c["h_var"], "m", PRECISION_M),
        (axes[2], c["v_mps"] - truth_v, c["v_var"], "m/s", None),
    ):
        sigma = np.sqrt(np.maximum(var, 0.0))
        ax.fill_between(
            t[flying], -2 * sigma[flying], 2 * sigma[flying], color="tab:blue", alpha=0.2, label="estimated 2 sigma"
        )
        ax.plot(t[flying], err[flying], color="tab:red", lw=0.6, label="estimate - truth")
        if bound is not None:
            ax.axhline(bound, color="k", ls=":", lw=0.8, label=f"+-{bound:g} m requirement")
            ax.axhline(-bound, color="k", ls=":", lw=0.8)
        after = flying & (t > record.events["burnout_time_s"])
        span = np.nanmax(np.abs(err[after])) if after.any() else 1.0
        ax.set_ylim(-max(3 * span, 0.5), max(3 * span, 0.5))
        ax.set_ylabel(f"error [{unit}]")
    axes[1].set_title("altitude error (y range: 3x the largest error after burnout)", fontsize=9)
    axes[2].set_title("vertical speed error", fontsize=9)
    axes[2].set_xlabel("time since ignition [s]")
    for k, ax in enumerate(axes):
        _mark_events(ax, record.events, with_labels=(k == 0))
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_comparison(rows: list[dict], path: Path, title: str) -> None:
    """Altitude RMS error after burnout per estimator and scenario (log scale), and flops per step."""
    estimators = list(dict.fromkeys(r["estimator"] for r in rows))
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    grid = np.full((len(estimators), len(scenarios)), np.nan)
    for r in rows:
        grid[estimators.index(r["estimator"]), scenarios.index(r["scenario"])] = r["alt_rms_error_m"]
    flops = [next(r["flops_per_step"] for r in rows if r["estimator"] == e) for e in estimators]
    fig, (ax1, ax2) = plt.subplots(
        1, 2, figsize=(15, 0.45 * len(estimators) + 3.5), gridspec_kw={"width_ratios": [4, 1]}
    )
    fig.suptitle(title, fontsize=11)
    shown = np.log10(np.clip(grid, 1e-2, 1e3))
    im = ax1.imshow(shown, aspect="auto", cmap="RdYlGn_r", vmin=-1, vmax=1.5)
    for i in range(len(estimators)):
        for j in range(len(scenarios)):
            if np.isfinite(grid[i, j]):
                ax1.text(j, i, f"{grid[i, j]:.2g}", ha="center", va="center", fontsize=7)
    ax1.set_xticks(range(len(scenarios)), scenarios, rotation=60, ha="right", fontsize=8)
    ax1.set_yticks(range(len(estimators)), estimators, fontsize=8)
    ax1.set_title("altitude RMS error from burnout to apogee [m]", fontsize=9)
    fig.colorbar(im, ax=ax1, label="log10 RMS error [m]", shrink=0.8)
    ax2.barh(range(len(estimators)), flops, color="tab:blue")
    ax2.axvline(5000, color="tab:red", ls="--", label="budget 5000")
    ax2.set_yticks(range(len(estimators)), [])
    ax2.invert_yaxis()
    ax2.set_xscale("log")
    ax2.set_title("flops per 1 ms step (mean)", fontsize=9)
    ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_offset_experiment(rows: list[dict], path: Path) -> None:
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name in dict.fromkeys(r["estimator"] for r in rows):
        mine = [r for r in rows if r["estimator"] == name]
        x = [r["offset_factor"] for r in mine]
        ax.plot(x, [r["mean_error_m"] for r in mine], "o-", label=f"{name}: mean")
        ax.plot(x, [r["median_error_m"] for r in mine], "s--", label=f"{name}: median")
    ax.set_xlabel("accelerometer offset [x 0.1 m/s^2]")
    ax.set_ylabel("altitude error over the flight [m]")
    ax.set_yscale("log")
    ax.set_title("thesis 4.1: accelerometer offset, point mass vs offset model", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_log_estimate(est: EstimateRecord, log, path: Path, title: str) -> None:
    c = est.columns
    t = c["time_s"]
    end = est.events.get("apogee_time_s", t[-1]) + 5.0
    keep = t <= end
    fig, axes = plt.subplots(3, 1, figsize=(11, 9.5), sharex=True)
    fig.suptitle(title, fontsize=11)
    axes[0].plot(t[keep], c["h_m"][keep], label="tellsim estimate")
    if log.log_height is not None:
        tl, hl = log.log_height
        axes[0].plot(tl[tl <= end], hl[tl <= end], ls="--", label="flight computer's own estimate")
        axes[1].plot(tl[tl <= end], np.interp(tl[tl <= end], t, c["h_m"]) - hl[tl <= end], color="tab:red")
        axes[1].set_ylabel("tellsim - log [m]")
    axes[0].set_ylabel("altitude above pad [m]")
    axes[2].plot(t[keep], c["v_mps"][keep], label="tellsim estimate")
    if log.log_velocity is not None:
        tv, vv = log.log_velocity
        axes[2].plot(tv[tv <= end], vv[tv <= end], ls="--", label="flight computer's own estimate")
    axes[2].set_ylabel("vertical speed [m/s]")
    axes[2].set_xlabel("time [s] (log's clock)")
    for key, colour in (("launch_time_s", "tab:gray"), ("burnout_time_s", "tab:red"), ("apogee_time_s", "tab:green")):
        if key in est.events:
            for ax in axes:
                ax.axvline(est.events[key], color=colour, ls=":", lw=0.8)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8) if ax.get_legend_handles_labels()[0] else None
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_closed_loop(
    results: dict, mode: str, path: Path, title: str, target_m: float, scoring: str = "official"
) -> None:
    """Altitude (truth, the official altimeter's samples, the estimate), the predicted apogee on
    the scoring's scale against the target and the result, the brakes, the estimate's error."""
    from airbrake.aim import official_reading_m

    main = results[mode]
    c = main.record.columns
    t = c["time_s"]
    fly_mask = np.flatnonzero(t >= -0.2)
    fly_mask = fly_mask[every_nth(len(fly_mask))]
    official = main.official
    fig, axes = plt.subplots(4, 1, figsize=(11, 13), sharex=True)
    fig.suptitle(title, fontsize=11)
    ax = axes[0]
    ax.plot(t[fly_mask], c["altitude_agl_m"][fly_mask], color="k", label=f"truth, geometric ({mode})")
    if official is not None:
        a = official.samples
        shown = a["time_s"] >= -0.2
        ax.plot(
            a["time_s"][shown],
            a["altitude_agl_m"][shown],
            color="tab:orange",
            lw=0.9,
            label=f"official altimeter ({official.product}): {official.apogee_agl_m:.1f} m",
        )
    if "unbraked" in results:
        u = results["unbraked"].record.columns
        k = every_nth(len(u["time_s"]))
        ax.plot(u["time_s"][k], u["altitude_agl_m"][k], color="tab:gray", ls=":", label="unbraked, geometric")
    if main.estimate is not None:
        e = main.estimate.columns
        k = every_nth(len(e["time_s"]))
        ax.plot(
            e["time_s"][k], e["h_m"][k], color="tab:blue", ls="--", lw=0.8, label="estimate (flight computer's frame)"
        )
    ax.axhline(target_m, color="tab:green", lw=0.8, label=f"target {target_m:.0f} m ({scoring} apogee)")
    ax.set_ylabel("altitude AGL [m]")
    ax = axes[1]
    ctl = main.control
    on_official = scoring == "official" and official is not None and main.air is not None and all(np.isfinite(main.air))
    if len(ctl.get("time_s", [])):
        ok = np.isfinite(ctl["predicted_apogee_m"])
        predicted = ctl["predicted_apogee_m"][ok]
        if on_official:
            predicted = official_reading_m(predicted, *main.air)
        ax.plot(
            ctl["time_s"][ok],
            predicted,
            color="tab:blue",
            label="predicted apogee" + (", as the official altimeter will read it" if on_official else ""),
        )
    ax.axhline(target_m, color="tab:green", lw=0.8, label="target")
    result = official.apogee_agl_m if on_official else float(np.max(c["altitude_agl_m"]))
    ax.axhline(result, color="k", ls="--", lw=0.8, label="official reading" if on_official else "true apogee")
    ax.set_ylim(target_m - 150, target_m + 300)
    ax.set_ylabel(f"apogee, {'official reading' if on_official else 'geometric'} [m]")
    ax = axes[2]
    ax.plot(t[fly_mask], c["airbrake_cmd"][fly_mask], ls="--", label="command (at the actuator)")
    ax.plot(t[fly_mask], c["airbrake_pos"][fly_mask], label="position")
    ax.set_ylim(-0.05, 1.05)
    ax.set_ylabel("airbrake deployment [-]")
    ax = axes[3]
    if main.estimate is not None:
        e = main.estimate.columns
        err = e["h_m"] - np.interp(e["time_s"], t, c["altitude_agl_m"])
        sigma = np.sqrt(np.maximum(e["h_var"], 0.0))
        k = every_nth(len(e["time_s"]))
        ax.fill_between(e["time_s"][k], -2 * sigma[k], 2 * sigma[k], alpha=0.2, label="estimated 2 sigma")
        ax.plot(e["time_s"][k], err[k], color="tab:red", lw=0.6, label="estimate - truth")
        after = e["time_s"] > main.record.events.get("burnout_time_s", 0)
        span = np.max(np.abs(err[after])) if after.any() else 1.0
        ax.set_ylim(-3 * span - 0.5, 3 * span + 0.5)
    ax.set_ylabel("altitude error [m]")
    ax.set_xlabel("time since ignition [s]")
    for k, ax in enumerate(axes):
        _mark_events(ax, main.record.events, with_labels=(k == 0))
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    save_with_margins(fig, path, dpi=100, top_in=0.5, hspace_in=0.15)
