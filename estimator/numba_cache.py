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

from estimator import precision

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("estimator", "airbrake", "sim")
CACHE_ROOT = ROOT / ".numba_cache"
_configured: str | None = None
_configured_precision: str | None = None


def ensure_precision(wanted: str) -> None:
    """Before the first kernel that calls the C flight code exists: the cache directory must be
    the one of this precision (its kernels pass ts_real arrays of that width)."""
    if _configured_precision != wanted:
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
    for path in kernel_files():
        digest.update(path.relative_to(ROOT).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def configure(again: bool = False) -> str:
    """Point numba's cache at .numba_cache/<precision>-<digest of the kernel sources>; returns that
    directory. The C flight code's precision is compiled into the kernels that call it
    (estimator.c_calls), so each precision has its own directory; an older tree's directory of the
    same precision is removed. `again`: recompute it (the precision was chosen after the first call)."""
    global _configured, _configured_precision
    if _configured is not None and not again:
        return _configured
    _configured_precision = precision.requested()
    directory = CACHE_ROOT / f"{_configured_precision}-{source_digest()}"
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
    if CACHE_ROOT.is_dir():
        for old in CACHE_ROOT.iterdir():
            kept_apart = old.name.partition("-")[0] in precision.PRECISIONS and not old.name.startswith(
                f"{_configured_precision}-"
            )  # the other precision's kernels
            if old.is_dir() and old.name != directory.name and not kept_apart:
                shutil.rmtree(old, ignore_errors=True)
    _configured = str(directory)
    return _configured
