"""The pad and the rail in compiled code: `rail_hold` (JsbsimRocket.step's rail, after a step),
`settle_steps` (JsbsimRocket's settling steps on the pad, before the record starts) and
`rail_steps` (TruthFlight.advance's steps until the rail lets go). The closed loop's stretch
(sim.stretch_kernels) holds the rail with the same `rail_hold`; Python reaches rail_steps through
sim.precompiled (ahead-of-time code, no numba to load).
"""

from __future__ import annotations

from numba import njit

from sim import jsbsim_adapter, truth
from sim.jsbsim_adapter import M_PER_FT
from sim.jsbsim_native import H_GET, H_SET
from sim.jsbsim_native_kernels import _call_double, _call_set_double, run_steps
from sim.rail_layout import (
    LAT,
    LON,
    MASS,
    R_FORCES,
    R_MAGNITUDE,
    R_POSITION_ROT,
    R_RATE_ROT,
    R_THROTTLE,
    R_UVW,
    R_X,
    R_Y,
    R_Z,
)
from sim.truth import _H_SL, _SIM_TIME, _U_FPS

# the rules of the Python stepping (sim.truth, sim.jsbsim_adapter), compiled: one implementation each
ignition_due = njit(cache=True)(truth.ignition_due)
_rail_travel = njit(cache=True)(jsbsim_adapter.rail_travel_m)
_rail_reaction = njit(cache=True)(jsbsim_adapter.rail_reaction)


@njit(cache=True, inline="always")
def _rail_force_sum(get, handles, rail_rows, first):
    """aero + prop + weight of one body axis, summed in _apply_rail_force's order."""
    return (
        _call_double(get, handles[rail_rows[first]])
        + _call_double(get, handles[rail_rows[first + 1]])
        + _call_double(get, handles[rail_rows[first + 2]])
    )


@njit(cache=True)
def rail_hold(handles, rail_rows, rf, row, tf):
    """JsbsimRocket.step's rail, after the step whose row this is: the travel along the rail
    (rail_travel_m, from the row's latitude, longitude and height); past the rail's length the
    rail lets go (_release_rail; the rail exit's time and speed into tf), else it holds
    (_apply_rail_force: cancel the forces across the rail, and along it while on the stop). rf, tf:
    the RAIL_CONSTANTS and FLIGHT_STATE records."""
    set_value, get = handles[H_SET], handles[H_GET]
    north = (row[LAT] - rf.lat0) * rf.north_per_rad
    east = (row[LON] - rf.lon0) * rf.east_per_rad * rf.cos_lat0
    down = -(row[_H_SL] - rf.h0)
    travel = _rail_travel(north, east, down, rf.dir_n, rf.dir_e, rf.dir_d)
    if travel >= rf.length:
        _call_set_double(set_value, handles[rail_rows[R_MAGNITUDE]], 0.0)
        for r in (R_X, R_Y, R_Z):
            _call_set_double(set_value, handles[rail_rows[r]], 0.0)
        _call_set_double(set_value, handles[rail_rows[R_RATE_ROT]], 1.0)
        _call_set_double(set_value, handles[rail_rows[R_POSITION_ROT]], 1.0)
        tf.on_rail = 0.0
        tf.rail_exit = tf.time
        tf.rail_speed = row[_U_FPS] * M_PER_FT
        return
    fx = _rail_force_sum(get, handles, rail_rows, R_FORCES)
    fy = _rail_force_sum(get, handles, rail_rows, R_FORCES + 3)
    fz = _rail_force_sum(get, handles, rail_rows, R_FORCES + 6)
    u = _call_double(get, handles[rail_rows[R_UVW]])
    v = _call_double(get, handles[rail_rows[R_UVW + 1]])
    w = _call_double(get, handles[rail_rows[R_UVW + 2]])
    rx, ry, rz = _rail_reaction(fx, fy, fz, row[MASS], rf.dt, u, v, w, travel)
    _call_set_double(set_value, handles[rail_rows[R_X]], rx)
    _call_set_double(set_value, handles[rail_rows[R_Y]], ry)
    _call_set_double(set_value, handles[rail_rows[R_Z]], rz)


@njit(cache=True, inline="always")  # in the closed loop's 1 kHz steps
def ignite_if_due(handles, rail_rows, rf, tf):
    """TruthFlight.step's ignition: the motor lit on the first step that starts within half a step
    of t = 0 (ignition_due), once."""
    if tf.ignited == 0.0 and ignition_due(tf.time, rf.dt):
        _call_set_double(handles[H_SET], handles[rail_rows[R_THROTTLE]], 1.0)
        tf.ignited = 1.0


@njit(cache=True)
def rail_steps(jsbsim, rail, raw, flight_state, first_row, steps, ignition_sim_time):
    """Up to `steps` of TruthFlight.step with no brake command, while the rocket is on the pad or
    the rail: the ignition when due, JSBSim's step (run_steps: the wind written before it, the
    row read into raw[first_row + k] after it), the flight's clock from the row, the rail held or
    let go. Stops after the step the rail lets go, or when JSBSim stops (Run() false). Returns the
    steps taken; the caller scans their rows for the events and NaN (TruthFlight._scan_rows).
    jsbsim: JsbsimArrays; rail: RailArrays; flight_state: the flight's FLIGHT_STATE record array."""
    handles, nodes, wind_varies, wind = jsbsim
    rail_rows, rail_constants = rail
    tf, rf = flight_state[0], rail_constants[0]
    taken = 0
    while taken < steps and tf.on_rail != 0.0:
        ignite_if_due(handles, rail_rows, rf, tf)
        if run_steps(handles, nodes, raw, first_row + taken, 1, wind_varies, wind) < 1:
            break
        row = raw[first_row + taken]
        taken += 1
        tf.time = row[_SIM_TIME] - ignition_sim_time
        rail_hold(handles, rail_rows, rf, row, tf)
    return taken


@njit(cache=True)
def settle_steps(jsbsim, rail, row, flight_state, steps):
    """`steps` of JsbsimRocket.step before the flight's record starts (the rail reaction settling
    on the pad): the wind written before each run() and the row read after it (run_steps, into
    row[0], which nobody keeps), then the rail held, or let go (rail_hold; flight_state's on_rail
    says which). Returns the steps taken (fewer when JSBSim stopped: Run() false)."""
    handles, nodes, wind_varies, wind = jsbsim
    rail_rows, rail_constants = rail
    tf, rf = flight_state[0], rail_constants[0]
    for k in range(steps):
        if run_steps(handles, nodes, row, 0, 1, wind_varies, wind) < 1:
            return k
        if tf.on_rail != 0.0:
            rail_hold(handles, rail_rows, rf, row[0], tf)
    return steps
