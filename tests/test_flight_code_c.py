"""tellsim's own flight code in C (estimator/c/, airbrake/c/): it builds warning-free as C99 for the
host and for the Cortex-M4F in both precisions, its layouts are its headers', and what cannot be
built or passed is a clear error."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from estimator import c_library
from estimator.errors import FlightCodeBuildError

STRICT = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-Wdouble-promotion", "-ffp-contract=off", "-c")
CORTEX_M4F = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard")


@pytest.mark.parametrize("precision", [(), ("-DTS_REAL_FLOAT",)], ids=["double", "float"])
@pytest.mark.parametrize("target", ["host", "cortex-m4f"])
def test_the_flight_code_compiles_warning_free_as_c99(tmp_path, target, precision):
    cc = ["gcc"] if target == "host" else ["arm-none-eabi-gcc", *CORTEX_M4F]
    if shutil.which(cc[0]) is None:
        pytest.skip(f"{cc[0]} is not installed")
    includes = [f"-I{d}" for d in sorted({h.parent for h in c_library.HEADERS})]
    for source in c_library.SOURCES:
        result = subprocess.run(
            [*cc, *STRICT, *precision, *includes, str(source), "-o", str(tmp_path / "x.o")],
            capture_output=True,
            text=True,
        )
        assert result.returncode == 0, result.stderr


def test_the_flight_code_uses_no_heap_and_no_library_beyond_math(tmp_path):
    """The undefined symbols of the whole flight code compiled for the host and linked into one
    object: math.h's functions and memcpy only (no malloc, no printf, no other file's code)."""
    includes = [f"-I{d}" for d in sorted({h.parent for h in c_library.HEADERS})]
    objects = []
    for source in c_library.SOURCES:
        objects.append(str(tmp_path / (source.stem + ".o")))
        subprocess.run(["gcc", *STRICT, *includes, str(source), "-o", objects[-1]], check=True)
    subprocess.run(["ld", "-r", *objects, "-o", str(tmp_path / "all.o")], check=True)
    undefined = subprocess.run(
        ["nm", "-u", str(tmp_path / "all.o")], capture_output=True, text=True, check=True
    ).stdout.split()
    names = set(undefined) - {"U"}
    assert names <= {"pow", "sqrt", "log1p", "hypot", "floor", "memcpy", "fabs"}, sorted(names)


def test_the_python_layout_names_are_the_headers_enumerators():
    from estimator import flight_layout

    layout = c_library.enums(*c_library.ESTIMATOR_HEADERS)
    assert flight_layout.PHASE == layout["TS_PHASE"] and flight_layout.N_SCALARS == layout["TS_N_SCALARS"]
    assert flight_layout.SCALAR_FIELDS[layout["TS_K_LAPSE"]] == "lapse"
    lib = c_library.load()
    assert [lib.ts_layout(i) for i in range(len(c_library.LAYOUT_QUERIES))] == [
        layout[name] for name in c_library.LAYOUT_QUERIES
    ]


def test_enums_follow_c_rules_for_counting_and_expressions(tmp_path):
    header = tmp_path / "h.h"
    header.write_text(
        "/* a, b */\nenum e { TS_A, TS_B = 5, TS_C, /* TS_X */ TS_D = TS_A + TS_C };\n#define TS_MAX_Q 7\n"
    )
    assert c_library.enums(header) == {"TS_MAX_Q": 7, "TS_A": 0, "TS_B": 5, "TS_C": 6, "TS_D": 6}


def test_a_missing_compiler_is_a_one_line_error(tmp_path, monkeypatch):
    monkeypatch.setattr(c_library, "CACHE", tmp_path)
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    with pytest.raises(FlightCodeBuildError, match="needs a C compiler: CC=.* is not a program"):
        c_library.build()


def test_a_compile_error_names_the_first_error(tmp_path, monkeypatch):
    broken = tmp_path / "broken.c"
    broken.write_text("int f(void) { return undeclared; }\n")
    monkeypatch.setattr(c_library, "CACHE", tmp_path)
    monkeypatch.setattr(c_library, "SOURCES", (broken,))
    with pytest.raises(FlightCodeBuildError, match="does not compile: .*undeclared"):
        c_library.build()
    assert not list(tmp_path.glob("*.so")) and not list(tmp_path.glob("*partial*"))


def test_an_array_c_cannot_read_as_doubles_is_refused_when_compiling():
    from estimator import c_calls

    x, P = np.zeros(2, dtype=np.float32), np.eye(2)
    with pytest.raises(Exception, match="C-contiguous float64"):
        c_calls.predict(x, P, P, P, np.zeros((0, 0)), np.zeros(0))


def test_the_c_flight_codes_physical_constants_are_the_projects():
    """airbrake/c/ts_predict.h repeats g0, R, gamma and the Earth's radius: they must be
    estimator.constants' to the last bit (the header's expressions evaluated as C would, in double)."""
    import re

    from estimator import constants

    text = c_library.PREDICT_HEADER.read_text()
    defined = dict(re.findall(r"^#define\s+(TS_PRED_\w+)\s+R\((.+?)\)\s*(?:/\*.*)?$", text, re.M))
    values = {name: eval(expression, {"__builtins__": {}}) for name, expression in defined.items()}
    assert values == {
        "TS_PRED_G0": constants.G0_MPS2,
        "TS_PRED_R_AIR": constants.R_AIR_J_PER_KG_K,
        "TS_PRED_GAMMA": constants.GAMMA_AIR,
        "TS_PRED_EARTH_RADIUS_M": constants.EARTH_MEAN_RADIUS_M,
    }


def test_an_unknown_flight_precision_is_a_one_line_error(tmp_path):
    import os
    import sys

    from tests.conftest import REPO

    env = dict(os.environ, TELLSIM_FLIGHT_REAL="single")
    result = subprocess.run(
        [sys.executable, "-m", "sim.cli", "fly", "--no-plots", "--out", str(tmp_path / "f")],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "tellsim: error: TELLSIM_FLIGHT_REAL='single': expected float or double"
    ]
    assert not (tmp_path / "f").exists()
    # refused before anything is built for it: the JSBSim shim had been compiled into
    # .numba_cache/single/, which another process's start removes as no precision's (that race
    # failed this test in two fresh-clone CI runs: 'No such file or directory: .numba_cache/single/tmp....so')
    assert not (REPO / ".numba_cache" / "single").exists()
