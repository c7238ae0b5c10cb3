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
import signal
import tempfile
from collections.abc import Callable, Iterator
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


def side_by_side(tasks: list) -> None:
    """Run independent zero-argument tasks (the files and figures of one result) at once: each in
    a forked child process where the machine has more than one core and fork (POSIX), else one
    after the other here. Every task runs to its end; the first one that failed raises its error
    here (a TellsimError's one line; anything else as "task failed: ..."), after all have ended.
    A child shares nothing back but its files and its exit status (and a failure's message)."""
    tasks = [t for t in tasks if t is not None]
    if not tasks:
        return
    running = TasksInChildren(tasks[1:]) if len(tasks) > 1 else None
    failure = None
    try:
        tasks[0]()
    except BaseException as exc:
        failure = exc
    if running is not None:
        running.wait(raise_failure=failure is None)
    if failure is not None:
        raise failure


def can_fork_tasks() -> bool:
    """Whether tasks can run in forked children beside this process: fork (POSIX), two cores."""
    return (os.cpu_count() or 1) >= 2 and hasattr(os, "fork")


class TasksInChildren:
    """Independent zero-argument tasks started at once, each in a forked child process, while this
    process goes on (one after the other, here and now, where can_fork_tasks() is false).
    `wait()` returns when all have ended and raises the first failure; `stop()` kills them (an
    error here: the staging directory they write into is about to go). The fork copies only the
    calling thread: start them when no other thread can hold a lock they need (an import)."""

    def __init__(self, tasks: list):
        self.children: list[tuple[int, int]] = []
        tasks = [t for t in tasks if t is not None]
        if not can_fork_tasks():
            for task in tasks:
                task()
            return
        for task in tasks:
            read_end, write_end = os.pipe()
            pid = os.fork()
            if pid == 0:  # the child: run the task, report, leave without any of the parent's clean-up
                os.close(read_end)
                status = 0
                try:
                    task()
                except BaseException as exc:  # noqa: BLE001 - every failure goes back to the parent
                    message = str(exc) if isinstance(exc, TellsimError) else f"task failed: {type(exc).__name__}: {exc}"
                    os.write(write_end, message.encode()[:4000])
                    status = 1
                os._exit(status)
            os.close(write_end)
            self.children.append((pid, read_end))

    def wait(self, raise_failure: bool = True) -> None:
        messages = []
        try:
            while self.children:
                pid, read_end = self.children[0]
                with os.fdopen(read_end, "rb") as pipe:
                    message = pipe.read().decode(errors="replace")
                _, status = os.waitpid(pid, 0)
                self.children.pop(0)
                if status != 0:
                    messages.append(message or f"task failed (exit status {status})")
        except BaseException:  # interrupted while waiting: the children go too, before the staging does
            self.stop()
            raise
        if messages and raise_failure:
            raise TellsimError(messages[0])

    def stop(self) -> None:
        for pid, read_end in self.children:
            try:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
            except (ProcessLookupError, ChildProcessError):
                pass
            try:
                os.close(read_end)
            except OSError:
                pass
        self.children = []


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
        yield staging  # what goes wrong in the caller's work goes out as itself (the staging removed)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    try:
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
    _write_rows(path, columns, slice(None), header=True)


def _write_rows(path: Path, columns: dict[str, np.ndarray], rows: slice, header: bool) -> None:
    """The CSV lines of `rows` (CSV_DIGITS significant digits, sim.csv_format: numpy.savetxt's
    bytes), after the header line if asked."""
    from sim.csv_format import csv_lines

    names = list(columns)
    table = np.column_stack([np.asarray(columns[n], dtype=float)[rows] for n in names]) if names else np.zeros((0, 0))
    with Path(path).open("wb") as out:
        if header:
            out.write((",".join(names) + "\n").encode())
        out.write(csv_lines(table, CSV_DIGITS))


def csv_in_parts(path: Path, columns: dict[str, np.ndarray], parts: int = 2) -> tuple[list, Callable[[], None]]:
    """write_columns_csv(path, columns) as `parts` tasks, each formatting one range of rows into a
    part file beside `path` (side_by_side runs them at once: formatting a 26,000-row truth table
    took 0.3 s with numpy.savetxt, 0.1 s with sim.csv_format), and the join that concatenates the
    parts into `path` afterwards, byte for byte the file write_columns_csv writes."""
    from sim.csv_format import csv_lines

    csv_lines(np.zeros((1, 1)), CSV_DIGITS)  # the formatter loaded here, once, not in each child
    path = Path(path)
    names = list(columns)
    n_rows = len(np.asarray(columns[names[0]])) if names else 0
    bounds = [round(k * n_rows / parts) for k in range(parts + 1)]
    part_paths = [path.with_name(f".{path.name}.part{k}") for k in range(parts)]

    def part_task(k: int) -> Callable[[], None]:
        return lambda: _write_rows(part_paths[k], columns, slice(bounds[k], bounds[k + 1]), header=k == 0)

    def join() -> None:
        with path.open("wb") as whole:
            for part in part_paths:
                with part.open("rb") as piece:
                    shutil.copyfileobj(piece, whole)
                part.unlink()

    return [part_task(k) for k in range(parts)], join


def read_columns_csv(path: Path) -> dict[str, np.ndarray]:
    path = Path(path)
    if not path.is_file():
        raise TellsimError(f"file not found: {path}")
    with path.open() as handle:
        names = handle.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(names)}
