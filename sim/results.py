"""Writing a flight's results so that a failure never leaves a half-written output directory.

Files are written into a hidden staging directory beside the destination; only when every one of
them has been written does the staging directory take the destination's place, whole: a result
directory holds one run, never the leftovers of an earlier run in another mode. On any error (or
an interruption) the staging directory is removed and the destination is left as it was. A
destination holding anything but an earlier flight's results (a campaign, a user's files) is
refused, so nothing already written is lost.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from sim.errors import TellsimError

# what a `tellsim fly` result directory may hold (an earlier run is replaced whole)
FLY_RESULT_NAMES = frozenset(
    {
        "summary.json",
        "truth.csv",
        "altimeter.csv",
        "descent.csv",
        "estimate.csv",
        "control.csv",
        "sensors",
        "flight.png",
        "ground_track.png",
        "closed_loop.png",
        "estimate.png",
        "flight.tlog",
        "flight_code.png",
    }
)


@contextmanager
def staged_output(out_dir: Path, one_run: frozenset[str] | None = None) -> Iterator[Path]:
    """Yield a staging directory; on success its files move into out_dir. With `one_run` (the
    names a result directory of that command may hold, e.g. FLY_RESULT_NAMES) the staging
    directory replaces out_dir whole instead, and an out_dir holding other names is refused."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise TellsimError(f"output path exists and is not a directory: {out_dir}")
    if one_run is not None and out_dir.is_dir():
        foreign = sorted(p.name for p in out_dir.iterdir() if p.name not in one_run)
        if foreign:
            raise TellsimError(
                f"{out_dir} holds files that are not a flight's results ({', '.join(foreign[:3])}"
                f"{', ...' if len(foreign) > 3 else ''}); give --out an empty or a new directory"
            )
    parent = out_dir.resolve().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name[:40]}.partial-", dir=parent))
    except OSError as exc:
        raise TellsimError(f"cannot write to {parent}: {exc.strerror}") from None
    old = None
    try:
        yield staging
        if one_run is None:
            out_dir.mkdir(parents=True, exist_ok=True)
            for path in sorted(staging.rglob("*")):
                target = out_dir / path.relative_to(staging)
                if path.is_dir():
                    target.mkdir(parents=True, exist_ok=True)
                else:
                    target.parent.mkdir(parents=True, exist_ok=True)
                    os.replace(path, target)
        else:
            if out_dir.is_dir():
                old = Path(tempfile.mkdtemp(prefix=f".{out_dir.name[:40]}.old-", dir=parent))
                os.replace(out_dir, old / "run")
            os.replace(staging, out_dir)
    except OSError as exc:
        if old is not None and (old / "run").is_dir() and not out_dir.exists():
            os.replace(old / "run", out_dir)  # put the earlier run back
        raise TellsimError(f"cannot write {out_dir}: {exc.strerror or exc}") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


def write_json(path: Path, data: dict) -> None:
    """JSON of a summary; a number that is not finite (a figure the flight could not give, NaN)
    is written as null: JSON has no NaN."""

    def default(value):
        if isinstance(value, (np.floating, np.integer)):
            return value.item()
        raise TypeError(f"not JSON serialisable: {type(value).__name__}")

    Path(path).write_text(json.dumps(_finite_or_null(data), indent=2, default=default, allow_nan=False) + "\n")


def _finite_or_null(value):
    if isinstance(value, dict):
        return {k: _finite_or_null(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_null(v) for v in value]
    if isinstance(value, (float, np.floating)) and not np.isfinite(value):
        return None
    return value


CSV_DIGITS = 9  # significant digits of the CSVs (`fly --csv-digits`; 17 reads back every bit)


def write_columns_csv(path: Path, columns: dict[str, np.ndarray]) -> None:
    """CSV with a header of column names (units in the names) and one row per sample, each number
    with CSV_DIGITS significant digits."""
    names = list(columns)
    table = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    np.savetxt(path, table, delimiter=",", header=",".join(names), comments="", fmt=f"%.{CSV_DIGITS}g")


def read_columns_csv(path: Path) -> dict[str, np.ndarray]:
    path = Path(path)
    if not path.is_file():
        raise TellsimError(f"file not found: {path}")
    with path.open() as handle:
        names = handle.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(names)}
