"""The import budget (issue 22): the command line starts without the heavy libraries it does not need.

Measured with `python -X importtime`: scipy.signal 1.9 s, python-control (which loads
matplotlib.pyplot) 2.4-2.7 s, matplotlib.pyplot 1.1 s, numba 0.6 s, numpy 0.1 s. Each is imported
where it is used: signal processing in fit-noise (the sensor noise and the discretisation need none:
sim.sensors.ar_filter, estimator.discretize), matplotlib when a plot is drawn.
"""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import REPO

HEAVY = ("matplotlib", "scipy.signal", "control", "numba", "numpy", "jsbsim", "scipy.spatial")


def modules_after(code: str) -> set[str]:
    out = subprocess.run(
        [sys.executable, "-c", f"import sys\n{code}\nprint(' '.join(sys.modules))"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    return set(out.stdout.split())


def test_importing_the_cli_and_building_its_parser_imports_nothing_heavy():
    loaded = modules_after("import sim.cli\nsim.cli._parser()")
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))


def test_a_truth_flight_without_plots_imports_no_plotting_signal_processing_or_control():
    loaded = modules_after(
        "import tempfile\nfrom sim.cli import main\n"
        "main(['fly', '--mode', 'truth', '--no-plots', '--out', tempfile.mkdtemp() + '/run'])"
    )
    heavy = {"matplotlib", "matplotlib.pyplot", "scipy.signal", "control", "scipy.spatial", "scipy.linalg"}
    assert not loaded & heavy, sorted(loaded & heavy)  # scipy.linalg: numba's BLAS check (estimator.blas_check)


def test_a_closed_loop_flight_without_plots_imports_no_plotting_signal_processing_or_control():
    """The estimator's discretisation (estimator.discretize.zero_order_hold) and the sensors' noise
    filter (sim.sensors.ar_filter) do without python-control and scipy.signal: 1.4 s of every
    closed-loop `fly` (3.9 s to 2.5 s warm, without plots)."""
    loaded = modules_after(
        "import tempfile\nfrom sim.cli import main\nmain(['fly', '--no-plots', '--out', tempfile.mkdtemp() + '/run'])"
    )
    heavy = {"matplotlib", "matplotlib.pyplot", "scipy.signal", "control", "scipy.stats"}
    assert not loaded & heavy, sorted(loaded & heavy)


def test_numbas_blas_works_from_the_cython_blas_loaded_alone_and_scipy_linalg_still_imports():
    """estimator.blas_check loads scipy.linalg.cython_blas without the scipy.linalg package (0.2 s)
    before numba's first kernel: a compiled np.dot (BLAS dgemm and dgemv through cython_blas)
    still gives numpy's product, scipy.linalg was not imported for it, and it imports afterwards
    as usual (expm against the closed form of a rotation generator)."""
    code = """
import math
import numpy as np
from estimator.blas_check import preload_cython_blas
assert preload_cython_blas()
from numba import njit
dot = njit(lambda a, b: np.dot(a, b))
rng = np.random.default_rng(1)
a, b, v = rng.normal(size=(5, 4)), rng.normal(size=(4, 3)), rng.normal(size=4)
assert np.allclose(dot(a, b), a @ b, rtol=1e-13) and np.allclose(dot(a, v), a @ v, rtol=1e-13)
assert "scipy.linalg" not in sys.modules
from scipy.linalg import expm
w = 0.7
r = expm(np.array([[0.0, -w], [w, 0.0]]))
assert np.allclose(r, [[math.cos(w), -math.sin(w)], [math.sin(w), math.cos(w)]], atol=1e-14)
"""
    loaded = modules_after(code)
    assert "scipy.linalg" in loaded and "scipy.linalg.cython_blas" in loaded
