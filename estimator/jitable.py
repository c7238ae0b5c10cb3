"""`jitable`: a plain Python function that compiled (numba) code may call as well.

A few of the flight computer's formulas (the barometric formula, the official altimeter's aim) are
called from Python and from the simulation's compiled stretches (sim.compiled_periods). Marked
with numba's `register_jitable`, the function stays what it is for a Python caller, and a compiled
caller compiles this very function: one implementation. numba is imported only when it is
installed and already loaded (the flight computer's Python does not need it: a study that never
compiles anything never pays for numba's import, 0.3 s); otherwise the mark is deferred to
`register_all()`, which sim.compiled_periods calls before it compiles.
"""

from __future__ import annotations

import sys

_pending: list = []


def jitable(function):
    if "numba" in sys.modules:
        from numba.extending import register_jitable

        return register_jitable(function)
    _pending.append(function)
    return function


def register_all() -> None:
    """Mark the functions marked before numba was loaded (call before compiling their callers)."""
    from numba.extending import register_jitable

    while _pending:
        register_jitable(_pending.pop())
