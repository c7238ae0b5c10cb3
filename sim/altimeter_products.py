"""COTS altimeter products: what each one samples, how it rounds, and how it takes its apogee.

A product is a TOML file (`[altimeter]` table); the shipped ones are in sim/altimeters/ and are
named by their file stem (`rrc3`, `altos`). sim.official_altimeter flies them.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

from sim.config_reader import Section, read_toml
from sim.errors import TellsimError

PRODUCTS_DIR = Path(__file__).resolve().parent / "altimeters"
DEFAULT_PRODUCT = "rrc3"
APOGEE_FILTERS = ("none", "moving_average")


@dataclass(frozen=True)
class AltimeterProduct:
    """One COTS altimeter's behaviour (see sim/altimeters/*.toml for each field's source)."""

    name: str
    description: str
    sample_rate_hz: float
    pressure_noise_std_pa: float
    pressure_resolution_pa: float  # 0: not quantised
    altitude_resolution_m: float  # 0: not rounded
    ground_average_s: float  # pad samples averaged into the ground reference
    apogee_filter: str  # none (the largest sample) | moving_average
    average_window_s: float = 0.0
    source: str = ""


def product_names() -> list[str]:
    return sorted(p.stem for p in PRODUCTS_DIR.glob("*.toml"))


def product_path(name_or_path: str | Path, relative_to: Path | None = None) -> Path:
    """The file of a shipped product (by name) or of a product TOML (relative to `relative_to`)."""
    text = str(name_or_path)
    if text.endswith(".toml"):
        path = Path(text)
        return path if path.is_absolute() or relative_to is None else relative_to / path
    if text not in product_names():
        raise TellsimError(
            f"unknown official altimeter {text!r} (known: {', '.join(product_names())}, or a product .toml file)"
        )
    return PRODUCTS_DIR / f"{text}.toml"


@functools.lru_cache(maxsize=16)
def load_product(path: Path) -> AltimeterProduct:
    doc = Section(read_toml(path), "", path)
    a = doc.section("altimeter")
    apogee_filter = a.string("apogee_filter", choices=APOGEE_FILTERS)
    product = AltimeterProduct(
        name=a.string("name"),
        description=a.string("description", default=""),
        sample_rate_hz=a.number("sample_rate_hz", positive=True, maximum=1000.0),
        pressure_noise_std_pa=a.number("pressure_noise_std_pa", minimum=0.0, maximum=1000.0),
        pressure_resolution_pa=a.number("pressure_resolution_pa", minimum=0.0, maximum=1000.0),
        altitude_resolution_m=a.number("altitude_resolution_m", minimum=0.0, maximum=100.0),
        ground_average_s=a.number("ground_average_s", positive=True, maximum=600.0),
        apogee_filter=apogee_filter,
        average_window_s=(
            a.number("average_window_s", positive=True, maximum=10.0) if apogee_filter == "moving_average" else 0.0
        ),
        source=str(path),
    )
    a.finish()
    doc.finish()
    return product
