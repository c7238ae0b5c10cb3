"""A simulated flight against a real flight's log: altitude and vertical speed over the ascent.

A log's height is either **barometric** (a COTS altimeter or a flight computer converting pressure,
compared with the simulated official altimeter's reading, sim/official_altimeter.py) or
**geometric** (GNSS, compared with the simulated geometric height). The comparison:

- the simulation is read at the log's sample times, over the ascent (lift-off to the log's apogee);
- RMS of the height difference, as logged and with the best time shift tau (the simulation
  read at t - tau; log clocks often start at a detection, not at ignition): tau minimises the
  RMS over -3..3 s (0.01 s grid, then a parabola through the best three);
- apogee and apogee time of each; burnout: the simulation's event, and for a log with an
  acceleration column the first time after its peak that it falls below zero.

Log readers (`read_height_log`): `csv` (a column mapping `time=COL[:s|ms],height=COL[:m|ft],
velocity=COL[:mps|fps],accel=COL[:mps2|g]`, header names as written), `rrc3` (the RRC3's CSV
export: time, altitude, velocity), `altos` and `altos_gps` (AltosUI's CSV export of a TeleMetrum,
TeleMega or EasyMini: a `#version,serial,...` header, time from boost with repeated stamps, `height`
m AGL, `baro_speed`, `acceleration` with gravity removed; the GPS `altitude` (m MSL, the second
column of that name) where `locked`, less its pad value), `gnss_ft_msl` (the Juno III COTS GNSS: time,
ALT ft MSL, VERTV ft/s; times out of order are sorted). Rows with a blank cell in a mapped column are skipped
(NDRT's log holds two time bases side by side); an RRC3 writes garbage at events, so height jumps
of more than 500 m between samples end the trace there.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.errors import TellsimError
from sim.flight_logs import UNITS, parse_column_mapping

FT_M = UNITS["height"]["ft"]
LOG_UNITS = {
    "time": UNITS["time"],
    "height": UNITS["height"],
    "velocity": {"mps": 1.0, "fps": FT_M},
    "accel": UNITS["accel"],
}
LOG_FORMATS = ("csv", "rrc3", "altos", "altos_gps", "gnss_ft_msl")
HEIGHT_KINDS = ("barometric", "geometric")
MAX_SHIFT_S = 3.0
EVENT_JUMP_M = 500.0


@dataclass(frozen=True)
class HeightLog:
    """A logged height trace, SI, times from the log's own zero."""

    name: str
    time_s: np.ndarray
    height_agl_m: np.ndarray
    vertical_speed_mps: np.ndarray | None = None
    accel_mps2: np.ndarray | None = None


def _read_table(path: Path, header_prefix: str | None = None) -> tuple[list[str], list[list[str]]]:
    """Header and rows; `#` lines are comments, except a header that starts with `header_prefix`
    (AltOS writes `#version,serial,...`). A name that repeats gets `_2` (AltOS: GPS `altitude`)."""
    path = Path(path)
    if not path.is_file():
        raise TellsimError(f"flight log file not found: {path}")
    header = None
    rows = []
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            for row in csv.reader(handle):
                if not row:
                    continue
                first = row[0].lstrip()
                if header_prefix is not None and header is None and first.startswith(header_prefix):
                    header = [first[1:]] + row[1:]
                elif not first.startswith("#"):
                    rows.append(row)
    except UnicodeDecodeError:
        raise TellsimError(f"{path}: not a text (UTF-8) file") from None
    if header is None:
        if header_prefix is not None:
            raise TellsimError(f"{path}: no header line starting with {header_prefix!r} (an AltOS CSV export?)")
        header, rows = (rows[0], rows[1:]) if rows else ([], [])
    if len(rows) < 10:
        raise TellsimError(f"{path}: needs a header line and at least 10 rows")
    names, seen = [], {}
    for h in (h.strip() for h in header):
        seen[h] = seen.get(h, 0) + 1
        names.append(h if seen[h] == 1 else f"{h}_{seen[h]}")
    return names, rows


