"""Where numba keeps the compiled kernels: a directory named after the kernels' source.

numba caches each compiled function on disk and checks only the file that defines it. A kernel
that calls kernels of other files (sim.sensor_feed._period_kernel calls the sensor, estimator and
pad kernels; numba compiles them into it) is reused from its cache after one of those files
changed, running the old code: a silent wrong answer after an edit or a `git pull`. So the cache
directory is keyed by a hash of every kernel file of the project (every .py under estimator/,
airbrake/ and sim/ that uses numba): any change to any of them compiles afresh, into
.numba_cache/<hash> at the repository root. Older directories there are removed.

Each of the three packages calls `configure()` on import, before any of its kernels exists.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("estimator", "airbrake", "sim")
CACHE_ROOT = ROOT / ".numba_cache"
_configured: str | None = None
_configured_precision: str | None = None


def ensure_precision(precision: str) -> None:
    """Before the first kernel that calls the C flight code exists: the cache directory must be
    the one of this precision (its kernels pass ts_real arrays of that width)."""
    if _configured_precision != precision:
        configure(again=True)


def kernel_files() -> list[Path]:
    """The project's source files that define or call numba kernels, and the C flight code's
    headers (their enums are the state layouts, compiled into the kernels as constants; the C
    functions themselves are linked by name when a kernel loads, so a change to a .c file needs no
    new kernels)."""
    files = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            if b"numba" in path.read_bytes():
                files.append(path)
        files.extend(sorted((ROOT / package / "c").glob("*.h")))
    return files


def source_digest() -> str:
    digest = hashlib.sha256()
    # the C flight code's precision is compiled into the kernels that call it (estimator.c_calls)
    digest.update(os.environ.get("TELLSIM_FLIGHT_REAL", "double").encode())
    for path in kernel_files():
        digest.update(path.relative_to(ROOT).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def configure(again: bool = False) -> str:
    """Point numba's cache at .numba_cache/<digest of the kernel sources>; returns that directory.
    `again`: recompute it (the flight code's precision was chosen after the first call)."""
    global _configured
    if _configured is not None and not again:
        return _configured
    directory = CACHE_ROOT / source_digest()
    global _configured_precision
    _configured_precision = os.environ.get("TELLSIM_FLIGHT_REAL", "double")
    if os.environ.get("NUMBA_CACHE_DIR") not in (None, "", str(directory)) and not os.environ.get(
        "TELLSIM_NUMBA_CACHE_SET"
    ):
        _configured = os.environ["NUMBA_CACHE_DIR"]  # the user chose a cache: theirs to manage
        return _configured
    os.environ["NUMBA_CACHE_DIR"] = str(directory)  # worker processes inherit it
    os.environ["TELLSIM_NUMBA_CACHE_SET"] = "1"
    config = sys.modules.get("numba.core.config")  # numba reads the variable when it loads;
    if config is not None:  # if it already has, tell it (importing numba
        config.CACHE_DIR = str(directory)  # here would cost every command 0.5 s)
    if CACHE_ROOT.is_dir():  # older trees' kernels go; the other precision's stay (one each)
        for old in CACHE_ROOT.iterdir():
            if old.is_dir() and old.name != directory.name and old.name not in _keep():
                shutil.rmtree(old, ignore_errors=True)
        _remember(directory.name)
    _configured = str(directory)
    return _configured


def _keep() -> set[str]:
    """The cache directories of this tree in each precision (.numba_cache/current)."""
    try:
        return set((CACHE_ROOT / "current").read_text().split())
    except OSError:
        return set()


def _remember(name: str) -> None:
    precision = os.environ.get("TELLSIM_FLIGHT_REAL", "double")
    lines = {}
    try:
        for line in (CACHE_ROOT / "current").read_text().splitlines():
            key, _, value = line.partition(" ")
            lines[key] = value
    except OSError:
        pass
    lines[precision] = name
    try:
        (CACHE_ROOT / "current").write_text("".join(f"{k} {v}\n" for k, v in lines.items()))
    except OSError:
        pass
