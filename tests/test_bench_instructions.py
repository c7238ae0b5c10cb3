"""scripts/bench_instructions.py reads callgrind_annotate's table right: the program's total, the
instructions of each shared object (functions of one object summed, whatever their source file),
and a flight as the difference of two runs, split into the parts a reader knows."""

from __future__ import annotations

from collections import Counter

from scripts import bench_instructions

ANNOTATED = """\
--------------------------------------------------------------------------------
Ir
--------------------------------------------------------------------------------
2,000,000 (100.0%)  PROGRAM TOTALS

--------------------------------------------------------------------------------
Ir                     file:function
--------------------------------------------------------------------------------
900,000 (45.00%)  ???:JSBSim::FGTable::GetValue(double) const [/venv/site-packages/jsbsim/_jsbsim.so]
300,000 (15.00%)  ./math/../sysdeps/ieee754/dbl-64/e_atan2.c:__ieee754_atan2_fma [/usr/lib/x86_64-linux-gnu/libm.so.6]
250,000 (12.50%)  ???:_ZN3sim7sensors12bank_kernels4emit [/c/tellsim_precompiled_flight_code.cpython-311-x86_64.so]
200,000 (10.00%)  ???:ts_predict_into [/repo/.flight_code_cache/libtellsim_computer-double-d30ac.so]
150,000 ( 7.50%)  ./malloc/./malloc/malloc.c:_int_free [/usr/lib/x86_64-linux-gnu/libc.so.6]
100,000 ( 5.00%)  ./malloc/./malloc/malloc.c:malloc [/usr/lib/x86_64-linux-gnu/libc.so.6]
 60,000 ( 3.00%)  Python/ceval.c:_PyEval_EvalFrameDefault [/usr/lib/libpython3.11.so.1.0]
 40,000 ( 2.00%)  ???:random_standard_normal [/venv/numpy/random/_generator.cpython-311-x86_64-linux-gnu.so]
"""


def test_the_annotated_table_is_summed_by_shared_object():
    total, by_object = bench_instructions.by_shared_object(ANNOTATED)
    assert total == 2_000_000
    assert by_object["libc.so.6"] == 250_000  # malloc's two functions, one object
    assert by_object["_jsbsim.so"] == 900_000
    assert sum(by_object.values()) == 2_000_000  # every function line counted once


def test_a_flight_is_the_difference_of_two_runs_in_the_parts_a_reader_knows():
    warm = (10_000_000, Counter({"_jsbsim.so": 4_000_000, "libpython3.11.so.1.0": 6_000_000}), 27273)
    flights = (
        10_000_000 + 2 * 1_500_000,
        Counter(
            {
                "_jsbsim.so": 4_000_000 + 2 * 900_000,
                "libm.so.6": 2 * 100_000,
                "libtellsim_computer-double-d30ac.so": 2 * 300_000,
                "libpython3.11.so.1.0": 6_000_000 + 2 * 200_000,
            }
        ),
        27273,
    )
    bare = (
        10_000_000 + 1_200_000,
        Counter({"_jsbsim.so": 4_000_000 + 1_100_000, "libpython3.11.so.1.0": 6_000_000 + 100_000}),
        27273,
    )
    text = bench_instructions.report(warm, flights, bare, flights=2, bare=1)
    assert "flight / JSBSim alone             1.250" in text  # 1.5 M / 1.2 M
    lines = {line[:66].strip(): line[66:].split() for line in text.splitlines()[5:]}
    assert lines["JSBSim (its library, the libm and libstdc++ it calls)"] == ["1.0", "0.833", "1.1"]  # 0.9 + 0.1 M
    assert lines["the C flight code (estimator, predictor, decision)"] == ["0.3", "0.250", "0.0"]
    assert lines["Python"] == ["0.2", "0.167", "0.1"]
