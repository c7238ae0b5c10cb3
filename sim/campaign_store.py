"""A campaign's directory: what makes `tellsim score` unable to report a wrong result.

- **One writer.** An exclusive lock (lockf) on DIR/.tellsim-campaign.lock for as long as the
  campaign runs; a second `score` on the same directory is refused at once.
- **One configuration.** DIR/campaign.json holds the campaign's effective configuration (every
  option that changes a flight, and a SHA-256 of each input file's bytes) and its hash. `--resume`
  with a different configuration is refused, naming the first option that differs; only the
  number of flights and the workers may change.
- **Whole rows.** Each row is appended, flushed and fsync'ed before the next flight's; a last
  line without its newline (a full disk, a kill mid-write) is cut off on resume and that flight
  is flown again. Any other malformed row is an error naming its line. A finished campaign
  rewrites the rows in flight order (sort_rows), so the file does not depend on which worker
  finished first.
- **Whole reports.** summary.json and report.md are written to a temporary file and renamed.
- **One command per directory.** A directory holding another command's results (a `fly`'s
  truth.csv or summary.json) is refused, so nothing already written is overwritten.
"""

from __future__ import annotations

import csv
import errno
import fcntl
import hashlib
import io
import json
import os
import tempfile
from pathlib import Path

from sim.errors import TellsimError

MANIFEST = "campaign.json"
LOCK = ".tellsim-campaign.lock"
FLIGHTS = "flights.csv"
MAY_DIFFER_ON_RESUME = ("runs", "workers")
FLY_RESULTS = ("truth.csv", "estimate.csv", "control.csv", "altimeter.csv")


def file_digest(path: str | Path | None) -> str | None:
    """SHA-256 of a file's bytes (None for no file)."""
    if path is None:
        return None
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise TellsimError(f"cannot read {path}: {exc.strerror}") from None


def configuration_hash(configuration: dict) -> str:
    return hashlib.sha256(json.dumps(configuration, sort_keys=True).encode()).hexdigest()[:16]


def write_atomically(path: Path, text: str) -> None:
    """`text` into `path` whole or not at all: a temporary file beside it, fsync'ed, renamed."""
    path = Path(path)
    try:
        handle, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(handle, "w") as out:
                out.write(text)
                out.flush()
                os.fsync(out.fileno())
            os.replace(name, path)
        except BaseException:
            Path(name).unlink(missing_ok=True)
            raise
    except OSError as exc:
        raise TellsimError(f"cannot write {path}: {exc.strerror or exc}") from None


