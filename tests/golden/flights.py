"""Golden reference flights: the four reference flights' output files and a short campaign, kept as
compact digests in tests/golden/*.json, so any change to any number a flight writes fails a test that
says where the first difference is.

A digest holds, for every CSV a flight writes (with 17 significant digits: every bit) and every column
of it, a SHA-256 of each block of BLOCK_ROWS rows, and the flight's headline numbers in the clear. On a
difference the test names the file, the column and the block's time span. The digests are of
this machine's bits (JSBSim, the C library's libm): another platform may need its own.

    python -m tests.golden.flights            # regenerate every golden file, on purpose
    python -m tests.golden.flights nominal    # one of them

A commit that regenerates them says why the flights moved.
"""

from __future__ import annotations

import csv
import hashlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).resolve().parent
BLOCK_ROWS = 1000
# name -> the `tellsim` arguments of the reference flight
FLIGHTS = {
    "nominal": ["fly"],
    "wind_mismatch": ["fly", "--wind-speed", "6", "--drag-scale", "1.1", "--impulse-scale", "0.97"],
    "gps_baro_failed_spikes": ["fly", "--fail", "gps@0", "--fail", "baro1@5", "--fault", "baro2:spikes@8-12=800"],
    "pid_steady_state": ["fly", "--controller", "pid", "--estimator", "steady_state"],
    "campaign": ["score", "--runs", "4", "--workers", "1", "--seed", "3"],
}
HEADLINES = ("apogee_agl_m", "apogee_official_agl_m", "points", "points_unbraked", "points_oracle")
VARYING = {"wall_time_s"}  # columns that are the machine's, not the flight's


def run(name: str, out: Path) -> None:
    """Fly reference flight `name` into `out` (no plots)."""
    exact = ["--csv-digits", "17"] if FLIGHTS[name][0] == "fly" else []  # every bit (a campaign's rows are)
    command = [sys.executable, "-m", "sim.cli", *FLIGHTS[name], *exact, "--no-plots", "--out", str(out)]
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=600)
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed: {result.stderr.strip()[-500:]}")


def digest(out: Path) -> dict:
    """The digest of a flight's (or campaign's) output directory (module docstring)."""
    files = {}
    for path in sorted(out.rglob("*.csv")):
        with path.open(newline="") as handle:
            rows = list(csv.reader(handle))
        header, body = rows[0], rows[1:]
        time_column = header.index("time_s") if "time_s" in header else None
        columns = {}
        for j, name in enumerate(header):
            if name in VARYING:
                continue
            blocks = []
            for start in range(0, len(body), BLOCK_ROWS):
                chunk = "\n".join(row[j] if j < len(row) else "" for row in body[start : start + BLOCK_ROWS])
                blocks.append(hashlib.sha256(chunk.encode()).hexdigest()[:16])
            columns[name] = blocks
        times = (
            [body[start][time_column] for start in range(0, len(body), BLOCK_ROWS)] if time_column is not None else []
        )
        files[path.relative_to(out).as_posix()] = {"rows": len(body), "block_start_times_s": times, "columns": columns}
    summary = {}
    if (out / "summary.json").is_file():
        data = json.loads((out / "summary.json").read_text())
        summary = {k: data[k] for k in HEADLINES if k in data}
    return {"block_rows": BLOCK_ROWS, "summary": summary, "files": files}


def first_difference(golden: dict, now: dict) -> str | None:
    """Where `now` first differs from `golden` (None: identical), in words."""
    for key, value in golden["summary"].items():
        if now["summary"].get(key) != value:
            first = _first_file_difference(golden, now)
            return f"summary {key} is {now['summary'].get(key)}, golden {value}" + (f"; {first}" if first else "")
    return _first_file_difference(golden, now)


def _first_file_difference(golden: dict, now: dict) -> str | None:
    for name, g in golden["files"].items():
        n = now["files"].get(name)
        if n is None:
            return f"{name}: no longer written"
        if g["rows"] != n["rows"]:
            return f"{name}: {n['rows']} rows, the golden file has {g['rows']}"
        for column, blocks in g["columns"].items():
            if column not in n["columns"]:
                return f"{name}: column {column} is gone"
            for b, (a, c) in enumerate(zip(blocks, n["columns"][column])):
                if a != c:
                    times = g["block_start_times_s"]
                    span = f" (from t = {float(times[b]):.3f} s)" if b < len(times) else ""
                    return (
                        f"{name}: column {column} differs in rows {b * golden['block_rows'] + 1}-"
                        f"{min((b + 1) * golden['block_rows'], g['rows'])}{span}"
                    )
    extra = sorted(set(now["files"]) - set(golden["files"]))
    if extra:
        return f"new output {extra[0]} (not in the golden file)"
    return None


def regenerate(names: list[str]) -> None:
    for name in names:
        with tempfile.TemporaryDirectory() as tmp:
            run(name, Path(tmp) / name)
            data = digest(Path(tmp) / name)
        (GOLDEN / f"{name}.json").write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
        print(f"tests/golden/{name}.json: {data['summary']}")


if __name__ == "__main__":
    regenerate(sys.argv[1:] or list(FLIGHTS))
