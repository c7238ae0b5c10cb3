"""TruthFlight.advance (runs of fdm.run() between brake commands, events found in the rows
afterwards) against stepping one step at a time (TruthFlight.step, JsbsimRocket.step), and the
per-row event rules on rows made up by hand."""

from __future__ import annotations

import math
from collections import deque
from pathlib import Path

import numpy as np
import pytest

from sim.errors import TellsimError
from sim.jsbsim_adapter import N_PER_LBF, READ_PROPERTIES
from sim.scenario import truth_scenario
from sim.truth import CommandQueue, TruthFlight
from sim.truth_kernels import scan_events
from sim.wind import Wind

REPO = Path(__file__).resolve().parent.parent
COL = {name: i for i, name in enumerate(READ_PROPERTIES)}


def brake_commands(dt_s: float) -> list[tuple[float, float]]:
    """Commands every 7 steps from 4 s on (so they fall inside the 10-step runs), deployment
    going up and down."""
    return [(4.0 + 7 * k * dt_s, 0.5 + 0.5 * math.sin(0.05 * k)) for k in range(1500)]


@pytest.mark.parametrize(
    "wind", [None, Wind(speed_mps=6.0, from_deg=250.0, profile_exponent=0.15)], ids=["calm", "wind_growing_with_height"]
)
def test_advance_in_runs_equals_stepping_one_step_at_a_time(tell, wind):
    """advance() writes the height-dependent wind before each run() as step() does."""
    scenario = truth_scenario(tell, wind=wind, time_after_apogee_s=0.0123)
    dt = scenario.dt_s
    commands = brake_commands(dt)

    by_runs = TruthFlight(REPO, "tell", scenario)
    queue = CommandQueue(4)  # small: it grows as commands are queued faster than they fall due
    for command in commands:
        queue.append(command)
    while not by_runs.finished:
        by_runs.advance(10, queue)

    by_steps = TruthFlight(REPO, "tell", scenario)
    left = deque(commands)
    held = None
    while not by_steps.finished:
        due = None
        while left and left[0][0] <= by_steps.time_s + 0.5 * dt + 1e-9:
            due = left.popleft()[1]
        if due is not None and due != held:
            held = due
            by_steps.step(due)
        else:
            by_steps.step()

    a, b = by_runs.record(), by_steps.record()
    assert a.events == b.events
    assert set(a.events) >= {"burnout_time_s", "apogee_time_s", "rail_exit_time_s"}
    assert (
        a.events["apogee_time_s"] + 0.0123 - 1e-9 <= a.columns["time_s"][-1] < a.events["apogee_time_s"] + 0.0123 + dt
    )
    assert np.max(a.columns["airbrake_cmd"]) > 0.9  # the commands did reach JSBSim
    if wind is not None:  # and so did the wind: stronger aloft than at 10 m
        assert np.hypot(a.columns["wind_north_mps"][-1], a.columns["wind_east_mps"][-1]) > 1.5 * wind.speed_mps
    for name in a.columns:
        assert np.array_equal(a.columns[name], b.columns[name], equal_nan=True), name


def rows(thrust_lbf, v_down_fps, h_m=None, t0=10.0, dt=0.001) -> np.ndarray:
    n = len(thrust_lbf)
    raw = np.zeros((n, len(READ_PROPERTIES)))
    raw[:, COL["simulation/sim-time-sec"]] = t0 + dt * np.arange(1, n + 1)
    raw[:, COL["propulsion/engine/thrust-lbs"]] = thrust_lbf
    raw[:, COL["velocities/v-down-fps"]] = v_down_fps
    raw[:, COL["position/h-sl-meters"]] = 1000.0 if h_m is None else h_m
    return raw


def test_event_rules_on_made_up_rows():
    one_newton_lbf = 1.0 / N_PER_LBF
    thrust = [0.0, 0.0, 2.0, 300.0, 1.5 * one_newton_lbf, 0.9 * one_newton_lbf, 0.0, 0.0, 0.0, 0.0]
    v_down = [0.0, 0.0, -1.0, -50.0, -40.0, -3.0, -1.0, 0.5, 1.0, 2.0]
    raw = rows(thrust, v_down)
    # all at once: burnout at row 5 (first below 1 N after thrust was seen), apogee at row 7
    kept, nan_row, seen, burnt, burnout_s, apogee_s = scan_events(
        raw, 0, 10, 10.0, N_PER_LBF, False, False, math.nan, 0.0015
    )
    assert (nan_row, seen, burnt) == (-1, True, True)
    assert burnout_s == pytest.approx(0.006) and apogee_s == pytest.approx(0.008)
    assert kept == 10  # the flight ends at t >= apogee + 1.5 ms: row 9 (t = 10 ms)
    kept_short = scan_events(raw, 0, 10, 10.0, N_PER_LBF, False, False, math.nan, 0.0)[0]
    assert kept_short == 8  # ends on the apogee row itself

    # in two pieces, the state carried over, the same events
    first = scan_events(raw, 0, 4, 10.0, N_PER_LBF, False, False, math.nan, 0.0)
    assert first == (4, -1, True, False, first[4], first[5]) and math.isnan(first[4]) and math.isnan(first[5])
    second = scan_events(raw, 4, 10, 10.0, N_PER_LBF, True, False, math.nan, 0.0)
    assert second[0] == 4 and second[4] == pytest.approx(0.006) and second[5] == pytest.approx(0.008)

    # ascending before any thrust: no burnout, so no apogee either
    none = scan_events(rows([0.0] * 5, [1.0] * 5), 0, 5, 10.0, N_PER_LBF, False, False, math.nan, 0.0)
    assert none[:4] == (5, -1, False, False) and math.isnan(none[5])

    # a NaN height stops the scan at its row
    h = np.full(10, 1000.0)
    h[3] = math.nan
    assert scan_events(rows(thrust, v_down, h), 0, 10, 10.0, N_PER_LBF, False, False, math.nan, 0.0)[:2] == (4, 3)


