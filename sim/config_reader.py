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
    return read_number_rows(path, 2)


def read_number_rows(path: Path, columns: int) -> list[tuple[float, ...]]:
    """Rows of a CSV whose first `columns` cells are numbers; header/comment rows before the data are skipped."""
    pairs: list[tuple[float, ...]] = []
    try:
        with Path(path).open(newline="") as handle:
            for row in csv.reader(handle):
                cells = [c.strip() for c in row if c.strip()]
                if len(cells) < columns:
                    continue
                try:
                    pair = tuple(float(c) for c in cells[:columns])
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


_MISSING = object()


class Section:
    """One table of a TOML document, read key by key.

    With `problems` (a list shared by a document's sections) it collects instead of raising, the
    way a compiler reports every error of a file at once: each problem is appended and the getter
    returns a harmless stand-in so that reading goes on; the caller raises them all together
    (`raise_problems`). A table that is missing is one problem, not one per key inside it."""

    def __init__(self, data: Any, where: str, source: Path, problems: list[str] | None = None):
        self._problems = problems
        self._absent = data is _MISSING
        if self._absent:
            data = {}
        if not isinstance(data, dict):
            if problems is None:
                raise TellsimError(f"{source}: [{where}] must be a table")
            problems.append(f"{source}: [{where}] must be a table")
            data, self._absent = {}, True
        self._data = data
        self._where = where
        self._source = source
        self._used: set[str] = set()
        self._missing: dict[str, int] = {}  # missing key -> index of its problem (collecting mode)

    def _fail(self, message: str, stand_in: Any) -> Any:
        if self._problems is None:
            raise TellsimError(message)
        if not self._absent:  # inside a missing table: reported once, as the table
            self._problems.append(message)
        return stand_in

    def _name(self, key: str) -> str:
        return f"{self._source}: {self._where}.{key}" if self._where else f"{self._source}: {key}"

    @property
    def source(self) -> Path:
        return self._source

    def keys(self) -> list[str]:
        return list(self._data)

    def item_section(self, key: str, index: int, data: Any) -> Section:
        """A table inside a list held under `key` (e.g. one fault of `faults`)."""
        return Section(
            data, f"{self._where}.{key}[{index}]" if self._where else f"{key}[{index}]", self._source, self._problems
        )

    def has(self, key: str) -> bool:
        return key in self._data

    def know(self, *keys: str) -> None:
        """Declare keys this table accepts but was not asked for this time (an alternative form):
        `finish` then suggests them for a misspelt key instead of calling them unknown."""
        self._used.update(keys)

    def raw(self, key: str) -> Any:
        self._used.add(key)
        if key not in self._data:
            if self._problems is not None:
                # The misspelt-key hint waits for `finish`, when every key this table knows is known.
                if not self._absent:
                    self._missing[key] = len(self._problems)
                return self._fail(f"{self._name(key)} is missing", _MISSING)
            close = difflib.get_close_matches(key, [k for k in self._data if k not in self._used], n=1)
            hint = f" (found unknown key {close[0]!r}: misspelt?)" if close else ""
            return self._fail(f"{self._name(key)} is missing{hint}", _MISSING)
        return self._data[key]

    def section(self, key: str) -> Section:
        return Section(self.raw(key), f"{self._where}.{key}" if self._where else key, self._source, self._problems)

    def optional_section(self, key: str) -> Section | None:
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
        stand_in = 1.0 if positive else (minimum if minimum is not None else 0.0)
        stand_in = min(stand_in, maximum) if maximum is not None else stand_in
        value = self.raw(key)
        if value is _MISSING:
            return stand_in
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return self._fail(f"{self._name(key)} must be a number, got {value!r}", stand_in)
        value = float(value)
        if not math.isfinite(value):
            return self._fail(f"{self._name(key)} must be finite, got {value}", stand_in)
        if positive and value <= 0:
            return self._fail(f"{self._name(key)} must be positive, got {value}", stand_in)
        if minimum is not None and value < minimum:
            return self._fail(f"{self._name(key)} must be at least {minimum}, got {value}", stand_in)
        if maximum is not None and value > maximum:
            return self._fail(f"{self._name(key)} must be at most {maximum}, got {value}", stand_in)
        return value

    def optional_number(self, key: str, **limits: Any) -> float | None:
        return self.number(key, **limits) if self.has(key) else None

    def integer(self, key: str, *, minimum: int | None = None) -> int:
        stand_in = minimum if minimum is not None else 1
        value = self.raw(key)
        if value is _MISSING:
            return stand_in
        if isinstance(value, bool) or not isinstance(value, int):
            return self._fail(f"{self._name(key)} must be a whole number, got {value!r}", stand_in)
        if minimum is not None and value < minimum:
            return self._fail(f"{self._name(key)} must be at least {minimum}, got {value}", stand_in)
        return value

    def boolean(self, key: str, *, default: bool | None = None) -> bool:
        if default is not None and key not in self._data:
            self._used.add(key)
            return default
        value = self.raw(key)
        if value is _MISSING:
            return False
        if not isinstance(value, bool):
            return self._fail(f"{self._name(key)} must be true or false, got {value!r}", False)
        return value

    def string(self, key: str, *, choices: tuple[str, ...] | None = None, default: str | None = None) -> str:
        if default is not None and key not in self._data:
            self._used.add(key)
            return default
        stand_in = choices[0] if choices else ""
        value = self.raw(key)
        if value is _MISSING:
            return stand_in
        if not isinstance(value, str):
            return self._fail(f"{self._name(key)} must be a string, got {value!r}", stand_in)
        if choices is not None and value not in choices:
            return self._fail(f"{self._name(key)} must be one of {', '.join(choices)}; got {value!r}", stand_in)
        return value

    def number_list(self, key: str, *, min_length: int = 1) -> list[float]:
        stand_in = [float(i) for i in range(max(min_length, 1))]
        value = self.raw(key)
        if value is _MISSING:
            return stand_in
        if not isinstance(value, list) or len(value) < min_length:
            return self._fail(f"{self._name(key)} must be a list of at least {min_length} numbers", stand_in)
        out = []
        for item in value:
            if isinstance(item, bool) or not isinstance(item, (int, float)) or not math.isfinite(item):
                return self._fail(f"{self._name(key)} must hold finite numbers only, got {item!r}", stand_in)
            out.append(float(item))
        return out

    def matrix(self, key: str, rows: int, cols: int) -> list[list[float]]:
        stand_in = [[0.0] * cols for _ in range(rows)]
        value = self.raw(key)
        if value is _MISSING:
            return stand_in
        if not isinstance(value, list) or len(value) != rows:
            return self._fail(f"{self._name(key)} must have {rows} rows", stand_in)
        out = []
        for i, row in enumerate(value):
            if not isinstance(row, list) or len(row) != cols:
                return self._fail(f"{self._name(key)} row {i + 1} must have {cols} values", stand_in)
            for item in row:
                if isinstance(item, bool) or not isinstance(item, (int, float)) or not math.isfinite(item):
                    return self._fail(f"{self._name(key)} must hold finite numbers only, got {item!r}", stand_in)
            out.append([float(x) for x in row])
        return out

    @property
    def collecting(self) -> bool:
        return self._problems is not None

    def problem_count(self) -> int:
        return len(self._problems) if self._problems is not None else 0

    def attempt(self, read: Any, stand_in: Any = None) -> Any:
        """`read()`, with a problem it raises collected instead (collecting mode). A problem
        raised after this read already collected some is dropped: it is most likely about one of
        their stand-ins, not about the file."""
        if self._problems is None:
            return read()
        before = len(self._problems)
        try:
            return read()
        except TellsimError as exc:
            if len(self._problems) == before:
                self._problems.append(str(exc))
            return stand_in

    def error(self, key: str, problem: str) -> TellsimError:
        return TellsimError(f"{self._name(key)} {problem}")

    def finish(self) -> None:
        unknown = sorted(set(self._data) - self._used)
        for key in unknown if self._problems is not None else unknown[:1]:
            misspelt = difflib.get_close_matches(key, list(self._missing), n=1)
            if misspelt:  # one problem, not two: "x is missing (found unknown key y)"
                index = self._missing.pop(misspelt[0])
                self._problems[index] += f" (found unknown key {key!r}: misspelt?)"
                continue
            close = difflib.get_close_matches(key, sorted(self._used), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else f" (known: {', '.join(sorted(self._used))})"
            self._fail(f"{self._name(key)}: unknown key{hint}", None)


def raise_problems(problems: list[str], source: Path) -> None:
    """All the problems a collecting read found, in one line (each without the file's name)."""
    if not problems:
        return
    prefix = f"{source}: "
    items = [p[len(prefix) :] if p.startswith(prefix) else p for p in problems]
    raise TellsimError(f"{source}: {len(items)} problem{'s' if len(items) > 1 else ''}: " + "; ".join(items))
