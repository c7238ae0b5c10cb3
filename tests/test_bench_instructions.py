"""scripts/bench_instructions.py reads callgrind's profile right: the program's total, the
instructions each shared object ran itself (a call's inclusive cost not counted twice), and a
flight as the difference of two runs, split into the parts a reader knows."""

from __future__ import annotations

from collections import Counter

from scripts import bench_instructions

# a callgrind profile as its format has it: names compressed to ids, an object first named by a
# call (cob=), and each call's inclusive cost after its calls= line
PROFILE = """\
# callgrind format
version: 1
positions: line
events: Ir
summary: 1900

ob=(1) /venv/site-packages/jsbsim/_jsbsim.so
fl=(1) ???
fn=(1) JSBSim::FGFDMExec::Run()
0 600
cob=(2) /usr/lib/x86_64-linux-gnu/libm.so.6
cfi=(2) ./math/e_atan2.c
cfn=(2) __ieee754_atan2_fma
calls=10 0
0 300
+2 100

ob=(2)
fl=(2)
fn=(2)
0 300

ob=(3) /repo/.flight_code_cache/libtellsim_computer-double-d30ac.so
fl=(3) ???
fn=(3) ts_predict_into
0 500
cob=(4) /usr/lib/x86_64-linux-gnu/libc.so.6
cfn=(4) malloc
calls=2 0
* 400

ob=(4)
fl=(4)
fn=(4)
-1 400
totals: 1900
"""


def test_a_profile_is_summed_by_the_shared_object_that_ran_the_code():
    total, by_object = bench_instructions.by_shared_object(PROFILE.splitlines(keepends=True))
    assert total == 1900
    assert by_object == Counter(
        {"_jsbsim.so": 700, "libm.so.6": 300, "libtellsim_computer-double-d30ac.so": 500, "libc.so.6": 400}
    )  # each call's inclusive cost (300, 400) left out: the callee's lines count it
    assert sum(by_object.values()) == total


def test_a_flight_is_the_difference_of_two_runs_in_the_parts_a_reader_knows():
    warm = (10_000_000, Counter({"_jsbsim.so": 4_000_000, "libpython3.11.so.1.0": 6_000_000}), 27273)
    flights = (
        10_000_000 + 2 * 1_500_000,
        Counter(
            {
                "_jsbsim.so": 4_000_000 + 2 * 900_000,
                "libstdc++.so.6.0.30": 2 * 100_000,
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
    assert lines["JSBSim (its library and the C++ library it calls)"] == ["1.0", "0.833", "1.1"]  # 0.9 + 0.1 M
    assert lines["the C flight code (estimator, predictor, decision)"] == ["0.3", "0.250", "0.0"]
    assert lines["Python"] == ["0.2", "0.167", "0.1"]
