"""What the airbrake's servo is asked to do (issue 21): the travel metrics against hand-counted
traces, and the hold rules that keep the nominal flight from chattering."""

from __future__ import annotations

import numpy as np
import pytest

from sim.actuator_metrics import actuator_metrics


def test_travel_reversals_and_time_at_the_rate_limit_of_a_made_up_trace():
    dt, rate = 0.001, 2.0
    up = np.arange(0, 501) * rate * dt                  # 0 -> 1 at the rate limit: 500 steps
    hold = np.ones(100)
    down = 1.0 - np.arange(1, 251) * 0.5 * rate * dt    # 1 -> 0.75 at half the rate: 250 steps
    jitter = 0.75 + 1e-12 * np.array([1, -1, 1])        # below MOVING: not motion
    trace = np.concatenate([up, hold, down, jitter, [0.7515]])    # a last step under the rate limit
    m = actuator_metrics(trace, dt, rate)
    assert m["brake_travel_strokes"] == pytest.approx(1.0 + 0.25 + 0.0015, abs=1e-9)
    assert m["brake_reversals"] == 2                    # up, down, up
    assert m["brake_time_at_rate_limit_s"] == pytest.approx(0.500, abs=1e-9)


def test_the_hold_rules_keep_the_nominal_flight_from_chattering(tell):
    """The default deadband (1 m) against none, on fly's default day: the same points, a fraction
    of the travel (the README's before and after)."""
    from sim.closed_loop import closed_loop_flights, closed_loop_summary
    from sim.sensors.suite import DEFAULT_SUITE, load_suite
    from tests.test_closed_loop import default_day, setup_for
    from sim.dispersions import load_dispersions

    lapse = load_dispersions().mean_day()[2]
    suite = load_suite(DEFAULT_SUITE)
    summaries = {}
    for name, holds in (("none", dict(hold_deadband_m=0.0)), ("default", dict())):
        results = closed_loop_flights(tell, default_day(tell), suite, 1, setup_for(tell, lapse, **holds), "closed",
                                      compare=False)
        summaries[name] = closed_loop_summary(results, tell, "closed")
    held, free = summaries["default"], summaries["none"]
    assert held["brake_travel_strokes"] <= 1.5 and held["brake_reversals"] <= 20
    assert free["brake_travel_strokes"] > 3.0 and free["brake_reversals"] > 100
    assert abs(held["points"] - free["points"]) <= 0.3
