"""Where numba keeps the compiled kernels, and when it compiles them again.

numba caches each compiled function on disk and checks only the file that defines it. A kernel
that calls kernels of other files (sim.sensor_feed_kernels.period_kernel calls the sensor, estimator and
pad kernels; numba compiles them into it) would be reused from its cache after one of those files
changed, running the old code: a silent wrong answer after an edit or a `git pull`. So numba is
given a locator of its own (estimator.numba_locator, by NUMBA_CACHE_LOCATOR_CLASSES) whose source
stamp is the digest of the kernel's file and of every file it imports, transitively
(estimator.kernel_sources): an edit compiles again the kernels that depend on the edited file, and
only those. The kernels live in .numba_cache/<precision>/ at the repository root, one directory per
precision of the C flight code; other directories there (older trees' layouts) are removed.

Each of the three packages calls `configure()` on import, before any of its kernels exists.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

from estimator import precision

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("estimator", "airbrake", "sim")
CACHE_ROOT = ROOT / ".numba_cache"
LOCATOR = "estimator.numba_locator.DependencyStampLocator"
PRECOMPILED_DIRECTORY = "precompiled"  # sim.precompiled's builds, beside the precisions' kernels
EXPM_DIRECTORY = "expm"  # estimator.expm_cache's results
_configured: str | None = None
_configured_precision: str | None = None


def ensure_precision(wanted: str) -> None:
    """Before the first kernel that calls the C flight code exists: the cache directory must be
    the one of this precision (its kernels pass ts_real arrays of that width)."""
    if _configured_precision != wanted:
        configure(again=True)


def kernel_files() -> list[Path]:
    """The project's source files that define or call numba kernels (the stamps' subjects)."""
    return [
        path for package in PACKAGES for path in sorted((ROOT / package).rglob("*.py")) if b"numba" in path.read_bytes()
    ]


def configure(again: bool = False) -> str:
    """Point numba's cache at .numba_cache/<precision> with tellsim's locator; returns that
    directory. The C flight code's precision is compiled into the kernels that call it
    (estimator.c_calls), so each precision has its own directory. `again`: recompute it (the
    precision was chosen after the first call)."""
    global _configured, _configured_precision
    if _configured is not None and not again:
        return _configured
    _configured_precision = precision.requested()
    directory = CACHE_ROOT / _configured_precision
    os.environ["NUMBA_CACHE_LOCATOR_CLASSES"] = LOCATOR  # worker processes inherit the variables
    config = sys.modules.get("numba.core.config")  # numba reads them when it loads; if it already
    if config is not None:  # has, tell it (importing numba here would cost every command 0.5 s)
        config.CACHE_LOCATOR_CLASSES = LOCATOR
    if os.environ.get("NUMBA_CACHE_DIR") not in (None, "", str(directory)) and not os.environ.get(
        "TELLSIM_NUMBA_CACHE_SET"
    ):
        _configured = os.environ["NUMBA_CACHE_DIR"]  # the user chose a cache: theirs to manage
        return _configured
    os.environ["NUMBA_CACHE_DIR"] = str(directory)
    os.environ["TELLSIM_NUMBA_CACHE_SET"] = "1"
    if config is not None:
        config.CACHE_DIR = str(directory)
    if CACHE_ROOT.is_dir():
        for old in CACHE_ROOT.iterdir():
            if old.is_dir() and old.name not in (*precision.PRECISIONS, PRECOMPILED_DIRECTORY, EXPM_DIRECTORY):
                shutil.rmtree(old, ignore_errors=True)
    _configured = str(directory)
    return _configured