def test_a_flight_too_short_to_reach_apogee_is_a_clear_error(tell):
    flight = TruthFlight(REPO, "tell", truth_scenario(tell, max_time_s=5.0))
    with pytest.raises(TellsimError, match="did not reach apogee within max_time_s = 5.0 s"):
        while not flight.finished:
            flight.advance(10)
    assert 4.9 < flight.time_s <= 5.0 + 1e-9  # every row it could hold was flown and kept
    assert len(flight.record()) == flight.rows


def test_the_command_queue_takes_what_is_due_in_order_across_its_ring_and_when_it_grows():
    """CommandQueue and pop_due_commands (the one rule for Python's stepping and the compiled
    stretches) against a plain list: every command due within half a step is taken, the last
    one taken is in force, the ring wraps and grows without losing the order."""
    from sim.truth_kernels import pop_due_commands

    queue, reference = CommandQueue(3), []
    command, expected, half_step = 0.0, 0.0, 0.0005 + 1e-9
    t_next = 0.0
    for k in range(200):
        for _ in range(k % 4):  # 0 to 3 appended a step: the ring of 3 wraps and must grow
            item = (t_next, (k * 37 % 11) / 10.0)
            queue.append(item)
            reference.append(item)
            t_next += 0.0007
        time_s = 0.001 * k
        if len(queue):
            command = float(pop_due_commands(queue.ring, queue.head_count, time_s, half_step, command))
        while reference and reference[0][0] <= time_s + half_step:
            expected = reference.pop(0)[1]
        assert command == expected
        assert list(queue) == reference
        assert queue.next_time_s == (reference[0][0] if reference else math.inf)
    assert queue.ring.shape[1] > 3


def test_a_flight_off_its_rail_before_ignition_is_stepped_on_not_waited_on():
    """The compiled pad and rail steps (sim.rail_kernels.rail_steps) stop as soon as the rail has
    let go. A flight off its rail before the motor is lit (no real rail does that: one is at least
    0.5 m; made so here by hand) must then be stepped from Python: advance() once took no steps
    there and asked again, for ever. In a child process, so that a hang fails the test."""
    import subprocess
    import sys

    code = f"""
import sys
sys.path.insert(0, {str(REPO)!r})
from sim.model_files import DEFAULT_ROCKET
from sim.rocket import load_rocket
from sim.scenario import truth_scenario
from sim.truth import TruthFlight
flight = TruthFlight({str(REPO)!r}, "tell", truth_scenario(load_rocket(DEFAULT_ROCKET)))
flight.rocket.on_rail = False
print(flight.advance(50), flight.events.get("ignition_time_s"))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["50", "None"]  # 50 steps on the pad, the motor not yet lit


def _settled_python(rocket, steps: int) -> None:
    """JsbsimRocket._settle as it was: `steps` Python steps."""
    for _ in range(steps):
        rocket.step()


@pytest.mark.parametrize(
    "wind, rail_m",
    [(None, None), (Wind(speed_mps=6.0, from_deg=250.0, profile_exponent=0.15), None), (None, 1e-12)],
    ids=["calm", "wind_growing_with_height", "a_rail_that_lets_go_while_settling"],
)
def test_the_pads_settling_steps_in_compiled_code_leave_jsbsim_where_python_steps_leave_it(
    tell, monkeypatch, wind, rail_m
):
    """The hundred steps that settle the rail's reaction before the record starts run in compiled
    code (sim.rail_kernels.settle_steps): every property the truth reads, and whether the rail
    still holds, equal the Python steps' to the bit, after the settling and 300 steps on. The
    made-up rail (1e-12 m) lets go in the first step of the settling."""
    from sim.jsbsim_adapter import JsbsimRocket

    scenario = truth_scenario(tell, wind=wind)
    if rail_m is not None:
        import dataclasses

        scenario = dataclasses.replace(scenario, launch=dataclasses.replace(scenario.launch, rail_length_m=rail_m))

    def fly(settle) -> tuple[np.ndarray, bool]:
        with monkeypatch.context() as m:
            if settle is not None:
                m.setattr(JsbsimRocket, "_settle", settle)
            flight = TruthFlight(REPO, "tell", scenario)
        assert flight.rocket.native is not None, flight.rocket.native_unavailable
        rows = [flight.rocket.read()]
        held = flight.rocket.on_rail
        flight.advance(300)
        rows.append(flight.rocket.read())
        return np.array(rows), held

    compiled, held_compiled = fly(None)
    python, held_python = fly(_settled_python)
    assert held_compiled == held_python == (rail_m is None)
    assert np.array_equal(compiled, python, equal_nan=True)
