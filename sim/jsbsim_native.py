"""JSBSim stepped from compiled code: fdm.run() and the truth reads without Python in between.

Stepping JSBSim from Python costs a call per run() and one per property read (about 50 ns each,
32 reads a step): the truth record alone came to 1.5-1.6x JSBSim's own time, more than the
closed loop's whole budget of 2x leaves. The jsbsim wheel exports its C++ symbols, so a numba
kernel can call the very functions the Python methods call:

    fdm.run()                     -> bool   JSBSim::FGFDMExec::Run()
    node.get_double_value()       -> double SGPropertyNode::getDoubleValue() const
    node.set_double_value(v)      -> bool   SGPropertyNode::setDoubleValue(double)

each called with the object as its first argument (the Itanium C++ ABI of member functions). The
objects are the C++ instances behind the Python wrappers: jsbsim 1.3.3's FGFDMExec holds
`baseptr` and `thisptr` (the same pointer) after the object header; FGPropertyNode holds its
vtable pointer and then the node (python/jsbsim.pyx.in of the jsbsim 1.3.3 sdist). The same
functions on the same objects give the same numbers, bit for bit (tests/test_jsbsim_native.py
flies both ways).

That layout is jsbsim's private business, so `native_stepper` checks everything it relies on
before a flight uses it, and returns None (the flight steps from Python, as before) when any
check fails: the jsbsim version the layout was read from, the exported symbols, the object sizes,
baseptr == thisptr, one vtable for every node and a node pointer of its own for each, and every
node read through the compiled path equal to its Python read. TELLSIM_JSBSIM_NATIVE=0 in the environment turns it off.

Function addresses are arguments, not constants, so the cached machine code is valid in every
process (the library loads at a different address each time).
"""

from __future__ import annotations

import ctypes
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from sim.precompiled import kernels_of

LAYOUT_VERSION = "1.3.3"  # the jsbsim release whose Cython object layout this reads
SYMBOLS = {
    "run": "_ZN6JSBSim9FGFDMExec3RunEv",  # bool FGFDMExec::Run()
    "get": "_ZNK14SGPropertyNode14getDoubleValueEv",  # double SGPropertyNode::getDoubleValue() const
    "set": "_ZN14SGPropertyNode14setDoubleValueEd",
}  # bool SGPropertyNode::setDoubleValue(double)
FDM_OBJECT_BYTES, NODE_OBJECT_BYTES = 40, 32
ENV_SWITCH = "TELLSIM_JSBSIM_NATIVE"
_kernels = kernels_of("sim.jsbsim_native_kernels")  # run_steps: compiled

# rows of the handles array (uint64)
H_RUN, H_GET, H_SET, H_FDM, H_WIND_NORTH, H_WIND_EAST, H_HEIGHT, N_FIXED_HANDLES = range(8)
# rows of the wind array (float64): Wind.speed_at and JsbsimRocket._write_wind's arithmetic
# the height-dependent wind's constants, one record (JsbsimRocket._native_stepper gives them in this order)
WIND_CONSTANTS = np.dtype(
    [
        ("speed", np.float64),  # V_ref, m/s
        ("ref_height", np.float64),  # h_ref, m
        ("exponent", np.float64),  # alpha
        ("floor", np.float64),  # the profile's lowest height, m
        ("north", np.float64),  # the direction it blows towards: cos, sin
        ("east", np.float64),
        ("h0", np.float64),  # the pad's height above sea level, m
        ("pad_cg", np.float64),  # the CG's height above the pad at rest, m
        ("m_per_ft", np.float64),
    ]
)


class JsbsimArrays(NamedTuple):
    """JSBSim for compiled callers (sim.compiled_periods, sim.rail_kernels): the handles, the read
    nodes, whether the wind varies with height, and its constants (a WIND_CONSTANTS array of one)."""

    handles: np.ndarray
    nodes: np.ndarray
    wind_varies: bool
    wind: np.ndarray


@dataclass
class NativeStepper:
    """What run_steps needs for one JSBSim instance; `keep` holds the Python wrappers that own the
    C++ objects, so they live as long as this."""

    handles: np.ndarray
    nodes: np.ndarray
    wind_varies: bool
    wind: np.ndarray
    keep: tuple
    node_rows: dict  # property path -> row of `handles` holding its node (other_nodes)

    def run(self, raw: np.ndarray, first_row: int, steps: int) -> int:
        return _kernels.run_steps(self.handles, self.nodes, raw, first_row, steps, self.wind_varies, self.wind)

    def arrays(self) -> JsbsimArrays:
        return JsbsimArrays(self.handles, self.nodes, self.wind_varies, self.wind)


def _words(obj, count: int) -> list[int]:
    """The first `count` machine words of a Python object (within its type's fixed size)."""
    return [ctypes.c_uint64.from_address(id(obj) + 8 * i).value for i in range(count)]


