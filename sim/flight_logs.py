"""Readers of real flight-computer logs into what the estimators take: sensors, samples and the
log's own estimate to compare with.

- `cats`: the CATS flight computer export (Hedy, EuRoC 2025): baro.csv (ts, id, T deg C, P Pa),
  imu.csv (ts, id, Ax, Ay, Az m/s^2, Gx, Gy, Gz deg/s), flightInfo.csv (ts, height, velocity,
  acceleration: the computer's own estimate). The IMU's axes are mapped to body axes (x out of the
  nose) from the pad: the axis that carries gravity on the pad, signed so that it reads +1 g, is
  body x; the other two follow right-handed.
- `csv`: any CSV with a header and a column mapping, e.g.
  `time=t,pressure=p_hpa:hpa,accel=acc_g:g,height=alt_m` (accel is the axial specific force;
  height, if given, is the log's own estimate).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from estimator.constants import G0_MPS2 as G0
from estimator.samples import SensorInfo
from sim.errors import TellsimError

UNITS = {
    "pressure": {"pa": 1.0, "hpa": 100.0, "mbar": 100.0, "kpa": 1000.0},
    "accel": {"mps2": 1.0, "g": G0},
    "height": {"m": 1.0, "ft": 0.3048},
    "time": {"s": 1.0, "ms": 1e-3},
}


@dataclass(frozen=True)
class FlightLog:
    name: str
    sensors: list[SensorInfo]
    samples: dict[str, dict[str, np.ndarray]]  # sensor id -> columns (time_s + channels, SI)
    step_times_s: np.ndarray  # the log's own loop times
    log_height: tuple[np.ndarray, np.ndarray] | None  # (time_s, height_m): the computer's estimate
    log_velocity: tuple[np.ndarray, np.ndarray] | None


def _header_line(path: Path, prefix: str) -> int:
    """Index of the line that starts with `prefix` (AltOS writes comments, then `#version,...`)."""
    with path.open(encoding="utf-8", errors="replace") as handle:
        for i, line in enumerate(handle):
            if line.startswith(prefix):
                return i
    raise TellsimError(f"{path}: no header line starting with {prefix!r} (an AltOS CSV export?)")


def _read_csv(path: Path, header_prefix: str | None = None) -> np.ndarray:
    import warnings

    if not path.is_file():
        raise TellsimError(f"flight log file not found: {path}")
    if path.stat().st_size == 0:
        raise TellsimError(f"{path}: the file is empty")
    skip = _header_line(path, header_prefix) if header_prefix else 0
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy warns on an empty or headless file
            data = np.genfromtxt(path, delimiter=",", names=True, dtype=None, encoding="utf-8", skip_header=skip)
    except (ValueError, UnicodeDecodeError, IndexError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise TellsimError(f"{path}: not a readable CSV ({first}); a truncated or damaged file?") from None
    if data.dtype.names is None or data.size < 10:
        raise TellsimError(f"{path}: needs a header line and at least 10 rows")
    return np.atleast_1d(data)


def increasing_times(t: np.ndarray, path: Path, column: str) -> np.ndarray:
    """The rows to keep of a log's time column: time must not run backwards (one rule for every
    format); a repeated stamp (AltOS exports repeat them) keeps its first row only."""
    finite = np.isfinite(t)
    step = np.diff(t[finite])
    if np.any(step < 0):
        k = int(np.flatnonzero(step < 0)[0])
        raise TellsimError(
            f"{path}: time column {column!r} runs backwards ({t[finite][k]:g} s, then {t[finite][k + 1]:g} s)"
        )
    keep = finite.copy()
    keep[np.flatnonzero(finite)[1:][step == 0]] = False
    if keep.sum() < 10:
        raise TellsimError(f"{path}: fewer than 10 rows with distinct times")
    return keep


def _col(data: np.ndarray, name: str, path: Path) -> np.ndarray:
    if name not in data.dtype.names:
        raise TellsimError(f"{path}: column {name!r} missing (have {', '.join(data.dtype.names)})")
    values = data[name].astype(float)
    return values


def body_axes_from_pad(pad_mean: np.ndarray) -> np.ndarray:
    """3x3 matrix M with body = M @ sensor: the gravity-carrying axis, signed to read +1 g, is x."""
    k = int(np.argmax(np.abs(pad_mean)))
    s = 1.0 if pad_mean[k] > 0 else -1.0
    e = np.eye(3)
    if s > 0:
        rows = (e[k], e[(k + 1) % 3], e[(k + 2) % 3])
    else:
        rows = (-e[k], e[(k + 2) % 3], e[(k + 1) % 3])
    return np.array(rows)


def read_cats(log_dir: Path) -> FlightLog:
    log_dir = Path(log_dir)
    baro = _read_csv(log_dir / "baro.csv")
    imu = _read_csv(log_dir / "imu.csv")
    info = _read_csv(log_dir / "flightInfo.csv")
    keep_b = increasing_times(_col(baro, "ts", log_dir / "baro.csv"), log_dir / "baro.csv", "ts")
    keep_i = increasing_times(_col(imu, "ts", log_dir / "imu.csv"), log_dir / "imu.csv", "ts")
    baro, imu = baro[keep_b], imu[keep_i]
    t_b = _col(baro, "ts", log_dir / "baro.csv")
    t_i = _col(imu, "ts", log_dir / "imu.csv")
    acc = np.column_stack([_col(imu, f"A{a}", log_dir / "imu.csv") for a in "xyz"])
    gyr = np.radians(np.column_stack([_col(imu, f"G{a}", log_dir / "imu.csv") for a in "xyz"]))
    _check_sees_gravity(acc[t_i < min(0.0, t_i[0] + 0.5)], log_dir / "imu.csv")
    pad = t_i < min(0.0, t_i[0] + 0.5)
    if pad.sum() < 5:
        raise TellsimError(f"{log_dir}: the log has no pad segment (t < 0) to find the rocket's axis")
    M = body_axes_from_pad(acc[pad].mean(axis=0))
    acc, gyr = acc @ M.T, gyr @ M.T
    samples = {
        "baro": {
            "time_s": t_b,
            "pressure_pa": _col(baro, "P", log_dir / "baro.csv"),
            "temperature_k": _col(baro, "T", log_dir / "baro.csv") + 273.15,
        },
        "imu_accel": {"time_s": t_i, **{f"accel_{a}_mps2": acc[:, j] for j, a in enumerate("xyz")}},
        "imu_gyro": {"time_s": t_i, **{f"gyro_{a}_rad_s": gyr[:, j] for j, a in enumerate("xyz")}},
    }
    rate = 1.0 / float(np.median(np.diff(t_i)))
    sensors = [
        SensorInfo("imu_accel", "accelerometer", rate),
        SensorInfo("imu_gyro", "gyroscope", rate),
        SensorInfo("baro", "barometer", 1.0 / float(np.median(np.diff(t_b)))),
    ]
    t_info = _col(info, "ts", log_dir / "flightInfo.csv")
    return FlightLog(
        f"cats:{log_dir.name}",
        sensors,
        samples,
        np.unique(np.concatenate([t_b, t_i])),
        (t_info, _col(info, "height", log_dir / "flightInfo.csv")),
        (t_info, _col(info, "velocity", log_dir / "flightInfo.csv")),
    )


def _check_sees_gravity(pad_accel: np.ndarray, path: Path) -> None:
    """On the pad an accelerometer reads +1 g along the rocket; one that reads about zero has had
    gravity removed (AltOS's `acceleration` column), and the estimators cannot align on it."""
    if len(pad_accel) == 0:
        return
    mean = np.atleast_2d(pad_accel).mean(axis=0) if np.ndim(pad_accel) > 1 else np.array([np.mean(pad_accel)])
    magnitude = float(np.linalg.norm(mean))
    if not magnitude > 0.5 * G0:
        raise TellsimError(
            f"{path}: the accelerometer reads {magnitude:.2f} m/s^2 on the pad, not 1 g: is gravity "
            "removed from it? (map it as accel=COLUMN:UNIT:gravity_removed)"
        )


def parse_mapping(text: str) -> dict[str, tuple[str, str]]:
    """`time=t,pressure=p:hpa,accel=a:g,height=h` -> {role: (column, unit)} for estimate-log."""
    return parse_column_mapping(text, UNITS, ("time", "pressure"))


def parse_column_mapping(
    text: str, units: dict[str, dict[str, float]], required: tuple[str, ...]
) -> dict[str, tuple[str, str]]:
    """`ROLE=COLUMN[:UNIT],...` -> {role: (column, unit)}, roles and units from `units`. An
    accelerometer column without gravity (AltOS's `acceleration`) is `accel=a:mps2:gravity_removed`
    (its unit then reads `mps2+g`: gravity is added back where the reader needs it)."""
    out = {}
    for item in text.split(","):
        role, sep, rest = item.partition("=")
        role = role.strip()
        if not sep or role not in units:
            raise TellsimError(f"column mapping {item!r}: expected ROLE=COLUMN[:UNIT], roles {', '.join(units)}")
        column, _, unit = rest.partition(":")
        unit, _, flag = unit.partition(":")
        unit = unit.strip().lower() or next(iter(units[role]))
        if unit not in units[role]:
            raise TellsimError(f"column mapping {item!r}: unit for {role} must be one of {', '.join(units[role])}")
        flag = flag.strip().lower()
        if flag and not (role == "accel" and flag == "gravity_removed"):
            raise TellsimError(f"column mapping {item!r}: the only flag is accel=COLUMN:UNIT:gravity_removed")
        out[role] = (column.strip(), unit + ("+g" if flag else ""))
    for needed in required:
        if needed not in out:
            raise TellsimError(f"column mapping needs {needed}=COLUMN (got {text!r})")
    return out


# The column mappings of the logs the compare-log readers know (sim/log_compare.py), as estimate-log reads
# them: the RRC3's CSV export (pressure in hPa) and AltosUI's (pressure in Pa, acceleration without gravity).
FORMAT_MAPPINGS = {
    "rrc3": ("time=time,pressure=pressure:hpa,height=altitude", None),
    "altos": ("time=time,pressure=pressure:pa,accel=acceleration:mps2:gravity_removed,height=height", "#version"),
}


def read_format(path: Path, log_format: str) -> FlightLog:
    """A log of a known product (FORMAT_MAPPINGS) read through its column mapping."""
    mapping, header = FORMAT_MAPPINGS[log_format]
    return read_generic_csv(path, parse_mapping(mapping), header)


def read_generic_csv(path: Path, mapping: dict[str, tuple[str, str]], header_prefix: str | None = None) -> FlightLog:
    path = Path(path)
    data = _read_csv(path, header_prefix)

    def get(role):
        column, unit = mapping[role]
        gravity = unit.endswith("+g")
        values = _col(data, column, path) * UNITS[role][unit.removesuffix("+g")]
        return values + G0 if gravity else values

    good = increasing_times(get("time"), path, mapping["time"][0])
    t = get("time")
    pressure = get("pressure")[good]
    if not np.any(np.isfinite(pressure) & (pressure > 0)):
        raise TellsimError(f"{path}: column {mapping['pressure'][0]!r} holds no valid pressure")
    rate = 1.0 / float(np.median(np.diff(t[good])))
    samples = {
        "baro": {"time_s": t[good], "pressure_pa": pressure, "temperature_k": np.full(good.sum(), 288.15)}
    }  # no sensor: see --ground-temperature
    sensors = [SensorInfo("baro", "barometer", rate)]
    if "accel" in mapping:
        a = get("accel")[good]
        tg = t[good]
        _check_sees_gravity(a[(tg < 0.0) if np.any(tg < 0.0) else slice(0, 10)], path)
        samples["accel"] = {"time_s": t[good], "accel_x_mps2": a, "accel_y_mps2": 0 * a, "accel_z_mps2": 0 * a}
        sensors.append(SensorInfo("accel", "accelerometer", rate))
    height = None
    if "height" in mapping:
        h = get("height")[good]
        # loggers write garbage at events (the RRC3 at drogue: 10700 m, -2490 m): drop jumps > 500 m
        jump = np.concatenate([[False], np.abs(np.diff(h)) > 500.0])
        bad = np.cumsum(jump) > 0
        height = (t[good][~bad], h[~bad])
    return FlightLog(f"csv:{path.name}", sensors, samples, t[good], height, None)