def _columns(path: Path, wanted: dict[str, str], header_prefix: str | None = None) -> dict[str, np.ndarray]:
    """The named columns (role -> header) as floats, rows with any of them blank dropped."""
    header, rows = _read_table(path, header_prefix)
    index = {}
    for role, name in wanted.items():
        if name not in header:
            raise TellsimError(f"{path}: no column {name!r} (columns: {', '.join(header)})")
        index[role] = header.index(name)
    out = {role: [] for role in wanted}
    for line, row in enumerate(rows, start=2):
        cells = [row[i].strip() if i < len(row) else "" for i in index.values()]
        if any(c == "" for c in cells):
            continue
        try:
            values = [float(c) for c in cells]
        except ValueError:
            raise TellsimError(f"{path}: line {line}: not a number in {dict(zip(wanted, cells))}") from None
        for role, value in zip(wanted, values):
            out[role].append(value)
    arrays = {role: np.asarray(v) for role, v in out.items()}
    if len(arrays["time"]) < 10:
        raise TellsimError(f"{path}: fewer than 10 rows with every mapped column")
    return arrays


def _until_event_garbage(columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    h = columns["height"]
    jumps = np.flatnonzero(np.abs(np.diff(h)) > EVENT_JUMP_M)
    if len(jumps):
        keep = slice(0, int(jumps[0]) + 1)
        columns = {k: v[keep] for k, v in columns.items()}
    return columns


def parse_log_mapping(text: str) -> dict[str, tuple[str, str]]:
    """`time=ts,height=alt:ft` -> {role: (header, unit)}; time and height are required (the
    parser estimate-log uses, with this module's roles and units)."""
    return parse_column_mapping(text, LOG_UNITS, ("time", "height"))


def read_height_log(path: Path, log_format: str, mapping: str | None = None) -> HeightLog:
    path = Path(path)
    if log_format == "csv":
        if not mapping:
            raise TellsimError('a csv log needs its column mapping, e.g. columns = "time=ts,height=alt_m"')
        roles = parse_log_mapping(mapping)
        columns = _columns(path, {role: column for role, (column, _) in roles.items()})
        # an acceleration "with gravity removed" is what the burnout rule reads: kinematic, as logged
        columns = {role: v * LOG_UNITS[role][roles[role][1].removesuffix("+g")] for role, v in columns.items()}
    elif log_format == "rrc3":
        columns = _columns(path, {"time": "time", "height": "altitude", "velocity": "velocity"})
    elif log_format == "altos":
        columns = _columns(
            path,
            {"time": "time", "height": "height", "velocity": "baro_speed", "accel": "acceleration"},
            header_prefix="#version",
        )
    elif log_format == "altos_gps":
        columns = _columns(path, {"time": "time", "height": "altitude_2", "locked": "locked"}, header_prefix="#version")
        fixed = columns.pop("locked") > 0.5
        columns = {k: v[fixed] for k, v in columns.items()}
        if len(columns["time"]) < 10:
            raise TellsimError(f"{path}: fewer than 10 rows with a GPS lock")
        pad = columns["time"] <= 0.0
        columns["height"] = columns["height"] - float(
            np.median(columns["height"][pad] if np.any(pad) else columns["height"][:5])
        )
    elif log_format == "gnss_ft_msl":
        columns = _columns(path, {"time": "time", "height": "ALT", "velocity": "VERTV"})
        columns = {k: v * (FT_M if k != "time" else 1.0) for k, v in columns.items()}
        pad = columns["time"] <= 0.0
        ground = float(np.median(columns["height"][pad])) if np.any(pad) else float(columns["height"][0])
        columns["height"] = columns["height"] - ground
    else:
        raise TellsimError(f"log format must be one of {', '.join(LOG_FORMATS)}; got {log_format!r}")
    order = np.argsort(columns["time"], kind="stable")
    columns = {k: v[order] for k, v in columns.items()}
    unique = np.concatenate([[True], np.diff(columns["time"]) > 0])
    columns = _until_event_garbage({k: v[unique] for k, v in columns.items()})
    if not np.all(np.isfinite(columns["height"])):
        raise TellsimError(f"{path}: the height column holds NaN or infinite values")
    return HeightLog(path.name, columns["time"], columns["height"], columns.get("velocity"), columns.get("accel"))


def vertical_speed(time_s: np.ndarray, height_m: np.ndarray, window_s: float = 0.5) -> np.ndarray:
    """dh/dt by a least-squares line through the k samples either side of each one (k from the
    window and the median sample interval; fewer at the ends, the window kept symmetric, so that
    the slope of a parabola is its derivative at the sample itself)."""
    n = len(time_s)
    k = max(1, int(round(0.5 * window_s / float(np.median(np.diff(time_s))))))
    out = np.full(n, np.nan)
    for i in range(n):
        j = min(k, i, n - 1 - i)
        if j == 0:
            continue
        t, h = time_s[i - j : i + j + 1], height_m[i - j : i + j + 1]
        tc = t - t.mean()
        out[i] = float(np.dot(tc, h - h.mean()) / np.dot(tc, tc))
    return out


def _rms(sim_t, sim_h, log_t, log_h, shift_s):
    return float(np.sqrt(np.mean((np.interp(log_t - shift_s, sim_t, sim_h) - log_h) ** 2)))


def best_time_shift(sim_t, sim_h, log_t, log_h) -> tuple[float, float]:
    """(tau, RMS at tau): the shift minimising the RMS (module docstring)."""
    grid = np.arange(-MAX_SHIFT_S, MAX_SHIFT_S + 1e-9, 0.01)
    rms = np.array([_rms(sim_t, sim_h, log_t, log_h, s) for s in grid])
    i = int(np.clip(np.argmin(rms), 1, len(grid) - 2))
    y0, y1, y2 = rms[i - 1 : i + 2]
    curvature = y0 - 2 * y1 + y2
    tau = grid[i] + (0.5 * 0.01 * (y0 - y2) / curvature if curvature > 0 else 0.0)
    return float(tau), _rms(sim_t, sim_h, log_t, log_h, tau)


def log_burnout_time_s(log: HeightLog) -> float | None:
    if log.accel_mps2 is None:
        return None
    peak = int(np.argmax(log.accel_mps2))
    below = np.flatnonzero(log.accel_mps2[peak:] < 0.0)
    return float(log.time_s[peak + below[0]]) if len(below) else None


def compare_with_log(sim_t, sim_h, sim_vz, log: HeightLog, burnout_sim_s: float | None) -> dict:
    """The comparison's figures (module docstring); sim_* is the trace of the log's kind."""
    apogee_i = int(np.argmax(log.height_agl_m))
    ascent = (log.time_s >= 0.0) & (log.time_s <= log.time_s[apogee_i])
    if ascent.sum() < 10:
        raise TellsimError(f"{log.name}: fewer than 10 samples between lift-off (t = 0) and apogee")
    log_t, log_h = log.time_s[ascent], log.height_agl_m[ascent]
    tau, rms_shifted = best_time_shift(sim_t, sim_h, log_t, log_h)
    sim_apogee_i = int(np.argmax(sim_h))
    log_vz = (
        log.vertical_speed_mps if log.vertical_speed_mps is not None else vertical_speed(log.time_s, log.height_agl_m)
    )
    vz_diff = np.interp(log_t, sim_t, sim_vz) - log_vz[ascent]
    return {
        "log_apogee_agl_m": float(log.height_agl_m[apogee_i]),
        "log_apogee_time_s": float(log.time_s[apogee_i]),
        "sim_apogee_agl_m": float(sim_h[sim_apogee_i]),
        "sim_apogee_time_s": float(sim_t[sim_apogee_i]),
        "apogee_error_m": float(sim_h[sim_apogee_i] - log.height_agl_m[apogee_i]),
        "apogee_error_percent": float(100.0 * (sim_h[sim_apogee_i] / log.height_agl_m[apogee_i] - 1.0)),
        "ascent_height_rms_m": _rms(sim_t, sim_h, log_t, log_h, 0.0),
        "best_time_shift_s": tau,
        "ascent_height_rms_shifted_m": rms_shifted,
        "ascent_vertical_speed_rms_mps": float(np.sqrt(np.nanmean(vz_diff**2))),
        "sim_burnout_time_s": burnout_sim_s,
        "log_burnout_time_s": log_burnout_time_s(log),
        "ascent_samples": int(ascent.sum()),
    }


def plot_comparison(sim_t, sim_h, sim_vz, log: HeightLog, result: dict, path: Path, title: str, kind: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    end = result["log_apogee_time_s"] + 5.0
    in_log = log.time_s <= end
    lt, lh = log.time_s[in_log], log.height_agl_m[in_log]
    log_vz = (
        log.vertical_speed_mps if log.vertical_speed_mps is not None else vertical_speed(log.time_s, log.height_agl_m)
    )[in_log]
    tau = result["best_time_shift_s"]
    sim_label = "tellsim, official altimeter" if kind == "barometric" else "tellsim, geometric"
    fig, axes = plt.subplots(2, 2, figsize=(13, 8), sharex=True, gridspec_kw={"height_ratios": [3, 1.4]})
    (ah, av), (dh, dv) = axes
    ah.plot(lt, lh, color="k", lw=1.6, label=f"log ({log.name})")
    ah.plot(sim_t[sim_t <= end], sim_h[sim_t <= end], color="tab:blue", lw=1.3, label=sim_label)
    ah.plot(
        sim_t[sim_t <= end] + tau,
        sim_h[sim_t <= end],
        color="tab:blue",
        lw=0.9,
        ls="--",
        label=f"tellsim shifted {tau:+.2f} s",
    )
    ah.plot([result["log_apogee_time_s"]], [result["log_apogee_agl_m"]], "ko")
    ah.plot([result["sim_apogee_time_s"]], [result["sim_apogee_agl_m"]], "o", color="tab:blue")
    ah.annotate(
        f"log {result['log_apogee_agl_m']:.1f} m\ntellsim {result['sim_apogee_agl_m']:.1f} m "
        f"({result['apogee_error_percent']:+.2f} %)",
        (result["log_apogee_time_s"], result["log_apogee_agl_m"]),
        xytext=(-40, -170),
        textcoords="offset points",
        arrowprops=dict(arrowstyle="-", lw=0.6),
    )
    ah.set_ylabel(f"{kind} altitude AGL [m]")
    ah.legend(loc="lower right")
    av.plot(
        lt,
        log_vz,
        color="k",
        lw=1.2,
        label="log" + ("" if log.vertical_speed_mps is not None else " (d/dt of its height, 0.5 s fit)"),
    )
    av.plot(sim_t[sim_t <= end], sim_vz[sim_t <= end], color="tab:blue", lw=1.2, label="tellsim")
    shown = sim_vz[sim_t <= end]
    av.set_ylim(min(-40.0, float(np.nanmin(shown)) - 20.0), 1.3 * float(np.nanmax(shown)))  # the log's
    av.set_ylabel("vertical speed [m/s]")  # transonic pressure jumps run off the axis
    av.legend(loc="upper right")
    dh.plot(lt, np.interp(lt, sim_t, sim_h) - lh, color="tab:red", lw=1.0, label="as logged")
    dh.plot(lt, np.interp(lt - tau, sim_t, sim_h) - lh, color="tab:red", lw=0.8, ls="--", label=f"shifted {tau:+.2f} s")
    dh.axhline(0.0, color="0.5", lw=0.6)
    dh.set_ylabel("tellsim - log [m]")
    dh.set_xlabel("time [s] (the log's clock)")
    dh.legend(loc="lower left", fontsize=8)
    dv.plot(lt, np.interp(lt, sim_t, sim_vz) - log_vz, color="tab:red", lw=1.0)
    dv.axhline(0.0, color="0.5", lw=0.6)
    dv.set_ylim(-100.0, 100.0)
    dv.set_ylabel("tellsim - log [m/s]")
    dv.set_xlabel("time [s] (the log's clock)")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
        for _name, t_event, style in (
            ("burnout", result["sim_burnout_time_s"], "tab:blue"),
            ("log burnout", result["log_burnout_time_s"], "k"),
        ):
            if t_event is not None and math.isfinite(t_event):
                ax.axvline(t_event, color=style, lw=0.6, ls=":")
    fig.suptitle(
        f"{title}\nascent RMS {result['ascent_height_rms_m']:.1f} m as logged, "
        f"{result['ascent_height_rms_shifted_m']:.1f} m shifted {tau:+.2f} s; "
        f"vertical speed RMS {result['ascent_vertical_speed_rms_mps']:.1f} m/s"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
