"""Scalar maths the estimators use, so that a Counted scalar (estimator.flops) is counted too.

Each function takes a float or a Counted and returns the same kind. On floats they are math's.
"""

from __future__ import annotations

import math


def sqrt(x):
    return x.apply("sqrt", math.sqrt) if hasattr(x, "apply") else math.sqrt(x)


def cos(x):
    return x.apply("cos", math.cos) if hasattr(x, "apply") else math.cos(x)


def sin(x):
    return x.apply("sin", math.sin) if hasattr(x, "apply") else math.sin(x)


def isfinite(x) -> bool:
    return math.isfinite(float(x))
