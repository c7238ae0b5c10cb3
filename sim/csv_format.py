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

import numpy as np

from sim.precompiled import kernels_of

MAX_FAST_DIGITS = 9
_TIE_MARGIN = 1e-6  # a product's fraction this close to one half: Python decides the rounding
_MAX_EXACT_POWER = 22  # 10^22 is the largest power of ten a double holds exactly
_POWERS = np.array([10.0**k for k in range(_MAX_EXACT_POWER + 1)])
_COMMA, _NEWLINE, _POINT, _MINUS, _PLUS, _ZERO, _N, _A, _I, _F, _E = (ord(c) for c in ",\n.-+0naife")
_WIDTH = 32  # bytes a value can take at most in the fast path (sign, 9 digits, "0.000", exponent)
_kernels = kernels_of("sim.csv_kernels")  # csv_lines_fast: compiled


def csv_lines(table: np.ndarray, digits: int) -> bytes:
    """numpy.savetxt(..., delimiter=",", fmt=f"%.{digits}g")'s lines of a 2-D float table."""
    table = np.ascontiguousarray(table, dtype=float)
    if table.ndim != 2:
        raise ValueError(f"csv_lines takes a 2-D table, got {table.ndim}-D")
    if table.size == 0 or not 1 <= digits <= MAX_FAST_DIGITS:  # Python's formatting, as savetxt
        fmt = ",".join([f"%.{digits}g"] * table.shape[1]) + "\n"
        return "".join(fmt % tuple(row) for row in table.tolist()).encode()
    lines, left_at, left_index = _kernels.csv_lines_fast(table, digits, _POWERS)
    if len(left_at) == 0:
        return lines.tobytes()
    view, flat, pieces, start = memoryview(lines), table.reshape(-1), [], 0
    for at, index in zip(left_at.tolist(), left_index.tolist()):
        pieces += [view[start:at], (f"%.{digits}g" % flat[index]).encode()]
        start = at
    pieces.append(view[start:])
    return b"".join(pieces)
