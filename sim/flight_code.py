"""Flying any team's flight computer through the C ABI of airbrake/c/tellsim_flight.h.

`tellsim fly --flight-code lib.so` (or a `.c` file, compiled here with the machine's C compiler)
flies a closed loop in which the library is the flight computer: every 1 ms step it is fed the
samples that arrived (kind, id, SI values, in time order) and stepped; after every controller
period its airbrake command is read and queued with the computation delay, as the built-in
flight computer's is (sim/loop.py).

The library runs in a child process of its own, with the whole flight: a crash (a signal), a
NaN or out-of-range command, a refused `ts_init`, a wrong ABI version or a flight that does not
return within the time limit is a failed flight with a one-line reason, never a dead parent.
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import os
import re
import shutil
import signal
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.errors import TellsimError

ABI_VERSION = 1
HEADER = Path(__file__).resolve().parent.parent / "airbrake" / "c" / "tellsim_flight.h"
CACHE = Path(__file__).resolve().parent.parent / ".flight_code_cache"
SYMBOLS = ("ts_abi_version", "ts_init", "ts_feed", "ts_step", "ts_airbrake_command", "ts_telemetry")
KIND_CODES = {"accelerometer": 1, "gyroscope": 2, "barometer": 3, "gps": 4, "magnetometer": 5}
PHASES = ("pad", "boost", "coast", "descent")
DEFAULT_TIMEOUT_S = 120.0


class _Site(ctypes.Structure):
    _fields_ = [
        ("latitude_deg", ctypes.c_double),
        ("longitude_deg", ctypes.c_double),
        ("elevation_m", ctypes.c_double),
        ("target_apogee_agl_m", ctypes.c_double),
        ("loop_rate_hz", ctypes.c_double),
        ("controller_rate_hz", ctypes.c_double),
    ]


class _Telemetry(ctypes.Structure):
    _fields_ = [
        ("height_agl_m", ctypes.c_double),
        ("vertical_speed_mps", ctypes.c_double),
        ("predicted_apogee_agl_m", ctypes.c_double),
        ("phase", ctypes.c_int),
    ]


@dataclass(frozen=True)
class FlightCode:
    """A flight-code library to fly: its shared object and the text given to ts_init."""

    library: Path
    config: str = ""
    timeout_s: float = DEFAULT_TIMEOUT_S
    source: Path | None = None  # the .c file it was built from, if any

    @property
    def name(self) -> str:
        return (self.source or self.library).stem

    @property
    def label(self) -> Path:
        """What errors name: the source the user gave, or the library."""
        return self.source or self.library


def site_of(rocket, controller_rate_hz: float) -> dict:
    """What ts_init is told about the pad and the target (the ts_site of the ABI, less the loop rate)."""
    return {
        "latitude_deg": rocket.launch.latitude_deg,
        "longitude_deg": rocket.launch.longitude_deg,
        "elevation_m": rocket.launch.elevation_m,
        "target_apogee_agl_m": rocket.target_apogee_agl_m,
        "controller_rate_hz": controller_rate_hz,
    }


def sensor_kinds_and_ids(sensors) -> tuple[list[int], list[int]]:
    """The ABI's kind code of each sensor and its id: its number among the suite's sensors of that kind."""
    kinds, ids, counts = [], [], {}
    for s in sensors:
        kind = KIND_CODES[s.spec.kind]
        kinds.append(kind)
        ids.append(counts.get(kind, 0))
        counts[kind] = counts.get(kind, 0) + 1
    return kinds, ids


def compiler() -> str:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise TellsimError("no C compiler found (install gcc, or set CC) to build flight code from source")
    return cc


DEFINE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(=[A-Za-z0-9_.+-]*)?")


def build_library(source: Path, defines: tuple[str, ...] = ()) -> Path:
    """A `.c` file compiled to a shared object in .flight_code_cache/, named by a hash of the
    source, the ABI header and the command (an unchanged file is not compiled again). `defines`
    are NAME or NAME=VALUE macros (e.g. TS_REAL_FLOAT for the examples' float build)."""
    source = Path(source)
    bad = [d for d in defines if not DEFINE.fullmatch(d)]
    if bad:
        raise TellsimError(f"--flight-code-define {bad[0]!r}: expected NAME or NAME=VALUE")
    command = [
        compiler(),
        "-std=c99",
        "-O2",
        "-Wall",
        "-Wextra",
        "-shared",
        "-fPIC",
        f"-I{HEADER.parent}",
        *(f"-D{d}" for d in defines),
    ]
    digest = hashlib.sha256(source.read_bytes() + HEADER.read_bytes() + " ".join(command).encode()).hexdigest()[:16]
    target = CACHE / f"{source.stem}-{digest}.so"
    if target.is_file():
        return target
    CACHE.mkdir(exist_ok=True)
    partial = target.with_suffix(f".partial-{os.getpid()}")
    result = subprocess.run([*command, "-o", str(partial), str(source), "-lm"], capture_output=True, text=True)
    if result.returncode != 0:
        partial.unlink(missing_ok=True)
        first = next((line for line in result.stderr.splitlines() if "error" in line), result.stderr.strip()[:200])
        raise TellsimError(f"{source}: does not compile: {first}")
    os.replace(partial, target)
    return target


def flight_code_from(
    path: Path, config: str = "", timeout_s: float = DEFAULT_TIMEOUT_S, defines: tuple[str, ...] = ()
) -> FlightCode:
    path = Path(path)
    if not path.is_file():
        raise TellsimError(f"flight code not found: {path}")
    if not (timeout_s > 0 and math.isfinite(timeout_s)):
        raise TellsimError(f"flight code time limit must be positive, got {timeout_s}")
    if defines and path.suffix != ".c":
        raise TellsimError("--flight-code-define needs the flight code's C source")
    library = build_library(path, tuple(defines)) if path.suffix == ".c" else path.resolve()
    return FlightCode(library, config, timeout_s, path.resolve() if path.suffix == ".c" else None)


def _open(code: FlightCode):
    """The library with its functions typed; a problem is a TellsimError (in the child)."""
    try:
        lib = ctypes.CDLL(str(code.library))
    except OSError as exc:
        raise TellsimError(f"{code.label}: not a loadable shared library ({exc})") from None
    missing = [name for name in SYMBOLS if not hasattr(lib, name)]
    if missing:
        raise TellsimError(
            f"{code.label}: does not implement the flight-code ABI (missing {', '.join(missing)}; see {HEADER.name})"
        )
    lib.ts_abi_version.restype = ctypes.c_int
    lib.ts_init.argtypes = [ctypes.POINTER(_Site), ctypes.c_char_p]
    lib.ts_init.restype = ctypes.c_int
    lib.ts_feed.argtypes = [ctypes.c_double, ctypes.c_int, ctypes.c_int, ctypes.POINTER(ctypes.c_double), ctypes.c_int]
    lib.ts_feed.restype = None
    lib.ts_step.argtypes = [ctypes.c_double]
    lib.ts_step.restype = None
    lib.ts_airbrake_command.restype = ctypes.c_double
    lib.ts_telemetry.argtypes = [ctypes.POINTER(_Telemetry)]
    lib.ts_telemetry.restype = None
    version = lib.ts_abi_version()
    if version != ABI_VERSION:
        raise TellsimError(f"{code.label}: ABI version {version}, tellsim speaks version {ABI_VERSION}")
    return lib


def _fly_in_child(jsbsim_root, model_name, scenario, suite, seed, code: FlightCode, site: dict, delay_s: float) -> dict:
    """The flight, in the child process: JSBSim, the sensor streams and the library."""
    from sim.loop import PLAN_HORIZON_S, REPLAN_MARGIN_S
    from sim.sensors.sampling import sensor_rng
    from sim.sensors.stream import SensorStream
    from sim.truth import CommandQueue, TruthFlight, check_flew

    lib = _open(code)
    dt = scenario.dt_s
    rate = site["controller_rate_hz"]
    period_steps = int(round(1.0 / (rate * dt)))
    c_site = _Site(
        site["latitude_deg"], site["longitude_deg"], site["elevation_m"], site["target_apogee_agl_m"], 1.0 / dt, rate
    )
    if lib.ts_init(ctypes.byref(c_site), code.config.encode()) != 0:
        raise TellsimError(f"{code.label}: ts_init refused the site and configuration {code.config!r}")
    flight = TruthFlight(jsbsim_root, model_name, scenario)
    t_first, t_last = -scenario.pad_time_s, scenario.max_time_s
    horizon = min(t_last, PLAN_HORIZON_S)
    sensors = list(suite.sensors)
    streams = [SensorStream(s, sensor_rng(seed, s.spec.id), t_first + dt, horizon) for s in sensors]
    kinds, ids = sensor_kinds_and_ids(sensors)
    channels = [[ch.name for ch in s.spec.channels] for s in sensors]
    history = int(math.ceil(max(s.spec.latency_s for s in sensors) / dt)) + 2
    samples = {s.spec.id: {name: [] for name in ["time_s", *channels[i]]} for i, s in enumerate(sensors)}
    control = {
        name: []
        for name in ("time_s", "command", "predicted_apogee_m", "state", "phase", "height_agl_m", "vertical_speed_mps")
    }
    pending = CommandQueue()
    buffer = (ctypes.c_double * 8)()
    telemetry = _Telemetry()
    while not flight.finished:
        first_row = flight.rows
        flight.advance(period_steps, pending)
        if flight.time_s > horizon - REPLAN_MARGIN_S and horizon < t_last:
            horizon = min(t_last, 2.0 * horizon)
            streams = [stream.replanned(sensor_rng(seed, s.spec.id), horizon) for s, stream in zip(sensors, streams)]
        window = flight.window(max(0, first_row - history))
        t_now = flight.time_s
        batch = []
        for i, stream in enumerate(streams):
            out = stream.emit(window, t_now)
            for k, t in enumerate(out["time_s"]):
                values = [float(out[name][k]) for name in channels[i]]
                batch.append((float(t), i, values))
                for name, v in zip(["time_s", *channels[i]], [float(t), *values]):
                    samples[sensors[i].spec.id][name].append(v)
        batch.sort(key=lambda item: item[0])
        step_times = window.columns["time_s"][-(flight.rows - first_row) :]
        j = 0
        for t_step in step_times:
            while j < len(batch) and batch[j][0] <= t_step + 1e-9:
                t, i, values = batch[j]
                for k, v in enumerate(values):
                    buffer[k] = v
                lib.ts_feed(t, kinds[i], ids[i], buffer, len(values))
                j += 1
            lib.ts_step(float(t_step))
        command = float(lib.ts_airbrake_command())
        if not math.isfinite(command) or not 0.0 <= command <= 1.0:
            raise TellsimError(
                f"{code.label}: ts_airbrake_command returned {command!r} at t = {t_now:.3f} s "
                "(must be a number within 0..1)"
            )
        lib.ts_telemetry(ctypes.byref(telemetry))
        pending.append((t_now + delay_s, command))
        for name, value in (
            ("time_s", t_now),
            ("command", command),
            ("predicted_apogee_m", telemetry.predicted_apogee_agl_m),
            ("state", -1),  # no tellsim controller state: the library's phase is beside it
            ("phase", telemetry.phase),
            ("height_agl_m", telemetry.height_agl_m),
            ("vertical_speed_mps", telemetry.vertical_speed_mps),
        ):
            control[name].append(float(value))
    record = check_flew(flight.record())
    return {
        "columns": {k: np.asarray(record.columns[k]) for k in record.columns},
        "events": dict(record.events),
        "dt_s": record.dt_s,
        "control": {k: np.asarray(v, dtype=float) for k, v in control.items()},
        "samples": {sid: {k: np.asarray(v) for k, v in cols.items()} for sid, cols in samples.items()},
    }


def _child(write_fd: int, args) -> None:
    """The forked child: fly, send the pickled outcome, and leave without Python's exit handlers."""
    import faulthandler
    import pickle

    faulthandler.disable()  # a crash of the library is reported by the parent, not dumped here
    try:
        outcome = ("ok", _fly_in_child(*args))
    except TellsimError as exc:
        outcome = ("error", str(exc))
    except BaseException as exc:  # noqa: BLE001 - a bug on tellsim's side in the child: said, not swallowed
        outcome = ("error", f"the flight-code flight failed: {type(exc).__name__}: {exc}")
    try:
        with os.fdopen(write_fd, "wb") as out:
            out.write(pickle.dumps(outcome, protocol=pickle.HIGHEST_PROTOCOL))
    finally:
        os._exit(0)


def _read_outcome(read_fd: int, pid: int, code: FlightCode):
    """The child's pickled outcome, or the reason there is none (a signal, the time limit)."""
    import pickle
    import select
    import time

    deadline = time.monotonic() + code.timeout_s
    chunks = []
    with os.fdopen(read_fd, "rb", buffering=0) as pipe:
        while True:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([pipe], [], [], left)[0]:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                raise TellsimError(
                    f"{code.label}: the flight did not finish within {code.timeout_s:g} s "
                    "(a flight-code call that never returns?)"
                )
            chunk = pipe.read(1 << 20)
            if not chunk:
                break
            chunks.append(chunk)
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        raise TellsimError(f"{code.label}: the flight code crashed (signal {signal.Signals(os.WTERMSIG(status)).name})")
    if not chunks:
        raise TellsimError(f"{code.label}: the flight code ended the process (exit status {os.WEXITSTATUS(status)})")
    return pickle.loads(b"".join(chunks))


def fly_flight_code(
    jsbsim_root, model_name: str, scenario, suite, seed: int, code: FlightCode, site: dict, delay_s: float
):
    """One closed-loop flight with `code` as the flight computer, in a forked child process (a
    plain fork: it works inside daemonic pool and Dask workers, which may not use multiprocessing
    children); a LoopResult."""
    from sim.loop import LoopResult
    from sim.truth import TruthRecord

    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read_fd)
        _child(write_fd, (jsbsim_root, model_name, scenario, suite, seed, code, site, delay_s))
    os.close(write_fd)
    status, payload = _read_outcome(read_fd, pid, code)
    if status == "error":
        raise TellsimError(payload)
    record = TruthRecord(payload["columns"], payload["events"], payload["dt_s"])
    return LoopResult(record, None, payload["control"], payload["samples"])
