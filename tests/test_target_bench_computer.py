"""target-bench of tellsim's own flight code: its calls in a closed-loop flight, replayed on the emulated
Cortex-M4F. The double build must give the host's results (to the last bits of newlib's pow, which is
not glibc's), the float build close ones, and both must be counted."""

from __future__ import annotations

import shutil

import pytest

pytest.importorskip("unicorn")
pytest.importorskip("capstone")
pytest.importorskip("elftools")
pytestmark = pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None, reason="needs gcc-arm-none-eabi")


@pytest.fixture(scope="module")
def recorded():
    from sim.closed_loop import closed_loop_flights
    from sim.flight_computer import default_flight
    from sim.target_bench_computer import recording

    rocket, scenario, suite, setup = default_flight()
    with recording() as rec:
        result = closed_loop_flights(rocket, scenario, suite, 1, setup, "closed", compare=False)["closed"]
    return rec, result


def _sample_of_calls(rec):
    """A few pad calls, the one that lifts off, flight calls in boost and in coast with barometers,
    and coast decisions."""
    from estimator.flight_layout import PAD_LIFTED_OFF

    pads = [c for c in rec.calls if c[0] == "pad"]
    lift_off = [c for c in pads if c[2][3][PAD_LIFTED_OFF] == 1.0]
    assert len(lift_off) == 1  # the C lifted off, in one pad call that flew on
    pad = pads[:3] + lift_off
    flight = [c for c in rec.calls if c[0] == "flight"]
    boost = [c for c in flight if 0.0 < c[1][0][0] < 2.0][:3]
    coast = [c for c in flight if 8.0 < c[1][0][0] < 12.0 and c[1][7].any()][:3]
    decisions = [c for c in rec.calls if c[0] == "decision" and c[1][1][3] == 1.0 and c[1][1][1] > 50.0][:12]
    return pad + boost + coast + decisions


def test_recording_does_not_change_the_flight(recorded):
    """The recorded flight (periods from Python) is the compiled one (sim.compiled_periods' claim)."""
    from tests.test_target_bench_computer import _closed_loop_apogee

    rec, result = recorded
    assert {kind for kind, _, _ in rec.calls} == {"pad", "flight", "decision"}
    assert float(result.record.columns["altitude_agl_m"].max()) == _closed_loop_apogee()


def _closed_loop_apogee() -> float:
    from sim.closed_loop import closed_loop_flights
    from sim.flight_computer import default_flight

    rocket, scenario, suite, setup = default_flight()
    result = closed_loop_flights(rocket, scenario, suite, 1, setup, "closed", compare=False)["closed"]
    return float(result.record.columns["altitude_agl_m"].max())


def test_the_target_builds_replay_the_hosts_calls(recorded, tmp_path):
    from sim.target_bench_computer import Recording, cross_compile_computer, replay

    rec, _ = recorded
    sample = Recording(_sample_of_calls(rec))
    double = replay(cross_compile_computer("double", tmp_path), sample)
    single = replay(cross_compile_computer("float", tmp_path), sample)
    assert double["decisions"] == single["decisions"] == 12
    assert double["calls_compared"]["pad"] == 4
    # IEEE doubles on both: the same results, up to newlib's pow in the last bits
    assert double["worst_height_error_m"] < 1e-9 and double["worst_command_error"] < 1e-9
    # single precision: centimetres at worst over a call, the same decisions to 1e-3 of a deployment
    assert 0.0 < single["worst_height_error_m"] < 0.05
    assert single["worst_command_error"] < 1e-3
    # doubles are emulated in software on the M4F: several times the cycles of floats
    assert single["estimator_step_cycles_mean"] * 4 < double["estimator_step_cycles_mean"]
    assert single["code_bytes"] < double["code_bytes"]
