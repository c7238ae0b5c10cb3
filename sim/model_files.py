"""Finding (or building) the JSBSim files that fly a rocket description.

JSBSim wants `<root>/aircraft/<name>/<name>.xml`. When the description sits at
`<root>/aircraft/<name>/rocket.toml` and the generated files beside it are in sync, those committed
files fly. Otherwise (another team's description elsewhere, or stale files) the files are built
into a temporary directory that lives for the flight: nothing is written beside the user's file.
"""

from __future__ import annotations

import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from sim.jsbsim_build import stale_files, write_files
from sim.rocket import Rocket

DEFAULT_ROCKET = Path(__file__).resolve().parent.parent / "aircraft" / "tell" / "rocket.toml"


@dataclass(frozen=True)
class ModelFiles:
    jsbsim_root: Path
    model_name: str
    built_temporarily: bool
    stale: tuple[str, ...]  # committed files that were out of date (empty when in sync)


@contextmanager
def model_files(rocket: Rocket) -> Iterator[ModelFiles]:
    aircraft_dir = rocket.source.parent
    beside = aircraft_dir.name == rocket.name and aircraft_dir.parent.name == "aircraft"
    stale = tuple(stale_files(rocket, aircraft_dir)) if beside else ()
    if beside and not stale:
        yield ModelFiles(aircraft_dir.parent.parent, rocket.name, False, ())
        return
    with tempfile.TemporaryDirectory(prefix="tellsim-model-") as tmp:
        write_files(rocket, Path(tmp) / "aircraft" / rocket.name)
        yield ModelFiles(Path(tmp), rocket.name, True, stale)
