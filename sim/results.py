"""Writing a flight's results so that a failure never leaves a half-written output directory.

Files are written into a hidden staging directory beside the destination and moved into place
only when every one of them has been written; on any error the staging directory is removed and
the destination is left as it was.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import numpy as np

from sim.errors import TellsimError


@contextmanager
def staged_output(out_dir: Path) -> Iterator[Path]:
    """Yield a staging directory; on success its files replace those of the same name in out_dir."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise TellsimError(f"output path exists and is not a directory: {out_dir}")
    parent = out_dir.resolve().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.partial-", dir=parent))
    except OSError as exc:
        raise TellsimError(f"cannot write to {parent}: {exc.strerror}") from None
    try:
        yield staging
        out_dir.mkdir(parents=True, exist_ok=True)
        for path in sorted(staging.rglob("*")):
            target = out_dir / path.relative_to(staging)
            if path.is_dir():
                target.mkdir(parents=True, exist_ok=True)
            else:
                target.parent.mkdir(parents=True, exist_ok=True)
                os.replace(path, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def write_json(path: Path, data: dict) -> None:
    def default(value):
        if isinstance(value, (np.floating, np.integer)):
            return value.item()
        raise TypeError(f"not JSON serialisable: {type(value).__name__}")

    Path(path).write_text(json.dumps(data, indent=2, default=default, allow_nan=False) + "\n")


def write_columns_csv(path: Path, columns: dict[str, np.ndarray]) -> None:
    """CSV with a header of column names (units in the names) and one row per sample."""
    names = list(columns)
    table = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    np.savetxt(path, table, delimiter=",", header=",".join(names), comments="", fmt="%.9g")


def read_columns_csv(path: Path) -> dict[str, np.ndarray]:
    path = Path(path)
    if not path.is_file():
        raise TellsimError(f"file not found: {path}")
    with path.open() as handle:
        names = handle.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(names)}