def _same_bits(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


SAFE_RUN_SOURCE = Path(__file__).resolve().parent / "native" / "safe_run.cpp"
_safe_run: ctypes.CDLL | str | None = None  # the loaded shim, or why it could not be built


def safe_run_library() -> ctypes.CDLL | str:
    """sim/native/safe_run.cpp built and loaded (once per process): FGFDMExec::Run() with its C++
    exceptions caught, for numba to call instead of Run(). A string says why it is unavailable (no
    C++ compiler): then the flight steps JSBSim from Python."""
    global _safe_run
    if _safe_run is not None:
        return _safe_run
    import hashlib
    import shutil
    import subprocess
    import tempfile

    from estimator.numba_cache import configure

    source = SAFE_RUN_SOURCE.read_bytes()
    target = Path(configure()) / f"safe_run_{hashlib.sha256(source).hexdigest()[:12]}.so"  # beside the kernels
    if not target.is_file():
        compiler = shutil.which(os.environ.get("CXX", "c++")) or shutil.which("g++")
        if compiler is None:
            _safe_run = "no C++ compiler (c++ or g++) to build sim/native/safe_run.cpp"
            return _safe_run
        target.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(suffix=".so", dir=target.parent)
        os.close(handle)
        result = subprocess.run(
            [compiler, "-O2", "-shared", "-fPIC", "-o", temporary, str(SAFE_RUN_SOURCE)], capture_output=True, text=True
        )
        if result.returncode != 0:
            os.unlink(temporary)
            _safe_run = f"building sim/native/safe_run.cpp failed: {result.stderr.strip()[:200]}"
            return _safe_run
        os.replace(temporary, target)  # atomic: another process may build it at once
    library = ctypes.CDLL(str(target))
    library.tellsim_set_run.argtypes = [ctypes.c_void_p]
    library.tellsim_last_error.restype = ctypes.c_char_p
    _safe_run = library
    return library


def last_jsbsim_error() -> str:
    """The message of the C++ exception the shim last caught (empty: none), and clear it."""
    library = _safe_run
    if not isinstance(library, ctypes.CDLL):
        return ""
    message = library.tellsim_last_error().decode(errors="replace")
    library.tellsim_clear_error()
    return message


def native_stepper(
    fdm,
    read_nodes: list,
    wind_nodes: tuple | None = None,
    height_node=None,
    wind: np.ndarray | None = None,
    other_nodes: dict | None = None,
) -> tuple[NativeStepper | None, str]:
    """(stepper, "") when every check passes, else (None, why). read_nodes are the jsbsim
    FGPropertyNode objects read each step, in raw-row order; wind_nodes (north, east), height_node
    and wind (WIND_CONSTANTS' fields, in order) only when the wind is written each step; other_nodes ({path: node})
    are nodes compiled callers read or set (sim.compiled_periods: the brake command, the rail),
    found in `handles` at the rows of `node_rows`."""
    if os.environ.get(ENV_SWITCH, "1") == "0":
        return None, f"{ENV_SWITCH}=0"
    import jsbsim

    if jsbsim.__version__ != LAYOUT_VERSION:
        return None, f"jsbsim {jsbsim.__version__}: the object layout was read from {LAYOUT_VERSION}"
    if not (ctypes.sizeof(ctypes.c_void_p) == 8 and hasattr(jsbsim, "_jsbsim")):
        return None, "not a 64-bit jsbsim extension module"
    try:
        library = ctypes.CDLL(jsbsim._jsbsim.__file__)
        addresses = {
            name: ctypes.cast(getattr(library, symbol), ctypes.c_void_p).value for name, symbol in SYMBOLS.items()
        }
    except (OSError, AttributeError) as error:
        return None, f"jsbsim's C++ symbols are not reachable: {error}"
    shim = safe_run_library()
    if isinstance(shim, str):
        return None, shim
    shim.tellsim_set_run(addresses["run"])
    addresses["run"] = ctypes.cast(shim.tellsim_safe_run, ctypes.c_void_p).value  # Run() inside a try/catch

    if type(fdm).__basicsize__ != FDM_OBJECT_BYTES:
        return None, "unexpected FGFDMExec object size"
    base_ptr, this_ptr = _words(fdm, 4)[2:4]
    if base_ptr == 0 or base_ptr != this_ptr:
        return None, "FGFDMExec object does not hold baseptr == thisptr"
    wind_list = list(wind_nodes or ()) + ([height_node] if height_node is not None else [])
    others = dict(other_nodes or {})
    all_nodes = list(read_nodes) + wind_list + list(others.values())
    if any(type(node).__basicsize__ != NODE_OBJECT_BYTES for node in all_nodes):
        return None, "unexpected FGPropertyNode object size"
    words = [_words(node, 4) for node in all_nodes]
    distinct_properties = len({node.get_fully_qualified_name() for node in all_nodes})
    if (
        len({w[2] for w in words}) != 1
        or any(w[3] == 0 for w in words)
        or len({w[3] for w in words}) != distinct_properties
    ):
        return None, "FGPropertyNode objects do not hold one vtable and a node each"

    get = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_void_p)(addresses["get"])
    for node, w in zip(all_nodes, words):
        if not _same_bits(get(w[3]), node.get_double_value()):
            return None, f"compiled read of {node.get_fully_qualified_name()} differs from Python's"

    pointers = [w[3] for w in words]
    handles = np.zeros(N_FIXED_HANDLES + len(others), dtype=np.uint64)
    handles[H_RUN], handles[H_GET], handles[H_SET], handles[H_FDM] = (
        addresses["run"],
        addresses["get"],
        addresses["set"],
        this_ptr,
    )
    wind_varies = wind_nodes is not None
    if wind_varies:
        n = len(read_nodes)
        handles[H_WIND_NORTH], handles[H_WIND_EAST], handles[H_HEIGHT] = pointers[n], pointers[n + 1], pointers[n + 2]
    rows = {}
    for k, path in enumerate(others):
        rows[path] = N_FIXED_HANDLES + k
        handles[rows[path]] = pointers[len(read_nodes) + len(wind_list) + k]
    nodes = np.array(pointers[: len(read_nodes)], dtype=np.uint64)
    wind_rows = np.zeros(1, dtype=WIND_CONSTANTS)
    if wind is not None:
        wind_rows[0] = tuple(float(v) for v in wind)
    return NativeStepper(handles, nodes, wind_varies, wind_rows, (fdm, tuple(all_nodes)), rows), ""
