"""The JSBSim truth model against independent calculations written here, not copied from the code.

- a 1-D point-mass integration (scipy solve_ivp) of thrust, mass flow and drag from the motor file
  and the drag table, with the atmosphere and gravity written out in this file;
- the motor file's impulse, burn time and propellant mass;
- closed-form checks of the specific force and the air data the model computes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sim.atmosphere import Atmosphere
from sim.scenario import truth_scenario
from sim.truth import fly_truth
from tests.conftest import REPO

# Constants typed in here on purpose (independent of sim/): CODATA R, dry-air molar mass, g0.
R_GAS = 8.314462618
M_AIR = 0.0289644
G0 = 9.80665
R_GEOPOTENTIAL = 6356766.0


def normal_gravity_mps2(lat_deg: float, h_m: float) -> float:
    """WGS84 Somigliana normal gravity with the free-air gradient (includes centrifugal)."""
    s2 = math.sin(math.radians(lat_deg)) ** 2
    g_surface = 9.7803253359 * (1 + 0.00193185265241 * s2) / math.sqrt(1 - 0.00669437999013 * s2)
    return g_surface - 3.086e-6 * h_m


def read_motor_csv(path):
    rows = []
    for line in open(path):
        parts = line.replace('"', "").split(",")
        try:
            rows.append((float(parts[0]), float(parts[1])))
        except (ValueError, IndexError):
            continue
    t, f = np.array(rows).T
    return np.concatenate([[0.0], t]), np.concatenate([[0.0], f])


def barometric(h_msl, t_ground, p_ground, lapse, h_pad):
    h_geo = R_GEOPOTENTIAL * h_msl / (R_GEOPOTENTIAL + h_msl)
    h_geo_pad = R_GEOPOTENTIAL * h_pad / (R_GEOPOTENTIAL + h_pad)
    temperature = t_ground - lapse * (h_geo - h_geo_pad)
    pressure = p_ground * (temperature / t_ground) ** (G0 * M_AIR / (R_GAS * lapse))
    return temperature, pressure


def point_mass_apogee(tell):
    """Vertical 1-D flight: m dv/dt = F - D - m g, mass falling with impulse delivered."""
    t_curve, f_curve = read_motor_csv(REPO / "aircraft/tell/data/AeroTech_M2400T.csv")
    impulse_cum = np.concatenate([[0.0], np.cumsum(np.diff(t_curve) * 0.5 * (f_curve[1:] + f_curve[:-1]))])
    total_impulse = impulse_cum[-1]
    m0 = tell.airframe_mass_kg + tell.motor.total_mass_kg
    m_prop = tell.motor.propellant_mass_kg
    area = math.pi * (tell.diameter_m / 2) ** 2
    h_pad = tell.launch.elevation_m
    h_geo_pad = R_GEOPOTENTIAL * h_pad / (R_GEOPOTENTIAL + h_pad)
    t_ground = 288.15 - 0.0065 * h_geo_pad
    p_ground = 101325.0 * (t_ground / 288.15) ** (G0 * M_AIR / (R_GAS * 0.0065))
    lat = tell.launch.latitude_deg

    def thrust(t):
        return float(np.interp(t, t_curve, f_curve, right=0.0))

    def impulse(t):
        # exact integral of the piecewise-linear curve up to t
        i = min(max(np.searchsorted(t_curve, t) - 1, 0), len(t_curve) - 2)
        if t >= t_curve[-1]:
            return total_impulse
        dt = t - t_curve[i]
        slope = (f_curve[i + 1] - f_curve[i]) / (t_curve[i + 1] - t_curve[i])
        return impulse_cum[i] + f_curve[i] * dt + 0.5 * slope * dt * dt

    def rhs(t, y):
        h, v = y
        m = m0 - m_prop * impulse(t) / total_impulse
        temperature, pressure = barometric(h_pad + h, t_ground, p_ground, 0.0065, h_pad)
        rho = pressure * M_AIR / (R_GAS * temperature)
        mach = abs(v) / math.sqrt(1.4 * R_GAS * temperature / M_AIR)
        cd = float(np.interp(mach, tell.cd_mach, tell.cd_power_off))
        drag = 0.5 * rho * v * abs(v) * area * cd
        g = normal_gravity_mps2(lat, h_pad + h)
        a = (thrust(t) - drag) / m - g
        if h <= 0.0 and v <= 0.0 and a < 0.0:  # sitting on the pad until thrust exceeds weight
            return [0.0, 0.0]
        return [v, a]

    def apogee(t, y):
        return y[1] if t > 1.0 else 1.0

    apogee.terminal = True
    apogee.direction = -1
    sol = solve_ivp(rhs, (0.0, 60.0), [0.0, 0.0], events=apogee, rtol=1e-9, atol=1e-9, max_step=0.01)
    return sol.y_events[0][0][0], sol.t_events[0][0], total_impulse, t_curve, f_curve


def test_vertical_apogee_matches_independent_point_mass(tell, flights):
    record = flights("vertical")
    apogee_1d, t_apogee_1d, *_ = point_mass_apogee(tell)
    apogee = record.columns["altitude_agl_m"].max()
    assert apogee == pytest.approx(apogee_1d, rel=0.01)
    assert record.events["apogee_time_s"] == pytest.approx(t_apogee_1d, rel=0.01)


def test_integrated_thrust_equals_motor_file_impulse(flights):
    record = flights("nominal")
    _, _, total_impulse, *_ = (None, None, *read_impulse())
    delivered = np.trapezoid(record.columns["thrust_n"], record.columns["time_s"])
    assert delivered == pytest.approx(total_impulse, rel=0.005)


def read_impulse():
    t, f = read_motor_csv(REPO / "aircraft/tell/data/AeroTech_M2400T.csv")
    return (float(np.trapezoid(f, t)), t, f)


def test_burnout_time_and_mass_match_motor_file(tell, flights):
    record = flights("nominal")
    _, t_curve, f_curve = read_impulse()
    # the curve's last crossing of the 1 N burnout threshold, by linear interpolation
    k = np.nonzero(f_curve >= 1.0)[0][-1]
    t_threshold = t_curve[k] + (f_curve[k] - 1.0) / (f_curve[k] - f_curve[k + 1]) * (t_curve[k + 1] - t_curve[k])
    assert record.events["burnout_time_s"] == pytest.approx(t_threshold, abs=0.01)
    liftoff = tell.airframe_mass_kg + tell.motor.total_mass_kg
    assert record.columns["mass_kg"][0] == pytest.approx(liftoff, abs=1e-3)
    assert record.at_event("mass_kg", "burnout_time_s") == pytest.approx(
        liftoff - tell.motor.propellant_mass_kg, abs=2e-3
    )


def test_accelerometer_truth_on_pad_reads_plus_one_g_along_the_rail(tell, flights):
    c = flights("nominal").columns
    pad = c["time_s"] < -0.1
    g = normal_gravity_mps2(tell.launch.latitude_deg, tell.launch.elevation_m)
    elevation = math.radians(tell.launch.rail_elevation_deg)
    assert np.allclose(c["specific_force_x_mps2"][pad], g * math.sin(elevation), rtol=1e-3)
    assert np.allclose(c["specific_force_z_mps2"][pad], -g * math.cos(elevation), rtol=2e-3)
    # The rail freezes attitude in inertial space; Earth's 0.004 deg/s rotation tilts it by ~0.004 deg
    # over the pad time (amplified ~10x near vertical), i.e. < 1e-3 m/s^2 sideways.
    assert np.allclose(c["specific_force_y_mps2"][pad], 0.0, atol=1e-3)


def test_coast_specific_force_is_drag_over_mass(tell, flights):
    """After burnout the accelerometer reads -qbar S CD(M) / m along the axis (closed form)."""
    for key in ("nominal", "full_brakes"):
        c = flights(key).columns
        for t in (6.0, 12.0, 18.0):
            i = int(np.argmin(abs(c["time_s"] - t)))
            cd = np.interp(c["mach"][i], tell.cd_mach, tell.cd_power_off)
            cd += tell.airbrakes.delta_cd_at(c["airbrake_pos"][i], c["mach"][i])
            expected = -c["dynamic_pressure_pa"][i] * tell.reference_area_m2 * cd / c["mass_kg"][i]
            assert c["specific_force_x_mps2"][i] == pytest.approx(expected, rel=0.01, abs=0.01)


def test_air_data_follow_the_barometric_formula_with_custom_lapse_rate(tell):
    atmosphere = Atmosphere(
        ground_temperature_k=305.0,
        ground_pressure_pa=86500.0,
        lapse_rate_k_per_m=0.0085,
        pad_elevation_m=tell.launch.elevation_m,
    )
    record = fly_truth(REPO, "tell", truth_scenario(tell, atmosphere=atmosphere))
    c = record.columns
    temperature, pressure = barometric(c["altitude_msl_m"], 305.0, 86500.0, 0.0085, tell.launch.elevation_m)
    assert np.allclose(c["temperature_k"], temperature, atol=1e-6)
    assert np.allclose(c["pressure_pa"], pressure, atol=0.05)
    sound = np.sqrt(1.4 * R_GAS * temperature / M_AIR)
    flying = c["airspeed_mps"] > 1.0
    assert np.allclose(c["mach"][flying], c["airspeed_mps"][flying] / sound[flying], rtol=1e-6)
    rho = pressure * M_AIR / (R_GAS * temperature)
    assert np.allclose(c["dynamic_pressure_pa"], 0.5 * rho * c["airspeed_mps"] ** 2, rtol=1e-6, atol=1e-6)


def _official(tell, record) -> float:
    from sim.dispersions import day_atmosphere, load_dispersions
    from sim.official_altimeter import official_reading

    day = day_atmosphere(*load_dispersions().mean_day(), tell.launch.elevation_m)
    return official_reading(record, tell, day, 1).apogee_agl_m


def test_unbraked_apogee_reads_5_to_10_percent_above_target_on_the_mean_day(tell, flights):
    apogee = _official(tell, flights("mean_day"))
    assert 1.05 * tell.target_apogee_agl_m <= apogee <= 1.10 * tell.target_apogee_agl_m


def test_full_brakes_from_burnout_lower_the_official_apogee_by_15_percent(tell, flights):
    unbraked = _official(tell, flights("mean_day"))
    braked = _official(tell, flights("mean_day_full_brakes"))
    assert braked <= 0.85 * unbraked
    assert braked < tell.target_apogee_agl_m - 300.0  # "well below" target: authority to spare


def test_airbrake_actuator_never_exceeds_its_rate_limit(tell, flights):
    """The actuator without a servo (a constant rate limit; the servo's loaded rate is checked in
    tests/test_airbrake_travel.py); with it, never above the no-load rate either."""
    servo = flights("full_brakes").columns["airbrake_pos"]
    assert np.max(np.abs(np.diff(servo))) / 0.001 <= tell.airbrakes.rate_limit_per_s * (1 + 1e-9)
    record = flights("full_brakes_constant_rate")
    c = record.columns
    rate = np.abs(np.diff(c["airbrake_pos"])) / record.dt_s
    assert rate.max() <= tell.airbrakes.rate_limit_per_s * (1 + 1e-9)
    # it does move at the limit, and reaches full deployment in 1 / rate seconds after burnout
    assert rate.max() >= 0.99 * tell.airbrakes.rate_limit_per_s
    t_full = c["time_s"][np.argmax(c["airbrake_pos"] >= 0.999)]
    assert t_full - record.events["burnout_time_s"] == pytest.approx(
        1.0 / tell.airbrakes.rate_limit_per_s + tell.airbrakes.lag_time_constant_s, abs=0.06
    )
    assert np.all(c["airbrake_pos"][c["time_s"] < record.events["burnout_time_s"]] == 0.0)


def test_crosswind_weathercocks_the_rocket_upwind(flights):
    calm, windy = flights("nominal"), flights("crosswind_7")  # wind from the east, rail points north
    cw = windy.columns
    after = (cw["time_s"] > windy.events["rail_exit_time_s"] + 0.5) & (cw["time_s"] < windy.events["burnout_time_s"])
    # body axis and flight path swing east, into the wind, during the boost
    assert np.all(cw["v_east_mps"][after] > 0.0)
    assert cw["v_east_mps"][after][-1] > 10.0 + cw["v_east_mps"][after][0]
    i_calm, i_windy = calm.apogee_index, windy.apogee_index
    assert cw["east_m"][i_windy] > 100.0
    assert cw["pitch_from_vertical_deg"][i_windy] > calm.columns["pitch_from_vertical_deg"][i_calm]
    assert cw["altitude_agl_m"][i_windy] < calm.columns["altitude_agl_m"][i_calm]


def _zero_crossings(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    i = np.flatnonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


def test_the_pitch_oscillation_after_rail_exit_has_the_closed_form_short_period(tell, flights):
    """The weathercocking in a 5 m/s headwind is the rigid body's short-period mode: each full
    period of the pitch rate over the first 3.2 s off the rail is 2 pi / omega_d with, at its
    middle (the truth's dynamic pressure qbar, airspeed V and mass m), the normal force at the CP
    and the pitch damping about the CG (Etkin & Reid, Dynamics of Flight, 4th ed., 6.3):

        omega_n^2 = qbar S CNa (x_cp - x_cg) / I_yy,   omega_d^2 = omega_n^2 - ((c_q + c_a) / 2)^2
        c_q = -qbar S d^2 Cmq / (2 V I_yy) (pitch damping),  c_a = qbar S CNa / (m V) (the path's lift)

    with the CG and I_yy built here from the parts (the airframe about its CG, the motor case as a
    thin tube, the grain as a solid cylinder, each moved to the CG by the parallel-axis theorem).
    Full periods (crossing k to k + 2): the gravity turn's mean pitch rate shifts the crossings and
    alternates the half periods. RocketPy's periods are 5-14 % shorter on the same file (README,
    Validation)."""
    record = flights("headwind_5")
    c = record.columns
    t_exit = record.events["rail_exit_time_s"]
    window = (c["time_s"] >= t_exit) & (c["time_s"] <= t_exit + 3.2)
    crossings = _zero_crossings(c["time_s"][window], c["q_rad_s"][window])
    assert len(crossings) >= 10
    m = tell.motor
    area, d = math.pi * tell.diameter_m**2 / 4.0, tell.diameter_m
    ratios = []
    for k in range(len(crossings) - 2):
        t_mid, period = 0.5 * (crossings[k] + crossings[k + 2]), crossings[k + 2] - crossings[k]
        qbar, speed, mass = (
            np.interp(t_mid, c["time_s"], c[n]) for n in ("dynamic_pressure_pa", "airspeed_mps", "mass_kg")
        )
        grain = mass - tell.airframe_mass_kg - m.case_mass_kg
        x_cg = (tell.airframe_mass_kg * tell.airframe_cg_m + (m.case_mass_kg + grain) * m.centre_m) / mass
        r = 0.5 * m.diameter_m
        inertia = (
            tell.airframe_iyy_kgm2
            + tell.airframe_mass_kg * (tell.airframe_cg_m - x_cg) ** 2
            + m.case_mass_kg * (r**2 / 2.0 + m.length_m**2 / 12.0)
            + grain * (r**2 / 4.0 + m.length_m**2 / 12.0)
            + (m.case_mass_kg + grain) * (m.centre_m - x_cg) ** 2
        )
        cna = tell.normal_force_slope_per_rad
        omega_n2 = qbar * area * cna * (tell.cp_m - x_cg) / inertia
        c_q = -qbar * area * d * d * tell.pitch_damping_cmq / (2.0 * speed * inertia)
        c_a = qbar * area * cna / (mass * speed)
        omega_d = math.sqrt(omega_n2 - (0.5 * (c_q + c_a)) ** 2)
        ratios.append(period * omega_d / (2.0 * math.pi))
    assert len(ratios) >= 8
    assert max(abs(x - 1.0) for x in ratios) < 0.05
    assert abs(float(np.mean(ratios)) - 1.0) < 0.02


def test_rail_holds_attitude_and_releases_at_rail_length(tell, flights):
    record = flights("crosswind_7")
    c = record.columns
    on = c["on_rail"] == 1.0
    assert np.allclose(c["pitch_from_vertical_deg"][on], 90.0 - tell.launch.rail_elevation_deg, atol=1e-3)
    travel = np.sqrt(c["north_m"] ** 2 + c["east_m"] ** 2 + c["up_m"] ** 2)
    i_exit = np.argmax(~on)
    assert travel[i_exit - 1] < tell.launch.rail_length_m <= travel[i_exit] + 1e-6
    assert 25.0 < record.events["rail_exit_speed_mps"] < 40.0


def test_attitude_columns_match_jsbsims_own_direction_cosine_matrix(tell):
    """The record's quaternion, Euler angles and pitch from vertical (rebuilt from JSBSim's Euler
    angles) against get_propagate().get_Tl2b() read at the same steps, in a crosswind so that
    roll, pitch and yaw all move."""
    from scipy.spatial.transform import Rotation

    from sim.truth import TruthFlight
    from sim.wind import Wind

    scenario = truth_scenario(tell, wind=Wind(speed_mps=7.0, from_deg=90.0))
    flight = TruthFlight(REPO, "tell", scenario)
    propagate = flight.rocket._fdm.get_propagate()
    tl2b = {}
    while flight.time_s < 6.0:
        flight.step()
        if flight.rows % 97 == 0:
            tl2b[flight.rows - 1] = np.array(propagate.get_Tl2b())
    c = flight.record().columns
    for row, matrix in tl2b.items():
        quat = [c["q_x"][row], c["q_y"][row], c["q_z"][row], c["q_w"][row]]
        body_to_ned = Rotation.from_quat(quat).as_matrix()
        assert np.allclose(body_to_ned.T, matrix, atol=1e-6), row
        body_x_up = -matrix[0, 2]
        assert c["pitch_from_vertical_deg"][row] == pytest.approx(math.degrees(math.acos(body_x_up)), abs=1e-4)
        assert c["roll_deg"][row] == pytest.approx(math.degrees(math.atan2(matrix[1, 2], matrix[2, 2])), abs=1e-4)
        assert c["yaw_deg"][row] == pytest.approx(math.degrees(math.atan2(matrix[0, 1], matrix[0, 0])) % 360, abs=1e-4)
    assert len(tl2b) > 50


def test_quaternion_from_euler_angles_agrees_with_scipy():
    """The record's compiled Euler ZYX -> quaternion against scipy's Rotation, over all angles."""
    from scipy.spatial.transform import Rotation

    from sim.truth_kernels import euler_zyx_to_quaternion

    rng = np.random.default_rng(7)
    phi, theta, psi = rng.uniform(-math.pi, math.pi, 5000), rng.uniform(-1.57, 1.57, 5000), rng.uniform(0, 6.28, 5000)
    q = euler_zyx_to_quaternion(phi, theta, psi)
    reference = Rotation.from_euler("ZYX", np.column_stack([psi, theta, phi])).as_quat()  # x, y, z, w
    reference *= np.where(reference[:, 3:4] < 0, -1.0, 1.0)
    assert np.allclose(q.T, reference[:, [3, 0, 1, 2]], rtol=0.0, atol=1e-15)
    assert np.all(q[0] >= 0.0)


def test_window_columns_converted_on_read_equal_the_whole_records(tell):
    """A closed-loop window converts its columns lazily; each must equal the same rows of the
    eagerly converted record, and the window must list the record's columns in order."""
    from sim.truth import TruthFlight

    flight = TruthFlight(REPO, "tell", truth_scenario(tell))
    while flight.time_s < 1.5:  # past ignition and rail exit, so on_rail changes inside
        flight.step()
    start = flight.rows - 1600
    assert 0 < start
    window = flight.window(start).columns
    whole = flight.record().columns
    assert list(window) == list(whole)
    assert window["on_rail"][0] == 1.0 and window["on_rail"][-1] == 0.0
    assert "mach" in window and "no_such_column" not in window
    for name in reversed(list(whole)):
        assert np.array_equal(window[name], whole[name][start:]), name
    with pytest.raises(KeyError):
        window["no_such_column"]
