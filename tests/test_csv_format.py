"""sim.csv_format writes numpy.savetxt's bytes (fmt %.<d>g, comma-separated), its independent
reference: Python's own `%` formatting of each value."""

from __future__ import annotations

import io

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.csv_format import MAX_FAST_DIGITS, csv_lines

EDGES = [
    0.0, -0.0, np.nan, -np.nan, np.inf, -np.inf, 1.0, -1.0, 0.5, 2.5, 0.125, 12.5, 100.0,
    1e-4, 9.99999999e-5, 1e-5, 0.1, 0.09999999999999999, 123456789.0, 1234567890.0, 999999999.5,
    999999998.5, 99999999.95, 1e8, 1e9, 1e22, 1e23, 1e-300, 5e-324, 1.7976931348623157e308,
    0.00012345678949999, 1.00000000500000, 2.00000000500000001, 3.0e-13, 7.0e31,
]  # fmt: skip


def savetxt(table: np.ndarray, digits: int) -> bytes:
    out = io.StringIO()
    np.savetxt(out, table, delimiter=",", fmt=f"%.{digits}g")
    return out.getvalue().encode()


@pytest.mark.parametrize("digits", range(0, 18))
def test_the_edge_cases_are_savetxts_at_every_precision(digits):
    table = np.array(EDGES).reshape(1, -1)
    assert csv_lines(table, digits) == savetxt(table, digits)


@pytest.mark.parametrize("digits", [3, 6, MAX_FAST_DIGITS])
def test_values_of_every_size_and_rounding_are_savetxts(digits):
    rng = np.random.default_rng(digits)
    wide = (rng.random((3000, 30)) - 0.5) * 10.0 ** rng.integers(-16, 34, (3000, 30))
    decimals = np.round(rng.normal(size=(3000, 30)) * 1000.0, 3)  # many ties and short decimals
    halves = (rng.integers(-(10**9), 10**9, (3000, 30)) + 0.5) * 10.0 ** rng.integers(-12, 3, (3000, 30))
    for table in (wide, decimals, halves):
        assert csv_lines(table, digits) == savetxt(table, digits)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=1, max_size=40),
    st.integers(min_value=1, max_value=17),
)
def test_any_doubles_are_savetxts(values, digits):
    table = np.array(values, dtype=float).reshape(1, -1)
    assert csv_lines(table, digits) == savetxt(table, digits)


def test_an_empty_table_is_no_lines():
    assert csv_lines(np.zeros((0, 4)), 9) == b""