class CampaignDirectory:
    """The output directory of one campaign, locked while open (use as a context manager)."""

    def __init__(self, out: Path, configuration: dict, resume: bool):
        self.out = Path(out)
        self.configuration = configuration
        self.resume = resume
        self._lock = None

    @property
    def flights(self) -> Path:
        return self.out / FLIGHTS

    def __enter__(self) -> CampaignDirectory:
        out = self.out
        if out.exists() and not out.is_dir():
            raise TellsimError(f"--out {out} exists and is not a directory")
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise TellsimError(f"cannot create {out}: {exc.strerror or exc}") from None
        others = [name for name in FLY_RESULTS if (out / name).exists()]
        if others or ((out / "summary.json").exists() and not (out / MANIFEST).exists()):
            raise TellsimError(
                f"{out} holds another command's results ({', '.join(others) or 'summary.json'}); "
                "give the campaign a directory of its own"
            )
        try:
            # a POSIX record lock, not flock: it belongs to this process alone, so the worker
            # processes it forks do not hold it on, and it goes when this process dies (kill -9)
            self._lock = open(out / LOCK, "a")  # noqa: SIM115 - held until __exit__
            fcntl.lockf(self._lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except (BlockingIOError, PermissionError):
            self._lock.close()
            self._lock = None
            raise TellsimError(
                f"another campaign is writing into {out} right now; wait for it or use another --out"
            ) from None
        except OSError as exc:
            raise TellsimError(f"cannot lock {out}: {exc.strerror or exc}") from None
        try:
            self._check_manifest()
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc) -> None:
        if self._lock is not None:
            fcntl.lockf(self._lock.fileno(), fcntl.LOCK_UN)
            self._lock.close()
            self._lock = None

    def _check_manifest(self) -> None:
        manifest = self.out / MANIFEST
        flights = self.flights
        if not self.resume:
            if flights.exists() or manifest.exists():
                raise TellsimError(
                    f"{flights if flights.exists() else manifest} exists: use --resume to continue "
                    "that campaign, or another --out"
                )
        elif manifest.exists():
            try:
                stored = json.loads(manifest.read_text())["configuration"]
            except (OSError, ValueError, KeyError, TypeError):
                raise TellsimError(f"{manifest} is not a campaign manifest (damaged?); fly into a new --out") from None
            for key in sorted(set(stored) | set(self.configuration)):
                if key in MAY_DIFFER_ON_RESUME:
                    continue
                if stored.get(key) != self.configuration.get(key):
                    raise TellsimError(
                        f"--resume with another configuration: {key} was {stored.get(key)!r}, now "
                        f"{self.configuration.get(key)!r} (only --runs and --workers may change; "
                        "use another --out)"
                    )
        elif flights.exists():
            raise TellsimError(
                f"{flights} has no {MANIFEST} beside it (written by an older tellsim?): its "
                "configuration is unknown, so it cannot be resumed; use another --out"
            )
        write_atomically(
            manifest,
            json.dumps(
                {
                    "command": "score",
                    "configuration": self.configuration,
                    "hash": configuration_hash(self.configuration),
                },
                indent=2,
                sort_keys=True,
            )
            + "\n",
        )

    def read_rows(self, header: tuple[str, ...]) -> list[dict]:
        """The rows flown so far; a torn last line is cut off the file (its flight flies again)."""
        path = self.flights
        if not path.exists() or path.stat().st_size == 0:
            return []
        data = path.read_bytes()
        if not data.endswith(b"\n"):
            cut = data.rfind(b"\n") + 1
            with path.open("r+b") as handle:
                handle.truncate(cut)
                handle.flush()
                os.fsync(handle.fileno())
            data = data[:cut]
        try:
            text = data.decode()
        except UnicodeDecodeError:
            raise TellsimError(f"{path} is not a text file; fly into a new --out") from None
        reader = csv.reader(io.StringIO(text))
        rows = list(reader)
        if not rows:
            return []
        if tuple(rows[0]) != header:
            raise TellsimError(
                f"{path}: its columns are not this version's ({len(rows[0])} against {len(header)}); "
                "fly into a new --out"
            )
        out = []
        for line, cells in enumerate(rows[1:], start=2):
            if len(cells) != len(header) or not cells[0].isdigit():
                raise TellsimError(
                    f"{path} line {line} is not a flight row ({len(cells)} fields); remove it and "
                    "--resume, or fly into a new --out"
                )
            out.append(dict(zip(header, cells)))
        return out

    def append_row(self, header: tuple[str, ...], row: dict, fmt) -> None:
        append_csv_row(self.flights, header, row, fmt)

    def sort_rows(self, header: tuple[str, ...]) -> None:
        """Rewrite flights.csv (whole or not at all) with its rows in flight order: appended in the
        workers' completion order, two runs of one campaign would otherwise write the same rows in
        different orders. The cells are written back as they were read."""
        rows = self.read_rows(header)
        ordered = sorted(rows, key=lambda r: int(r["index"]))
        if ordered == rows:
            return
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=list(header), lineterminator="\n")
        writer.writeheader()
        writer.writerows(ordered)
        write_atomically(self.flights, buffer.getvalue())


def append_csv_row(path: Path, header: tuple[str, ...], row: dict, fmt) -> None:
    """One row, flushed and fsync'ed (the header first into a new file); on a full disk a clear
    error (the rows before are whole: a torn one is cut off on resume)."""
    path = Path(path)
    new = not path.exists() or path.stat().st_size == 0
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(header), extrasaction="ignore", lineterminator="\n")
    if new:
        writer.writeheader()
    writer.writerow({k: fmt(row.get(k, "")) for k in header})
    try:
        with path.open("a", newline="") as handle:
            handle.write(buffer.getvalue())
            handle.flush()
            os.fsync(handle.fileno())
    except OSError as exc:
        what = "the disk is full" if exc.errno == errno.ENOSPC else (exc.strerror or str(exc))
        raise TellsimError(
            f"cannot append to {path}: {what}; the rows before this one are whole, --resume continues from them"
        ) from None
