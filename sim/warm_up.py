"""Build the C flight code and compile the flight kernels once, at install time (`./tellsim` runs
this after pip install).

The flight computer is C (estimator/c/, airbrake/c/): the first import of its calls builds it with the
machine's C compiler into .flight_code_cache/ (about a second; estimator.c_library).

The JIT compiler compiles a kernel the first time it runs and caches it on disk (the kernel cache at
the repository root); on a fresh clone that made the first `tellsim fly` spend over a minute
compiling before a newcomer saw anything. Flying one closed-loop flight with its descent and one
truth flight here, and formatting a CSV line, compiles what `fly`, `score` and the tests use, so
the first `fly` after the install runs warm. The kernels Python called, just compiled, are then
compiled ahead of time into two extension modules (sim.precompiled: the truth path's and the
closed loop's stretch; a `fly` then loads no numba; about 18 s). It also writes the project's bytecode (compileall):
where Python is told not to write it (PYTHONDONTWRITEBYTECODE, as on CI machines), every command
compiled tellsim's own modules from source again, 0.06 s of a 1.3 s truth `fly`.

    python -m sim.warm_up
"""

from __future__ import annotations

import sys


def write_bytecode() -> None:
    """The project's packages compiled to __pycache__ (quietly; a tree that cannot be written is
    left as it is, Python then compiles in memory as before)."""
    import compileall
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    for package in ("sim", "estimator", "airbrake"):
        try:
            compileall.compile_dir(root / package, quiet=2)
        except OSError:
            pass


def precompile() -> str:
    """The ahead-of-time builds (sim.precompiled); "" or why they could not be made. Without them
    every kernel call is the JIT's, with the same results: only a `fly`'s start is slower, so a
    missing numba.pycc (numba marks it as pending deprecation) or a failed build does not fail
    the install."""
    from sim import precompiled

    try:
        precompiled.build_all()  # the kernels Python calls, for the signatures just compiled
    except Exception as error:  # noqa: BLE001 - any failure only costs start-up time
        return f"{type(error).__name__}: {error}"
    return ""


def warm_up() -> int:
    import numpy as np

    from estimator import c_library

    c_library.load()  # the C flight code first: a missing compiler is said before anything else
    from sim.closed_loop import closed_loop_flights
    from sim.flight_computer import default_flight
    from sim.model_files import model_files
    from sim.truth import fly_truth

    rocket, scenario, suite, setup = default_flight()
    results = closed_loop_flights(rocket, scenario, suite, 1, setup, "closed", compare=False)
    with model_files(rocket) as files:
        truth = fly_truth(files.jsbsim_root, files.model_name, scenario)
    for record in (truth, *(result.record for result in results.values())):
        dict(record.columns)  # every column converted (a record converts a group when first read)
    from sim.csv_format import csv_lines
    from sim.results import CSV_DIGITS

    csv_lines(np.zeros((1, 1)), CSV_DIGITS)  # the results' CSV formatter
    why = precompile()
    write_bytecode()
    if why:
        print(f"tellsim: no ahead-of-time kernels ({why[:200]}); a fly loads numba instead", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(warm_up())
