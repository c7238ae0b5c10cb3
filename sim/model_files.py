"""Finding (or building) the JSBSim files that fly a rocket description.

JSBSim wants `<root>/aircraft/<name>/<name>.xml`. When the description sits at
`<root>/aircraft/<name>/rocket.toml` and the generated files beside it are in sync, those committed
files fly. Otherwise (another team's description elsewhere, or stale files) the files are built
into a temporary directory that lives for the flight: nothing is written beside the user's file.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from sim.jsbsim_build import build_files, stale_files, write_files
from sim.paths import DEFAULT_ROCKET  # noqa: E402,F401  (re-exported: where it always was)
from sim.rocket import Rocket


@dataclass(frozen=True)
class ModelFiles:
    jsbsim_root: Path
    model_name: str
    built_temporarily: bool
    stale: tuple[str, ...]  # committed files that were out of date (empty when in sync)


MODEL_DIR_PREFIX = "tellsim-model-"
_stale_checked = False


def _remove_stale_model_dirs() -> None:
    """Temporary model directories of processes that no longer run (killed with -9, which no
    `finally` survives): removed at the next start, once per process. The directory names carry
    the owner's process id."""
    global _stale_checked
    if _stale_checked:
        return
    _stale_checked = True
    for path in Path(tempfile.gettempdir()).glob(f"{MODEL_DIR_PREFIX}*-*"):
        pid_text = path.name[len(MODEL_DIR_PREFIX) :].split("-", 1)[0]
        if not pid_text.isdigit() or int(pid_text) == os.getpid():
            continue
        try:
            os.kill(int(pid_text), 0)
        except ProcessLookupError:
            shutil.rmtree(path, ignore_errors=True)
        except OSError:
            pass  # alive, someone else's


@contextmanager
def model_files(rocket: Rocket) -> Iterator[ModelFiles]:
    aircraft_dir = rocket.source.parent
    beside = aircraft_dir.name == rocket.name and aircraft_dir.parent.name == "aircraft"
    files = build_files(rocket)  # once: the comparison and the writing use the same text
    stale = tuple(stale_files(rocket, aircraft_dir, files)) if beside else ()
    if beside and not stale:
        yield ModelFiles(aircraft_dir.parent.parent, rocket.name, False, ())
        return
    _remove_stale_model_dirs()
    with tempfile.TemporaryDirectory(prefix=f"{MODEL_DIR_PREFIX}{os.getpid()}-") as tmp:
        write_files(rocket, Path(tmp) / "aircraft" / rocket.name, files)
        yield ModelFiles(Path(tmp), rocket.name, True, stale)
