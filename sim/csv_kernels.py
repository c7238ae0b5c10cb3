"""The CSV formatter's compiled loop (sim.csv_format explains the method and holds the rest):
each value's digits from one correctly rounded scaling, the values it leaves to Python marked.
Python reaches csv_lines_fast through sim.precompiled (ahead-of-time code, no numba to load).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim.csv_format import (
    _A,
    _COMMA,
    _E,
    _F,
    _I,
    _MAX_EXACT_POWER,
    _MINUS,
    _N,
    _NEWLINE,
    _PLUS,
    _POINT,
    _TIE_MARGIN,
    _WIDTH,
    _ZERO,
    MAX_FAST_DIGITS,
)


@njit(cache=True, error_model="numpy", inline="always")
def _significand(a, digits, powers):
    """(m, e) for |x| = a > 0 (module docstring), or (-1, 0) when Python must format it."""
    e = int(math.floor(math.log10(a)))
    for _ in range(3):  # log10 may be one off near a power of ten
        k = digits - 1 - e
        if abs(k) > _MAX_EXACT_POWER:
            return -1, 0
        scaled = a * powers[k] if k >= 0 else a / powers[-k]
        if scaled < powers[digits - 1]:
            e -= 1
        elif scaled >= powers[digits]:
            e += 1
        else:
            whole = math.floor(scaled)
            fraction = scaled - whole
            if abs(fraction - 0.5) < _TIE_MARGIN:
                return -1, 0
            m = int(whole) + (1 if fraction > 0.5 else 0)
            if m == int(powers[digits]):  # rounded up to the next power of ten
                m, e = int(powers[digits - 1]), e + 1
            return m, e
    return -1, 0


@njit(cache=True, error_model="numpy", inline="always")
def _fast_value(x, digits, powers, out, at, s):
    """Write x at out[at:]; returns the new end, or -1 when Python must format it (s: scratch for
    the significand's digits, most significant first)."""
    if math.isnan(x):
        out[at], out[at + 1], out[at + 2] = _N, _A, _N
        return at + 3
    if x < 0.0 or (x == 0.0 and math.copysign(1.0, x) < 0.0):
        out[at] = _MINUS
        at += 1
    a = abs(x)
    if math.isinf(a):
        out[at], out[at + 1], out[at + 2] = _I, _N, _F
        return at + 3
    if a == 0.0:
        out[at] = _ZERO
        return at + 1
    m, e = _significand(a, digits, powers)
    if m < 0:
        return -1
    u = np.uint32(m)  # < 10^9: unsigned division by constants compiles to multiplications
    for i in range(digits - 1, -1, -1):
        q = u // np.uint32(10)
        s[i] = _ZERO + (u - q * np.uint32(10))
        u = q
    n = digits
    while n > 1 and s[n - 1] == _ZERO:
        n -= 1  # trailing zeros dropped
    if -4 <= e < digits:  # fixed notation
        if e >= 0:
            for i in range(e + 1):
                out[at] = s[i] if i < n else _ZERO
                at += 1
            if n > e + 1:
                out[at] = _POINT
                at += 1
                for i in range(e + 1, n):
                    out[at] = s[i]
                    at += 1
        else:
            out[at], out[at + 1] = _ZERO, _POINT
            at += 2
            for _ in range(-e - 1):
                out[at] = _ZERO
                at += 1
            for i in range(n):
                out[at] = s[i]
                at += 1
        return at
    out[at] = s[0]  # exponential notation
    at += 1
    if n > 1:
        out[at] = _POINT
        at += 1
        for i in range(1, n):
            out[at] = s[i]
            at += 1
    out[at] = _E
    out[at + 1] = _MINUS if e < 0 else _PLUS
    at += 2
    ae = abs(e)
    if ae >= 100:
        out[at] = _ZERO + ae // 100
        at += 1
    out[at], out[at + 1] = _ZERO + (ae // 10) % 10, _ZERO + ae % 10
    return at + 2


@njit(cache=True, error_model="numpy")
def csv_lines_fast(table, digits, powers):
    """The table's CSV lines as bytes, but for the values the fast path leaves: (bytes, where
    each left value goes in them, its row-major index), in order."""
    rows, cols = table.shape
    out = np.empty(rows * cols * _WIDTH + rows, dtype=np.uint8)
    left_at = np.empty(rows * cols, dtype=np.int64)
    left_index = np.empty(rows * cols, dtype=np.int64)
    s = np.empty(MAX_FAST_DIGITS, dtype=np.uint8)
    at, left = 0, 0
    for r in range(rows):
        for c in range(cols):
            if c > 0:
                out[at] = _COMMA
                at += 1
            end = _fast_value(table[r, c], digits, powers, out, at, s)
            if end < 0:
                left_at[left], left_index[left] = at, r * cols + c
                left += 1
            else:
                at = end
        out[at] = _NEWLINE
        at += 1
    return out[:at], left_at[:left], left_index[:left]
