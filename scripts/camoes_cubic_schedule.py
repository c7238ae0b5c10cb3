"""Camoes 2023 with the actuation RocketPy's published validation flew: a cubic in time.

RocketPy's Camoes notebook (SOURCES.md) does not replay the flown deployment; its controller is a
cubic-in-time fit of it. This writes that fit (least squares over the flown samples from the brakes'
opening at 3.8 s to their closing at 19.6 s, clipped to [0, 1], closed outside) beside the flown
history and flies both through `tellsim compare-log`, so the two anchors can be told apart:

    .venv/bin/python scripts/camoes_cubic_schedule.py
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
FLOWN = REPO / "sim/data/flights/camoes_2023/actuation.csv"
CASE = REPO / "aircraft/camoes_2023/validation.toml"


def cubic_fit(flown: np.ndarray, open_s: float = 3.8, close_s: float = 19.6) -> np.ndarray:
    t, u = flown[:, 0], flown[:, 1]
    coefficients = np.polyfit(t[t >= open_s], u[t >= open_s], 3)
    grid = np.arange(0.0, close_s + 0.4, 0.05)
    fitted = np.clip(np.polyval(coefficients, grid), 0.0, 1.0)
    fitted[(grid < open_s) | (grid > close_s)] = 0.0
    return np.column_stack([grid, fitted])


def main() -> int:
    flown = np.loadtxt(FLOWN, delimiter=",")
    with tempfile.TemporaryDirectory() as tmp:
        schedule = Path(tmp) / "actuation_cubic.csv"
        np.savetxt(schedule, cubic_fit(flown), delimiter=",", fmt="%.4f")
        text = CASE.read_text()
        for old, new in (
            ('rocket = "rocket.toml"', f'rocket = "{CASE.parent / "rocket.toml"}"'),
            ('brakes_schedule = "../../sim/data/flights/camoes_2023/actuation.csv"', f'brakes_schedule = "{schedule}"'),
            ('file = "../../sim/data', f'file = "{REPO / "sim/data"}'),
            ('out = "runs/compare-camoes_2023/flight"', f'out = "{Path(tmp) / "flight"}"'),
        ):
            if old not in text:
                sys.exit(f"{CASE}: expected `{old}`")
            text = text.replace(old, new)
        case = Path(tmp) / "validation_cubic.toml"
        case.write_text(text)
        for label, path in (("flown actuation", CASE), ("RocketPy's cubic fit", case)):
            print(f"== {label}", flush=True)
            subprocess.run([sys.executable, "-m", "sim.cli", "compare-log", str(path)], cwd=REPO, check=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
