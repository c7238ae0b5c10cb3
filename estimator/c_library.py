"""The flight computer's C library (estimator/c/, airbrake/c/): built with the machine's C compiler,
loaded once per process, and its state layouts read from its headers.

The C is the flight build: the code that flies on the rocket's Cortex-M4 is the code the simulation
scores. It is compiled here for the host, in double precision unless TELLSIM_FLIGHT_REAL=float (read
once, when this module loads; `--flight-precision` sets it), into .flight_code_cache/, named by a
hash of the sources, the headers and the command, so an unchanged tree is not compiled again (the
install compiles it once: sim/warm_up.py). The compiled loops call it by symbol (llvmlite resolves
the names once the library is loaded permanently: estimator.c_calls), the layout check through
ctypes.

The index layouts of the state arrays (which slot of the flight state holds what) are written once,
as enums in the headers; `enums` reads them for Python, and `load` refuses a library whose
ts_layout() disagrees with its headers.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import re
import shutil
import subprocess
from pathlib import Path

from estimator import precision
from estimator.errors import FlightCodeBuildError

ROOT = Path(__file__).resolve().parent.parent
SOURCES = (ROOT / "estimator/c/ts_kalman.c", ROOT / "estimator/c/ts_estimator.c", ROOT / "airbrake/c/ts_predict.c")
HEADERS = (
    ROOT / "estimator/c/ts_real.h",
    ROOT / "estimator/c/ts_kalman.h",
    ROOT / "estimator/c/ts_estimator.h",
    ROOT / "airbrake/c/ts_predict.h",
)
ESTIMATOR_HEADERS, PREDICT_HEADER = HEADERS[1:3], HEADERS[3]
CACHE = ROOT / ".flight_code_cache"
REAL = precision.requested()  # the host build's ts_real, read once: the library loads once
# strict C99, every warning an error, and no fused multiply-add: the same bits as the Python reference
FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off", "-fPIC", "-shared")
# ts_layout(which), in its order (estimator/c/ts_estimator.c)
LAYOUT_QUERIES = (
    "TS_N_SCALARS",
    "TS_N_BARO",
    "TS_N_CONSTANTS",
    "TS_N_PAD_SCALARS",
    "TS_N_PAD_CONSTANTS",
    "TS_MAX_STATES",
    "TS_MAX_BARO",
)

_ENUM = re.compile(r"enum\s+\w+\s*\{([^}]*)\}", re.S)
_DEFINE = re.compile(r"^#define\s+(TS_\w+)\s+(?:R\()?([0-9.]+)\)?\s*$", re.M)
_COMMENT = re.compile(r"/\*.*?\*/", re.S)
_loaded: ctypes.CDLL | None = None


def enums(*headers: Path) -> dict[str, float]:
    """Every enumerator of the headers' enums by name, with C's rules (a name counts on from the
    one before unless given `= an expression of earlier names`), and their numeric #defines (the
    sizes TS_MAX_*, the phase codes)."""
    text = _COMMENT.sub(" ", "\n".join(h.read_text() for h in headers))
    values: dict[str, float] = {name: (float(v) if "." in v else int(v)) for name, v in _DEFINE.findall(text)}
    for body in _ENUM.findall(text):
        nxt = 0
        for item in filter(None, (part.strip() for part in body.split(","))):
            name, _, expression = (p.strip() for p in item.partition("="))
            if expression:
                nxt = eval(expression, {"__builtins__": {}}, dict(values))  # the header's own names only
            values[name] = nxt
            nxt += 1
    return values


def compiler() -> str:
    """The C compiler: $CC, else cc, else gcc."""
    chosen = os.environ.get("CC")
    cc = shutil.which(chosen) if chosen else (shutil.which("cc") or shutil.which("gcc"))
    if not cc:
        where = f"CC={chosen} is not a program" if chosen else "no C compiler found"
        raise FlightCodeBuildError(
            f"tellsim's flight code is C and needs a C compiler: {where} (install gcc, e.g. apt install gcc, or set CC)"
        )
    return cc


def _command() -> list[str]:
    precision.check(REAL)
    single = ["-DTS_REAL_FLOAT"] if REAL == "float" else []
    return [compiler(), *FLAGS, *single, *(f"-I{d}" for d in sorted({h.parent for h in HEADERS}))]


def library_path() -> Path:
    """Where the host build of this tree lives (not necessarily built yet)."""
    command = _command()
    digest = hashlib.sha256(" ".join(command).encode())
    for path in (*SOURCES, *HEADERS):
        digest.update(path.read_bytes())
    return CACHE / f"libtellsim_computer-{REAL}-{digest.hexdigest()[:16]}.so"


def build() -> Path:
    """Compile the host library unless this tree's is there; returns its path."""
    target = library_path()
    if target.is_file():
        return target
    CACHE.mkdir(exist_ok=True)
    partial = target.with_name(f"{target.name}.partial-{os.getpid()}")
    command = _command()
    result = subprocess.run([*command, "-o", str(partial), *map(str, SOURCES), "-lm"], capture_output=True, text=True)
    if result.returncode != 0:
        partial.unlink(missing_ok=True)
        first = next((line for line in result.stderr.splitlines() if "error:" in line), result.stderr.strip()[:300])
        raise FlightCodeBuildError(f"tellsim's flight code does not compile: {first}")
    os.replace(partial, target)  # atomic: parallel builders (test workers) do not collide
    for old in CACHE.glob(f"libtellsim_computer-{REAL}-*.so"):
        if old != target:
            old.unlink(missing_ok=True)
    return target


def load() -> ctypes.CDLL:
    """The host library, built if needed and loaded for the compiled loops and for ctypes (once)."""
    global _loaded
    if _loaded is not None:
        return _loaded
    path = build()
    # its symbols global: the ahead-of-time kernels (sim.precompiled) that call it by name resolve
    # them when they load; the JIT's are registered with LLVM by estimator.c_calls
    lib = ctypes.CDLL(str(path), mode=os.RTLD_GLOBAL | os.RTLD_NOW)
    lib.ts_layout.restype, lib.ts_layout.argtypes = ctypes.c_long, [ctypes.c_long]
    layout = enums(*ESTIMATOR_HEADERS)
    for which, name in enumerate(LAYOUT_QUERIES):
        if lib.ts_layout(which) != layout[name]:
            raise FlightCodeBuildError(f"{path.name}: {name} is {lib.ts_layout(which)}, its header says {layout[name]}")
    if lib.ts_layout(len(LAYOUT_QUERIES)) != (4 if REAL == "float" else 8):
        raise FlightCodeBuildError(f"{path.name}: not a {REAL}-precision build")
    _loaded = lib
    return lib
