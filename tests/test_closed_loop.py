"""The closed loop against the issue's acceptance bar, and its parts against truth."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from airbrake.controllers import ControllerConfig
from airbrake.model import AirModel, normal_gravity
from airbrake.predictor import FlightState, apogee_closed_form, apogee_rk4
from estimator.presets import DEFAULT_ESTIMATOR, preset
from sim.closed_loop import closed_loop_flights, closed_loop_summary
from sim.dispersions import day_atmosphere, load_dispersions
from sim.flight_computer import vehicle_model
from sim.loop import FlightComputerSetup, fly
from sim.scenario import truth_scenario
from sim.sensors.faults import parse_fault
from sim.sensors.sampling import sample_suite
from sim.sensors.suite import DEFAULT_SUITE, load_suite, with_faults
from sim.wind import Wind
from tests.conftest import REPO


def setup_for(tell, lapse_rate_k_per_m: float | None = None, **controller):
    """The default flight computer; `lapse_rate_k_per_m` the atmosphere it is configured for
    (default: the standard 0.0065, for the ISA day of truth_scenario's default)."""
    estimator = preset(DEFAULT_ESTIMATOR, pad_elevation_m=tell.launch.elevation_m)
    if lapse_rate_k_per_m is not None:
        estimator = replace(estimator, lapse_rate_k_per_m=lapse_rate_k_per_m)
    return FlightComputerSetup(
        estimator,
        ControllerConfig(target_agl_m=tell.target_apogee_agl_m, **controller),
        vehicle_model(tell),
        tell.launch.latitude_deg,
        tell.launch.elevation_m,
    )


def default_day(tell, **options):
    """A scenario on fly's default day: the campaign's mean launch day (sim.dispersions)."""
    return truth_scenario(
        tell, atmosphere=day_atmosphere(*load_dispersions().mean_day(), tell.launch.elevation_m), **options
    )


@pytest.fixture(scope="module")
def acceptance(tell):
    """The acceptance flights on the default day, each with its unbraked and oracle twins; the
    flight computer configured for the site's mean day, as `tellsim fly` flies it."""
    suite = load_suite(DEFAULT_SUITE)
    cases = {
        "nominal": (default_day(tell), suite, 1.0, 1.0),
        # wind from the south, the rail tilted north (downwind): weathercocking straightens the flight.
        "mismatch": (default_day(tell, wind=Wind(speed_mps=5.0, from_deg=180.0)), suite, 0.97, 1.05),
        "gps_baro1_failed": (
            default_day(tell),
            with_faults(suite, [parse_fault("gps:dropout@5"), parse_fault("baro1:dropout@5")]),
            1.0,
            1.0,
        ),
    }
    setup = setup_for(tell, load_dispersions().mean_day()[2])
    out = {}
    for name, (scenario, s, impulse, drag) in cases.items():
        results = closed_loop_flights(tell, scenario, s, 1, setup, "closed", impulse, drag)
        out[name] = (results, closed_loop_summary(results, tell, "closed"))
    return out


def test_nominal_flight_hits_the_target_on_the_official_altimeter(acceptance):
    _, s = acceptance["nominal"]
    assert s["scoring"] == "official"
    assert abs(s["apogee_official_agl_m"] - 3048.0) <= 3.0 and s["points"] >= 349.0
    assert s["points"] == pytest.approx(350 - 350 / (0.3 * 3048) * abs(3048 - s["apogee_official_agl_m"]))
    assert 1.05 * 3048.0 <= s["apogee_unbraked_official_agl_m"] <= 1.10 * 3048.0
    # the geometric apogee is 6 % higher on this warm day: the flight computer aimed at the reading
    assert s["apogee_agl_m"] > 3048.0 + 150.0


def test_wind_and_model_mismatch_within_10_m(acceptance):
    _, s = acceptance["mismatch"]
    assert abs(s["apogee_official_agl_m"] - 3048.0) <= 10.0
    assert s["apogee_unbraked_official_agl_m"] > 3048.0 + 20.0  # the flight needed the brakes


def test_gps_and_a_barometer_failed_mid_flight_within_15_m(acceptance):
    results, s = acceptance["gps_baro1_failed"]
    assert abs(s["apogee_official_agl_m"] - 3048.0) <= 15.0
    est = results["closed"].estimate.columns
    assert est["used_gps"][est["time_s"] > 5.1].sum() == 0 and est["used_baro1"][est["time_s"] > 5.1].sum() == 0


def test_points_lost_to_estimation_is_reported_and_the_oracle_is_no_worse(acceptance):
    closed, oracle = [], []
    for _, s in acceptance.values():
        assert s["points_lost_to_estimation"] == pytest.approx(s["points_oracle"] - s["points"])
        closed.append(s["points"])
        oracle.append(s["points_oracle"])
    assert np.mean(oracle) >= np.mean(closed) - 1e-9


def test_brakes_obey_the_flight_computer_rules(acceptance, tell):
    results, _ = acceptance["nominal"]
    main = results["closed"]
    c = main.record.columns
    burnout_est = main.estimate.events["burnout_time_s"]
    # never during boost (until the estimator saw burnout, plus the actuator delay)
    assert np.all(c["airbrake_cmd"][c["time_s"] < burnout_est] == 0.0)
    # never above the Mach limit (the controller's 0.8; truth Mach, a little margin for estimation)
    assert np.all(c["airbrake_cmd"][c["mach"] > 0.82] == 0.0)
    # closed again before apogee
    apogee = main.record.events["apogee_time_s"]
    assert np.all(c["airbrake_pos"][c["time_s"] > apogee - 0.2] < 0.05)
    assert c["airbrake_pos"].max() > 0.1


def test_predictors_against_jsbsim_along_the_coast(flights, tell):
    """From true states sampled along the coast (brakes stowed), each predictor's apogee error;
    RK4 is within 5 m from burnout on, the closed form within 40 m."""
    record = flights("nominal")
    c = record.columns
    veh = vehicle_model(tell)
    air = AirModel(
        float(c["pressure_pa"][0]),
        float(c["temperature_k"][0]),
        g_pad_mps2=normal_gravity(tell.launch.latitude_deg, tell.launch.elevation_m),
    )
    apogee = float(c["altitude_agl_m"].max())
    t = c["time_s"]
    errors = {"rk4": [], "closed_form": []}
    for ts in np.arange(record.events["burnout_time_s"], record.events["apogee_time_s"] - 0.5, 1.0):
        i = int(np.argmin(np.abs(t - ts)))
        vh = np.hypot(c["v_north_mps"][i] - c["wind_north_mps"][i], c["v_east_mps"][i] - c["wind_east_mps"][i])
        state = FlightState(float(c["altitude_agl_m"][i]), float(-c["v_down_mps"][i]), float(vh))
        errors["rk4"].append(apogee_rk4(state, 0.0, veh, air) - apogee)
        errors["closed_form"].append(apogee_closed_form(state, 0.0, veh, air) - apogee)
    assert max(abs(e) for e in errors["rk4"]) < 5.0
    assert max(abs(e) for e in errors["closed_form"]) < 40.0
    # and the RK4 prediction with brakes held open matches a flight with brakes held open
    braked = flights("full_brakes_constant_rate")  # fully open a second after burnout
    b = braked.columns
    i = int(np.argmin(np.abs(b["time_s"] - (braked.events["burnout_time_s"] + 1.0))))
    state = FlightState(
        float(b["altitude_agl_m"][i]),
        float(-b["v_down_mps"][i]),
        float(np.hypot(b["v_north_mps"][i], b["v_east_mps"][i])),
    )
    assert apogee_rk4(state, 1.0, veh, air) == pytest.approx(float(b["altitude_agl_m"].max()), abs=5.0)


FAULTS_OF_EVERY_KIND = (
    "accel:dropout@6-6.5",
    "accel:stuck@8-9",
    "gyro:spikes@2-20=0.5",
    "gyro:bias_step@3=0.01",
    "baro1:nan@10-12",
    "baro1:stuck@11-13",
    "baro2:saturation@14-14.2",
    "baro3:dropout@4-5",
    "baro3:stuck@4.5-7",
    "gps:dropout@8-12",
)


@pytest.mark.parametrize(
    "suite_file, faults",
    [(DEFAULT_SUITE, ()), (DEFAULT_SUITE.parent / "cheap.toml", ()), (DEFAULT_SUITE, FAULTS_OF_EVERY_KIND)],
    ids=["default", "cheap", "faults"],
)
def test_the_loop_in_open_mode_gives_the_post_hoc_samples(tell, suite_file, faults):
    """The loop's samples (the IMUs and barometers emitted sample by sample with their faults,
    sim.sensors.bank) are the stream's (sim.sensors.stream, on arrays, over the whole record), bit
    for bit; faults overlap (a stuck sensor under NaN, a stuck one after a dropout)."""
    suite = with_faults(load_suite(suite_file), [parse_fault(f) for f in faults])
    result = fly(REPO, "tell", truth_scenario(tell), "open", suite, 3, setup_for(tell))
    post_hoc = sample_suite(suite, result.record, 3)
    for sid, columns in post_hoc.items():
        for name, values in columns.items():
            assert np.array_equal(result.samples[sid][name], values, equal_nan=True), (sid, name)


def test_reported_apogee_with_brakes_held_closed_follows_rk4(flights, tell):
    """While the rules hold the brakes closed (Mach limit, retract), the reported apogee is the
    refreshed prediction: RK4 at each stretch's first decision, then the closed form plus RK4's
    last correction. Fed true states along a coast at 100 Hz and checked against RK4 computed here
    (a correction carried over from the Mach-limit stretch into the retract one was 29 m off)."""
    from airbrake.computer import AirbrakeComputer

    record = flights("nominal")
    c = record.columns
    veh = vehicle_model(tell)
    air = AirModel(
        float(c["pressure_pa"][0]),
        float(c["temperature_k"][0]),
        g_pad_mps2=normal_gravity(tell.launch.latitude_deg, tell.launch.elevation_m),
    )
    computer = AirbrakeComputer(ControllerConfig(target_agl_m=tell.target_apogee_agl_m), veh)
    t = c["time_s"]
    rows = np.nonzero((t >= record.events["burnout_time_s"]) & (t < record.events["apogee_time_s"]))[0][::10]
    reports = {"mach_limit": [], "retract": []}
    for i in rows:
        vh = np.hypot(c["v_north_mps"][i] - c["wind_north_mps"][i], c["v_east_mps"][i] - c["wind_east_mps"][i])
        state = FlightState(float(c["altitude_agl_m"][i]), float(-c["v_down_mps"][i]), float(vh))
        decision = computer.decide(state, True, air)
        if decision.state in reports:
            reports[decision.state].append((decision.predicted_apogee_m, apogee_rk4(state, 0.0, veh, air)))
    for rule, pairs in reports.items():
        assert len(pairs) > 20, rule
        reported, rk4 = np.array(pairs).T
        assert reported[0] == pytest.approx(rk4[0], abs=1e-6), rule  # a stretch starts with RK4
        assert np.max(np.abs(reported - rk4)) < 3.0, rule


@pytest.mark.parametrize("deployment", [0.0, 0.35, 1.0])
def test_rk4_predictor_agrees_with_an_adaptive_integration_of_its_model(tell, deployment):
    """The compiled RK4 (16 coarse steps) against scipy's adaptive RK45 at tight tolerance on the
    same point-mass model (the flight computer's drag table, air and gravity), stopped at v_z = 0."""
    import math

    from scipy.integrate import solve_ivp

    veh = vehicle_model(tell)
    air = AirModel(86500.0, 305.0, 0.0065, 9.791)

    def rhs(_, y):
        h, vz, vh = y
        speed = math.hypot(vz, vh)
        mach = speed / air.speed_of_sound(h)
        drag = air.density(h) * veh.cd_total(mach, deployment) * veh.reference_area_m2 / (2 * veh.coast_mass_kg)
        return [vz, -air.gravity(h) - drag * speed * vz, -drag * speed * vh]

    def top(_, y):
        return y[1]

    top.terminal, top.direction = True, -1
    for state in (FlightState(400.0, 250.0, 30.0), FlightState(1500.0, 150.0, 40.0), FlightState(2600.0, 60.0, 25.0)):
        exact = solve_ivp(
            rhs, (0.0, 60.0), [state.h_m, state.vz_mps, state.vh_mps], events=top, rtol=1e-10, atol=1e-8
        ).y_events[0][0][0]
        assert apogee_rk4(state, deployment, veh, air) == pytest.approx(exact, abs=0.3)
