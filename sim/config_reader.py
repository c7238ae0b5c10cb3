"""Reading TOML configuration with errors that name the file, the key and the problem.

`Section` wraps one TOML table; each typed getter checks presence, type, finiteness and range, and
`finish()` rejects keys nobody asked for (a misspelled key is an error, never silently ignored).
"""

from __future__ import annotations

import csv
import difflib
import math
import tomllib
from pathlib import Path
from typing import Any

from sim.errors import TellsimError


def read_toml(path: Path) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise TellsimError(f"file not found: {path}")
    try:
        with path.open("rb") as handle:
            return tomllib.load(handle)
    except tomllib.TOMLDecodeError as exc:
        raise TellsimError(f"{path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise TellsimError(f"{path}: not a text (UTF-8) file") from None


def read_number_pairs(path: Path) -> list[tuple[float, float]]:
    """Rows of a CSV whose first two cells are numbers; header/comment rows before the data are skipped."""
    pairs: list[tuple[float, float]] = []
    try:
        with Path(path).open(newline="") as handle:
            for row in csv.reader(handle):
                cells = [c.strip() for c in row if c.strip()]
                if len(cells) < 2:
                    continue
                try:
                    pair = (float(cells[0]), float(cells[1]))
                except ValueError:
                    if pairs:
                        raise TellsimError(f"{path}: non-numeric row {row!r} after the data began") from None
                    continue
                if not all(map(math.isfinite, pair)):
                    raise TellsimError(f"{path}: row {row!r} is not finite (NaN or infinity)")
                pairs.append(pair)
    except UnicodeDecodeError:
        raise TellsimError(f"{path}: not a text (UTF-8) file") from None
    return pairs


class Section:
    """One table of a TOML document, read key by key."""

    def __init__(self, data: Any, where: str, source: Path):
        if not isinstance(data, dict):
            raise TellsimError(f"{source}: [{where}] must be a table")
        self._data = data
        self._where = where
        self._source = source
        self._used: set[str] = set()

    def _name(self, key: str) -> str:
        return f"{self._source}: {self._where}.{key}" if self._where else f"{self._source}: {key}"

    @property
    def source(self) -> Path:
        return self._source

    def keys(self) -> list[str]:
        return list(self._data)

    def item_section(self, key: str, index: int, data: Any) -> "Section":
        """A table inside a list held under `key` (e.g. one fault of `faults`)."""
        return Section(data, f"{self._where}.{key}[{index}]" if self._where else f"{key}[{index}]", self._source)

    def has(self, key: str) -> bool:
        return key in self._data

    def raw(self, key: str) -> Any:
        self._used.add(key)
        if key not in self._data:
            close = difflib.get_close_matches(key, [k for k in self._data if k not in self._used], n=1)
            hint = f" (found unknown key {close[0]!r}: misspelt?)" if close else ""
            raise TellsimError(f"{self._name(key)} is missing{hint}")
        return self._data[key]

    def section(self, key: str) -> "Section":
        return Section(self.raw(key), f"{self._where}.{key}" if self._where else key, self._source)

    def optional_section(self, key: str) -> "Section | None":
        return self.section(key) if self.has(key) else None

    def number(
        self,
        key: str,
        *,
        minimum: float | None = None,
        maximum: float | None = None,
        positive: bool = False,
        default: float | None = None,
    ) -> float:
        if default is not None and key not in self._data:
            self._used.add(key)
            return float(default)
        value = self.raw(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise TellsimError(f"{self._name(key)} must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise TellsimError(f"{self._name(key)} must be finite, got {value}")
        if positive and value <= 0:
            raise TellsimError(f"{self._name(key)} must be positive, got {value}")
        if minimum is not None and value < minimum:
            raise TellsimError(f"{self._name(key)} must be at least {minimum}, got {value}")
        if maximum is not None and value > maximum:
            raise TellsimError(f"{self._name(key)} must be at most {maximum}, got {value}")
        return value

    def optional_number(self, key: str, **limits: Any) -> float | None:
        return self.number(key, **limits) if self.has(key) else None

    def integer(self, key: str, *, minimum: int | None = None) -> int:
        value = self.raw(key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise TellsimError(f"{self._name(key)} must be a whole number, got {value!r}")
        if minimum is not None and value < minimum:
            raise TellsimError(f"{self._name(key)} must be at least {minimum}, got {value}")
        return value

    def boolean(self, key: str, *, default: bool | None = None) -> bool:
        if default is not None and key not in self._data:
            self._used.add(key)
            return default
        value = self.raw(key)
        if not isinstance(value, bool):
            raise TellsimError(f"{self._name(key)} must be true or false, got {value!r}")
        return value

    def string(self, key: str, *, choices: tuple[str, ...] | None = None, default: str | None = None) -> str:
        if default is not None and key not in self._data:
            self._used.add(key)
            return default
        value = self.raw(key)
        if not isinstance(value, str):
            raise TellsimError(f"{self._name(key)} must be a string, got {value!r}")
        if choices is not None and value not in choices:
            raise TellsimError(f"{self._name(key)} must be one of {', '.join(choices)}; got {value!r}")
        return value

    def number_list(self, key: str, *, min_length: int = 1) -> list[float]:
        value = self.raw(key)
        if not isinstance(value, list) or len(value) < min_length:
            raise TellsimError(f"{self._name(key)} must be a list of at least {min_length} numbers")
        out = []
        for item in value:
            if isinstance(item, bool) or not isinstance(item, (int, float)) or not math.isfinite(item):
                raise TellsimError(f"{self._name(key)} must hold finite numbers only, got {item!r}")
            out.append(float(item))
        return out

    def matrix(self, key: str, rows: int, cols: int) -> list[list[float]]:
        value = self.raw(key)
        if not isinstance(value, list) or len(value) != rows:
            raise TellsimError(f"{self._name(key)} must have {rows} rows")
        out = []
        for i, row in enumerate(value):
            if not isinstance(row, list) or len(row) != cols:
                raise TellsimError(f"{self._name(key)} row {i + 1} must have {cols} values")
            for item in row:
                if isinstance(item, bool) or not isinstance(item, (int, float)) or not math.isfinite(item):
                    raise TellsimError(f"{self._name(key)} must hold finite numbers only, got {item!r}")
            out.append([float(x) for x in row])
        return out

    def error(self, key: str, problem: str) -> TellsimError:
        return TellsimError(f"{self._name(key)} {problem}")

    def finish(self) -> None:
        unknown = sorted(set(self._data) - self._used)
        if unknown:
            raise TellsimError(f"{self._name(unknown[0])}: unknown key (known: {', '.join(sorted(self._used))})")
