"""What the airbrake's servo is asked to do (issue 21): the travel metrics against hand-counted
traces, and the hold rules that keep the nominal flight from chattering."""

from __future__ import annotations

import numpy as np
import pytest

from sim.actuator_metrics import actuator_metrics


@pytest.fixture(scope="module")
def flights_on_the_mean_day(tell):
    """Truth flights on fly's default day: the brakes commanded fully open from burnout."""
    from sim.dispersions import day_atmosphere, load_dispersions
    from sim.scenario import truth_scenario
    from sim.truth import brakes_from_burnout, fly_truth
    from tests.conftest import REPO

    day = day_atmosphere(*load_dispersions().mean_day(), tell.launch.elevation_m)
    return {
        "brakes_at_burnout": fly_truth(REPO, "tell", truth_scenario(tell, atmosphere=day), brakes_from_burnout(1.0))
    }


def _trace_record(position, dt):
    from sim.truth import TruthRecord

    n = len(position)
    columns = {
        "airbrake_pos": np.asarray(position),
        "airbrake_cmd": np.asarray(position),
        "dynamic_pressure_pa": np.zeros(n),
        "mach": np.zeros(n),
    }
    return TruthRecord(columns, {}, dt)


def test_travel_reversals_and_time_at_the_rate_limit_of_a_made_up_trace(tell):
    from dataclasses import replace

    dt, rate = 0.001, 2.0
    rocket = replace(tell, airbrakes=replace(tell.airbrakes, servo=None, rate_limit_per_s=rate))
    up = np.arange(0, 501) * rate * dt  # 0 -> 1 at the rate limit: 500 steps
    hold = np.ones(100)
    down = 1.0 - np.arange(1, 251) * 0.5 * rate * dt  # 1 -> 0.75 at half the rate: 250 steps
    jitter = 0.75 + 1e-12 * np.array([1, -1, 1])  # below MOVING: not motion
    trace = np.concatenate([up, hold, down, jitter, [0.7515]])  # a last step under the rate limit
    m = actuator_metrics(_trace_record(trace, dt), rocket)
    assert m["brake_travel_strokes"] == pytest.approx(1.0 + 0.25 + 0.0015, abs=1e-9)
    assert m["brake_reversals"] == 2  # up, down, up
    assert m["brake_time_at_rate_limit_s"] == pytest.approx(0.500, abs=1e-9)


def test_the_hold_rules_keep_the_nominal_flight_from_chattering(tell):
    """The servo model and the default hold rules against the constant-rate actuator without them,
    on fly's default day: the same points, a fraction of the travel (the README's before and after,
    scripts/plot_brake_travel.py)."""
    from dataclasses import replace

    from sim.closed_loop import closed_loop_flights, closed_loop_summary
    from sim.dispersions import load_dispersions
    from sim.sensors.suite import DEFAULT_SUITE, load_suite
    from tests.test_closed_loop import default_day, setup_for

    lapse = load_dispersions().mean_day()[2]
    suite = load_suite(DEFAULT_SUITE)
    summaries = {}
    before = replace(tell, airbrakes=replace(tell.airbrakes, servo=None))
    for name, rocket, holds in (
        ("none", before, dict(hold_deadband_m=0.0, hold_authority_m=0.0)),
        ("default", tell, dict()),
    ):
        results = closed_loop_flights(
            rocket, default_day(rocket), suite, 1, setup_for(tell, lapse, **holds), "closed", compare=False
        )
        summaries[name] = closed_loop_summary(results, rocket, "closed")
    held, free = summaries["default"], summaries["none"]
    assert held["brake_travel_strokes"] <= 1.5 and held["brake_reversals"] <= 20
    assert free["brake_travel_strokes"] > 3.0 and free["brake_reversals"] > 100
    assert abs(held["points"] - free["points"]) <= 0.3


def test_the_servo_opens_at_the_rate_its_torque_speed_line_gives(tell, flights_on_the_mean_day):
    """Against the closed form written here: where the servo opens at its limit, the rate is
    no_load (1 - M_h / M_stall) with M_h = q S dCd(position, Mach) lever of the step before
    (JSBSim's FCS runs before its aerodynamics), dCd interpolated here with numpy."""
    record = flights_on_the_mean_day["brakes_at_burnout"]
    c = record.columns
    servo, brakes = tell.airbrakes.servo, tell.airbrakes
    rows = np.array([np.interp(c["mach"], brakes.mach, row) for row in brakes.delta_cd])
    dcd = np.array([np.interp(p, brakes.deployment, rows[:, k]) for k, p in enumerate(c["airbrake_pos"])])
    moment = c["dynamic_pressure_pa"] * tell.reference_area_m2 * dcd * servo.hinge_lever_m
    expected = brakes.rate_limit_per_s * np.maximum(0.0, 1.0 - moment / servo.stall_torque_nm)
    rate = np.diff(c["airbrake_pos"]) / record.dt_s
    opening = (rate > 0.05) & (c["airbrake_cmd"][:-1] - c["airbrake_pos"][:-1] > 0.05)  # far from the command
    assert opening.sum() > 50
    assert np.max(np.abs(rate[opening] - expected[:-1][opening])) < 0.01 * brakes.rate_limit_per_s
    assert np.min(expected[:-1][opening]) < 0.8 * brakes.rate_limit_per_s  # the load slowed it down


def test_a_servo_too_weak_for_the_hinge_moment_stalls_and_costs_points(tell):
    """A 0.3 N m servo cannot open the brakes far at Mach 0.8: the flight records it stalled, and
    the official apogee overshoots where the 4 N m servo's hits the target."""
    from dataclasses import replace

    from sim.closed_loop import closed_loop_flights, closed_loop_summary
    from sim.dispersions import load_dispersions
    from sim.sensors.suite import DEFAULT_SUITE, load_suite
    from tests.test_closed_loop import default_day, setup_for

    weak = replace(tell, airbrakes=replace(tell.airbrakes, servo=replace(tell.airbrakes.servo, stall_torque_nm=0.3)))
    setup = setup_for(tell, load_dispersions().mean_day()[2])
    summaries = {}
    for name, rocket in (("nominal", tell), ("weak", weak)):
        results = closed_loop_flights(
            rocket, default_day(rocket), load_suite(DEFAULT_SUITE), 1, setup, "closed", compare=False
        )
        summaries[name] = closed_loop_summary(results, rocket, "closed")
    weak_s, nominal = summaries["weak"], summaries["nominal"]
    assert weak_s["brake_stalled_s"] > 1.0 and weak_s["brake_peak_hinge_to_stall"] > 0.95
    assert nominal["brake_stalled_s"] == 0.0 and nominal["brake_peak_hinge_to_stall"] < 1.0
    assert weak_s["apogee_official_agl_m"] > nominal["apogee_official_agl_m"] + 5.0
    assert weak_s["points"] < nominal["points"] - 2.0


def test_tune_trades_points_against_travel_at_the_stated_weight(monkeypatch):
    from sim import tuning

    rows = [{"points": "349.0", "brake_travel_strokes": "1.0"}, {"points": "347.0", "brake_travel_strokes": "3.0"}]
    monkeypatch.setattr(tuning, "run_campaign", lambda *args, **kwargs: rows)
    assert tuning._score(None, [0, 1], 1, None) == pytest.approx(348.0)
    assert tuning._score(None, [0, 1], 1, None, travel_weight=0.5) == pytest.approx(348.0 - 0.5 * 2.0)
    assert "hold_deadband" in tuning._names("predictive") and "hold_deadband" not in tuning._names("pid")
