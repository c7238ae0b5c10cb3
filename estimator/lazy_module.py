"""A module imported on the first use of one of its names.

The compiled kernels' modules import numba (0.25 s, and llvmlite with it). Python code that holds
such a module for the rare case it calls a kernel itself (the flight computer's Python reference
steps, a decision outside the compiled stretch) names it with `lazy("estimator.c_calls")`: a run
whose kernels are all called from compiled code, or from ahead-of-time code (sim.precompiled),
then never imports numba.
"""

from __future__ import annotations

import importlib


class LazyModule:
    __slots__ = ("_name", "_module")

    def __init__(self, name: str):
        self._name = name
        self._module = None

    def __getattr__(self, attribute: str):
        if attribute.startswith("__"):
            raise AttributeError(attribute)
        module = self._module
        if module is None:
            module = self._module = importlib.import_module(self._name)
        return getattr(module, attribute)


def lazy(name: str) -> LazyModule:
    return LazyModule(name)
