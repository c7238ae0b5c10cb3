"""CSV lines of a table of floats, as `numpy.savetxt(fmt="%.{digits}g", delimiter=",")` writes them,
byte for byte, three to six times faster (0.1 s for a truth table, measured beside savetxt).

savetxt formats every value with Python's `%` operator: 0.3 s for a truth table of 26,000 rows and
40 columns, the largest part of a truth `fly` after the imports. Here a compiled loop writes the
digits itself, for `digits` up to MAX_FAST_DIGITS:

    x = m 10^(e - d + 1), m the integer nearest |x| 10^(d - 1 - e), with 10^(d - 1) <= m < 10^d

|x| 10^k (k = d - 1 - e) is computed as one correctly rounded multiplication or division by an
exactly representable power of ten (|k| <= 22), so it is within half an ulp (under 1e-7 for
d <= 9) of the exact product; m is then the correctly rounded significand (round half to even, as
Python's dtoa rounds the exact binary value) unless the product's fraction is within 1e-6 of one
half. Those values, the ones with |k| > 22 (below about 1e-14 and from 1e31 up, for 9 digits) and every value
when more digits are asked for, are formatted by Python's own `%` operator. The 'g' rules follow
Python's (the format specification mini-language): the exponent of the rounded value decides;
fixed notation for -4 <= e < d, else d.ddde+XX; trailing zeros and a bare point are dropped; NaN is
`nan` whatever its sign, infinities `inf` and `-inf`, zeros `0` and `-0`.

tests/test_csv_format.py holds it to `numpy.savetxt`'s bytes over hundreds of thousands of drawn
values (every size, short decimals, exact halves), hypothesis's doubles and the edge cases.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

MAX_FAST_DIGITS = 9
_TIE_MARGIN = 1e-6  # a product's fraction this close to one half: Python decides the rounding
_MAX_EXACT_POWER = 22  # 10^22 is the largest power of ten a double holds exactly
_POWERS = np.array([10.0**k for k in range(_MAX_EXACT_POWER + 1)])
_COMMA, _NEWLINE, _POINT, _MINUS, _PLUS, _ZERO, _N, _A, _I, _F, _E = (ord(c) for c in ",\n.-+0naife")
_WIDTH = 32  # bytes a value can take at most in the fast path (sign, 9 digits, "0.000", exponent)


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
def _lines(table, digits, powers):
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


def csv_lines(table: np.ndarray, digits: int) -> bytes:
    """numpy.savetxt(..., delimiter=",", fmt=f"%.{digits}g")'s lines of a 2-D float table."""
    table = np.ascontiguousarray(table, dtype=float)
    if table.ndim != 2:
        raise ValueError(f"csv_lines takes a 2-D table, got {table.ndim}-D")
    if table.size == 0 or not 1 <= digits <= MAX_FAST_DIGITS:  # Python's formatting, as savetxt
        fmt = ",".join([f"%.{digits}g"] * table.shape[1]) + "\n"
        return "".join(fmt % tuple(row) for row in table.tolist()).encode()
    lines, left_at, left_index = _lines(table, digits, _POWERS)
    if len(left_at) == 0:
        return lines.tobytes()
    view, flat, pieces, start = memoryview(lines), table.reshape(-1), [], 0
    for at, index in zip(left_at.tolist(), left_index.tolist()):
        pieces += [view[start:at], (f"%.{digits}g" % flat[index]).encode()]
        start = at
    pieces.append(view[start:])
    return b"".join(pieces)
