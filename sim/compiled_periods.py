"""The closed loop's common periods, many in one compiled call: a stretch of flight without Python.

A closed-loop period is JSBSim's ten steps, the sensors' samples, the estimator's ten steps and
one controller decision. Each part is compiled already (sim.jsbsim_native, sim.sensor_feed,
the C flight code through estimator.c_calls and airbrake.c_calls); what was left was the Python
between them, about 20 us a period: more than the sensors, the estimator and the controller together. `run_stretch` runs
period after period in one call, the same parts in the same order as sim.loop.fly's Python:

    for each step: the brake commands due (TruthFlight._due_command), JSBSim's step and its row
    the events and the flight's end in the new rows (sim.truth_kernels.scan_events)
    the sensors and the estimator (sim.sensor_feed._period_kernel)
    the decision from the estimate (fly: FlightState from altitude, velocity and pitch;
    AirbrakeComputer.decide, compiled; the no-data rule, airbrake.computer.no_data_holds_closed,
    on the C state's last accepted sample), or for the oracle from the truth's last row, queued
    with its delay and logged

through the lift-off too: the C pad steps lift off and fly on in the flight state they hold, and
the stretch goes on in it, with the pad air fixed at lift-off and the target made from it
(_air_at_lift_off); Python takes the same state afterwards (FlightEstimator.compiled_exit). It
returns to Python as soon as a period needs it (CompiledPeriods.run tells which):

- the next period would reach a sample of a sensor outside the bank that the estimator takes
  (a magnetometer is not taken: it is recorded when Python next runs, SensorFeed.finish) or the
  end of the sensors' noise plan (STOP: Python flies that period);
- the estimator's kernel stopped inside the period (a step it does not take: two samples of one
  sensor, a lift-off before the pad has three calibration blocks; PARTIAL, Python finishes the
  period's steps and decides);
- the flight ended (FINISHED), or an error (JSBSim stopped, NaN, the record full, a command that
  is not finite), which Python turns into the error the step-by-step loop raises.

tests/test_compiled_periods.py flies both ways and requires every record to be the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from airbrake import aim
from airbrake import c_calls as fc
from airbrake.c_calls import predictive_decision
from airbrake.computer import STATE_NAMES, no_data_holds_closed
from estimator import jitable
from estimator.barometric import STD_P_PA
from estimator.flight import COMPILED_FLIGHT, COMPILED_PAD, last_accepted_in_flight_state_s
from estimator.flight_layout import (
    BARO_P0,
    COAST,
    N_BARO,
    O_Q,
    O_SCALARS,
    PAD_LIFTED_OFF,
    PHASE,
    T0_K,
)
from sim import jsbsim_adapter, truth
from sim.errors import TellsimError
from sim.jsbsim_adapter import (
    BODY_VELOCITY_PROPERTIES,
    KG_PER_SLUG,
    M_PER_FT,
    N_PER_LBF,
    PROP_P,
    PROP_T,
    RAIL_FORCE_PROPERTIES,
    RAIL_WRITES,
    READ_PROPERTIES,
    jsbsim_stopped,
)
from sim.jsbsim_native import H_GET, H_SET
from sim.jsbsim_native_kernels import _call_double, _call_set_double, run_steps
from sim.precompiled import kernels_of
from sim.sensor_feed import EstimatorArrays, _period_kernel
from sim.truth import _H_SL, _SIM_TIME, _U_FPS
from sim.truth_kernels import pop_due_commands, scan_events, sensor_columns_into

jitable.register_all()  # the formulas the kernels call from the flight computer's Python (airbrake.aim)

# statuses
RAN_ALL, STOP, PARTIAL, FINISHED, E_STOPPED, E_NAN, E_COMMAND = range(7)
# the stretch's state, typed: one record each (a misspelt field is a typing error when the kernels
# compile); the Python objects own the arrays (CompiledPeriods), the kernels read and write them
F64, I64 = np.float64, np.int64
# the flight's state is the flight's own record (sim.truth.FLIGHT_STATE: rows, time, events, brake
# command, rail), flown on in place. The stretch's counters: log rows, periods decided, estimator
# steps done, the row that went NaN, and the estimator's clock at its last step
COUNTS = np.dtype(
    [("log_row", I64), ("control", I64), ("done", I64), ("nan_row", I64), ("est_time", F64)]
)  # fmt: skip
# the loop's constants
LOOP_CONSTANTS = np.dtype(
    [("ignition", F64), ("end_after", F64), ("half_step", F64), ("dt", F64), ("stop_time", F64), ("delay", F64),
     ("history_rows", F64), ("period_steps", F64), ("brake_node", F64)]
)  # fmt: skip
# what the loop needs around the decision: the estimator's air at the pad, the pitch's source, what
# the estimator knows, the oracle's (the C decision's own inputs: decision_in); for a lift-off inside
# the stretch, where the C pad steps' state holds the flight state (FlightEstimator.
# compiled_flight_in_pad) and what the target is made from (AirbrakeComputer.target_m); for the
# no-data rule, when the sources last accepted a sample outside the C state, and its timeout
DECISION_LOOP = np.dtype(
    [("p0", F64), ("t0", F64), ("pitch_mode", F64), ("phi_index", F64), ("burnout_known", F64), ("oracle", F64),
     ("pad_h", F64), ("flight_memory_at", F64), ("flight_constants_at", F64), ("o_baro", F64), ("n_baro", F64),
     ("target_from_air", F64), ("aim_official", F64), ("target_agl", F64), ("pad_elevation", F64),
     ("accepted_before", F64), ("no_data_timeout", F64)]
)  # fmt: skip
# the rail's constants (JsbsimRocket.rail_constants, in its order)
RAIL_CONSTANTS = np.dtype(
    [("length", F64), ("dir_n", F64), ("dir_e", F64), ("dir_d", F64), ("north_per_rad", F64), ("east_per_rad", F64),
     ("cos_lat0", F64), ("lat0", F64), ("lon0", F64), ("h0", F64), ("dt", F64)]
)  # fmt: skip
# rows of rail_rows: the handles rows of what the rail hold and ignition set and read (RAIL_WRITES, the
# body forces, the body velocities)
(R_THROTTLE, R_MAGNITUDE, R_X, R_Y, R_Z, R_RATE_ROT, R_POSITION_ROT, R_FORCES) = range(8)
R_UVW = R_FORCES + 9
PITCH_NONE, PITCH_STATE, PITCH_ATTITUDE = 0, 1, 2
_LAT, _LON = READ_PROPERTIES.index("position/lat-geod-rad"), READ_PROPERTIES.index("position/long-gc-rad")
_MASS = READ_PROPERTIES.index("inertia/mass-slugs")
_V_NORTH, _V_EAST, _V_DOWN = (READ_PROPERTIES.index(f"velocities/v-{axis}-fps") for axis in ("north", "east", "down"))
_WIND_NORTH, _WIND_EAST = (READ_PROPERTIES.index(f"atmosphere/total-wind-{axis}-fps") for axis in ("north", "east"))
_PRESSURE, _TEMPERATURE = READ_PROPERTIES.index(PROP_P), READ_PROPERTIES.index(PROP_T)
MAX_80_DEG = math.radians(80.0)
_kernels = kernels_of("sim.compiled_periods")  # run_stretch from Python: ahead-of-time code (sim.precompiled)
# the rules of the Python stepping (sim.truth, sim.jsbsim_adapter), compiled: one implementation each
_ignition_due = njit(cache=True)(truth.ignition_due)
_clamp_deployment = njit(cache=True)(jsbsim_adapter.clamp_deployment)
_rail_travel = njit(cache=True)(jsbsim_adapter.rail_travel_m)
_rail_reaction = njit(cache=True)(jsbsim_adapter.rail_reaction)
_NO_INTS = np.zeros(0, dtype=np.int64)


@njit(cache=True)
def _due_command(tf, queue, queue_state, half_step):
    """TruthFlight._due_command: the commands due by the step starting now (truth_kernels.pop_due_commands
    on the CommandQueue's ring and [head, count]); returns (whether to set it, the command), not
    when JSBSim already holds it. tf: the flight's FLIGHT_STATE record."""
    if queue_state[1] > 0:
        tf.command = pop_due_commands(queue, queue_state, tf.time, half_step, tf.command)
    if tf.command != tf.applied:  # NaN (nothing applied yet) differs from everything
        tf.applied = tf.command
        return True, tf.command
    return False, 0.0


@njit(cache=True)
def _pitch_rad(x, memory, mode, df, o_q):
    """FlightEstimator.pitch_rad: the pitch state, the gyro attitude's angle from vertical once
    launched (the compiled flight steps), else 0. df: the DECISION_LOOP record."""
    pitch_mode = df.pitch_mode
    if pitch_mode == PITCH_STATE:
        return x[int(df.phi_index)]
    if pitch_mode == PITCH_ATTITUDE and mode == COMPILED_FLIGHT:
        qw, qx, qy, qz = memory[o_q], memory[o_q + 1], memory[o_q + 2], memory[o_q + 3]
        cos_pitch = -2.0 * (qx * qz - qw * qy)
        c = 1.0 if not cos_pitch < 1.0 else cos_pitch  # Python's min(1.0, c), max(-1.0, .)
        c = -1.0 if not c > -1.0 else c
        return math.acos(c)
    return 0.0


@njit(cache=True)
def _air_at_lift_off(memory, df, decision_in):
    """The pad air the flight computer fixes at lift-off, from the flight state the C pad steps
    handed over (memory): the mean pad pressure of the calibrated barometers
    (FlightEstimator.ground_pressure_pa; the standard one with none, as CompiledPeriods.run takes
    it) and T0; unless the target is fixed (the oracle), the controller's target for that air
    (AirbrakeComputer.target_m's rule: airbrake.aim.air_target_m). df: the DECISION_LOOP record."""
    total, count = 0.0, 0
    o = int(df.o_baro)
    for b in range(int(df.n_baro)):
        p = memory[o + b * N_BARO + BARO_P0]
        if not math.isnan(p):
            total += p
            count += 1
    df.p0 = total / count if count > 0 else STD_P_PA
    df.t0 = memory[O_SCALARS + T0_K]
    if df.target_from_air != 0.0:
        lapse = decision_in[fc.D_AIR + fc.A_LAPSE]
        decision_in[fc.D_TARGET] = aim.air_target_m(
            df.target_agl, df.aim_official != 0.0, df.p0, df.t0, lapse, df.pad_elevation
        )


@njit(cache=True, inline="always")
def _rail_force_sum(get, handles, rail_rows, first):
    """aero + prop + weight of one body axis, summed in _apply_rail_force's order."""
    return (
        _call_double(get, handles[rail_rows[first]])
        + _call_double(get, handles[rail_rows[first + 1]])
        + _call_double(get, handles[rail_rows[first + 2]])
    )


@njit(cache=True)
def _rail_hold(handles, rail_rows, rf, row, tf):
    """JsbsimRocket.step's rail, after the step whose row this is: the travel along the rail
    (rail_travel_m, from the row's latitude, longitude and height); past the rail's length the
    rail lets go (_release_rail; the rail exit's time and speed into tf), else it holds
    (_apply_rail_force: cancel the forces across the rail, and along it while on the stop). rf, tf:
    the RAIL_CONSTANTS and FLIGHT_STATE records."""
    set_value, get = handles[H_SET], handles[H_GET]
    north = (row[_LAT] - rf.lat0) * rf.north_per_rad
    east = (row[_LON] - rf.lon0) * rf.east_per_rad * rf.cos_lat0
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
    rx, ry, rz = _rail_reaction(fx, fy, fz, row[_MASS], rf.dt, u, v, w, travel)
    _call_set_double(set_value, handles[rail_rows[R_X]], rx)
    _call_set_double(set_value, handles[rail_rows[R_Y]], ry)
    _call_set_double(set_value, handles[rail_rows[R_Z]], rz)


class JsbsimArrays(NamedTuple):
    """JSBSim from compiled code (sim.jsbsim_native.NativeStepper): the handles, the read nodes, the
    height-dependent wind and its constants."""

    handles: np.ndarray
    nodes: np.ndarray
    wind_varies: bool
    wind: np.ndarray


class RailArrays(NamedTuple):
    """The rail hold's handle rows (R_*) and constants (a RAIL_CONSTANTS record array of one)."""

    rows: np.ndarray
    constants: np.ndarray


class LoopArrays(NamedTuple):
    """The flight's record and loop state: raw JSBSim rows, flight_state (the TruthFlight's own
    state record, sim.truth.FLIGHT_STATE), counts (COUNTS),
    loop_constants (LOOP_CONSTANTS), each a record array of one, the command queue (the
    CommandQueue's ring of times and commands and its [head, count], read and appended to in place), the
    raw rows' indices of the read properties, and the rows' SENSOR_COLUMNS with how many rows are
    converted (TruthFlight.sensor_buffer, .converted: each row converted once)."""

    raw: np.ndarray
    flight_state: np.ndarray
    counts: np.ndarray
    loop_constants: np.ndarray
    queue: np.ndarray
    queue_state: np.ndarray
    raw_columns: np.ndarray
    sensor_columns: np.ndarray
    converted: np.ndarray


class DecisionArrays(NamedTuple):
    """The airbrake decision's state (airbrake.c_calls DS_*), this module's DECISION_LOOP record
    (an array of one), the C decision's inputs (D_*), its tables, and the control record written
    per period."""

    state: np.ndarray
    f: np.ndarray
    inputs: np.ndarray
    tables: np.ndarray
    control: np.ndarray


@njit(cache=True)
def run_stretch(max_periods, jsbsim, rail, loop, bank, estimator, x, P, decision):
    """Up to max_periods closed-loop periods (module docstring). The state arrays (the loop's
    flight_state, counts and queue, the bank's and the estimator's, the decision's state and control)
    carry everything in place (decision.inputs: the C decision's inputs, airbrake.c_calls D_*, its
    rules, vehicle, target and lapse rate filled in by the caller); returns (status, x, P, the last
    period's sensor columns, its bank starts, the estimator steps it ran, its truth steps)."""
    handles, nodes, wind_varies, wind = jsbsim
    rail_rows, rail_constants = rail
    raw, flight_state, counts, loop_constants, queue, queue_state, raw_columns, sensor_columns, converted = loop
    tf, cn, lf, rf, df = flight_state[0], counts[0], loop_constants[0], rail_constants[0], decision.f[0]
    mode, memory = estimator.mode, estimator.memory
    decision_state, decision_loop, decision_in, tables, control = decision
    half_step, dt = lf.half_step, lf.dt
    period_steps = int(lf.period_steps)
    brake_node = handles[int(lf.brake_node)]
    decision_out = np.zeros(2)
    columns = np.empty((0, 0))
    starts = _NO_INTS
    done = 0
    steps = 0
    cap = queue.shape[1]
    for _ in range(max_periods):
        first = tf.rows
        if (
            tf.time + period_steps * dt + 0.5 * dt >= lf.stop_time
            or first + period_steps > raw.shape[0]
            or queue_state[1] >= cap
        ):
            return STOP, x, P, columns, starts, done, steps  # Python flies it (and raises if the record is full)
        # -- JSBSim's steps, each after the commands due (TruthFlight._advance_plain)
        taken = 0
        while taken < period_steps:
            if tf.ignited == 0.0 and _ignition_due(tf.time, rf.dt):  # TruthFlight.step
                _call_set_double(handles[H_SET], handles[rail_rows[R_THROTTLE]], 1.0)
                tf.ignited = 1.0
            due, command = _due_command(tf, queue, queue_state, half_step)
            if due:
                if not math.isfinite(command):
                    return E_COMMAND, x, P, columns, starts, done, steps
                _call_set_double(handles[H_SET], brake_node, _clamp_deployment(command))
            if run_steps(handles, nodes, raw, first + taken, 1, wind_varies, wind) < 1:
                break
            row = raw[first + taken]
            taken += 1
            tf.time = row[_SIM_TIME] - lf.ignition
            if tf.on_rail != 0.0:
                _rail_hold(handles, rail_rows, rf, row, tf)
        kept, nan_row, seen, burnt, burnout_s, apogee_s = scan_events(
            raw,
            first,
            first + taken,
            lf.ignition,
            N_PER_LBF,
            tf.thrust_seen != 0.0,
            tf.burnt_out != 0.0,
            tf.apogee,
            lf.end_after,
        )
        tf.thrust_seen, tf.burnt_out, tf.apogee = (
            (1.0 if seen else 0.0),
            (1.0 if burnt else 0.0),
            apogee_s,
        )
        if not math.isnan(burnout_s):
            tf.burnout = burnout_s
        tf.rows = first + kept
        if nan_row >= 0:
            cn.nan_row = nan_row
            return E_NAN, x, P, columns, starts, done, steps
        n = tf.rows
        tf.time = raw[n - 1, _SIM_TIME] - lf.ignition
        finished = not math.isnan(apogee_s) and tf.time >= apogee_s + lf.end_after
        if taken < period_steps and not finished:
            return E_STOPPED, x, P, columns, starts, done, steps
        # -- the sensors and the estimator (SensorFeed.period)
        steps = kept
        start = max(0, min(first - int(lf.history_rows), n - 1))
        t_now = tf.time
        burnout_true = tf.burnout if not math.isnan(tf.burnout) else math.inf
        if converted[0] < n:
            sensor_columns_into(
                raw, converted[0], n, sensor_columns, raw_columns, lf.ignition, M_PER_FT, KG_PER_SLUG, N_PER_LBF
            )
            converted[0] = n
        columns, starts, done, x, P = _period_kernel(
            sensor_columns[:, start:n], steps, t_now, burnout_true, bank, estimator, x, P, cn.log_row
        )
        cn.log_row += done
        cn.done += done
        if done > 0:
            cn.est_time = columns[0, columns.shape[1] - steps + done - 1]
        if done < steps:
            return PARTIAL, x, P, columns, starts, done, steps  # Python steps the rest of the period
        if mode == COMPILED_PAD and memory[PAD_LIFTED_OFF] != 0.0:
            # the C pad steps lifted off and flew on in the flight state they hold: the stretch goes
            # on in it, with the air fixed at lift-off (Python takes the same state after the
            # stretch: FlightEstimator.compiled_exit)
            memory = memory[int(df.flight_memory_at) :]
            mode = COMPILED_FLIGHT
            estimator = EstimatorArrays(mode, memory, estimator.constants[int(df.flight_constants_at) :], estimator.log)
            _air_at_lift_off(memory, df, decision_in)
        # -- the decision (fly): from the estimate, or for the oracle from the truth; queued with its delay
        if df.oracle != 0.0:
            last = raw[n - 1]
            h = last[_H_SL] - df.pad_h
            vz = -(last[_V_DOWN] * M_PER_FT)
            dn = last[_V_NORTH] * M_PER_FT - last[_WIND_NORTH] * M_PER_FT
            de = last[_V_EAST] * M_PER_FT - last[_WIND_EAST] * M_PER_FT
            vh = math.sqrt(dn * dn + de * de)
            burnout = not math.isnan(tf.burnout)
            p0, t0 = raw[0, _PRESSURE], raw[0, _TEMPERATURE]  # the true air at the pad
        else:
            h, vz = x[0], x[1]
            pitch = abs(_pitch_rad(x, memory, mode, df, O_Q))
            pitch = MAX_80_DEG if MAX_80_DEG < pitch else pitch  # Python's min(|pitch|, 80 deg)
            vh = abs(vz) * math.tan(pitch)
            burnout = df.burnout_known != 0.0 or (mode == COMPILED_FLIGHT and memory[O_SCALARS + PHASE] == COAST)
            p0, t0 = df.p0, df.t0
        decision_in[fc.D_H], decision_in[fc.D_VZ], decision_in[fc.D_VH] = h, vz, vh
        decision_in[fc.D_BURNOUT] = 1.0 if burnout else 0.0
        decision_in[fc.D_AIR + fc.A_P0], decision_in[fc.D_AIR + fc.A_T0] = p0, t0
        if (
            df.oracle == 0.0
            and mode == COMPILED_FLIGHT
            and no_data_holds_closed(
                burnout,
                t_now,
                last_accepted_in_flight_state_s(df.accepted_before, memory, int(df.o_baro), int(df.n_baro)),
                df.no_data_timeout,
            )
        ):  # AirbrakeComputer.hold_closed
            decision_state[fc.DS_COMMANDED], decision_state[fc.DS_LAST_STATE] = 0.0, fc.S_NO_DATA
            command, predicted, code = 0.0, math.nan, fc.S_NO_DATA
        else:
            code = predictive_decision(decision_state, decision_in, tables, decision_out)
            command, predicted = decision_out[0], decision_out[1]
        tail = (queue_state[0] + queue_state[1]) % cap
        queue[0, tail], queue[1, tail] = t_now + lf.delay, command
        queue_state[1] += 1
        k = cn.control
        control[0, k], control[1, k], control[2, k], control[3, k] = t_now, command, predicted, code
        cn.control = k + 1
        if finished:
            return FINISHED, x, P, columns, starts, done, steps
    return RAN_ALL, x, P, columns, starts, done, steps


@dataclass
class Partial:
    """A period the compiled estimator steps left unfinished: its step times, each bank sensor's
    first sample of the period (SensorFeed._period_out's `starts`) and the steps done."""

    step_times: np.ndarray
    starts: np.ndarray
    done: int


class CompiledPeriods:
    """One closed-loop flight's stretches of compiled periods (sim.loop.fly): `for_flight` gives
    None when the flight's parts do not allow them (then every period is flown from Python)."""

    enabled = True  # False: every period from Python (the reference way)

    def __init__(
        self,
        flight,
        feed,
        estimator,
        recorder,
        brakes,
        computer,
        period_steps: int,
        g_pad: float,
        n_periods_max: int,
        oracle: bool = False,
    ):
        self.flight, self.feed, self.estimator, self.recorder, self.brakes = flight, feed, estimator, recorder, brakes
        native = flight.rocket.native
        self.native = native
        cfg = computer.controller
        self.counts = np.zeros(1, dtype=COUNTS)
        self.control = np.zeros((4, n_periods_max))
        self.raw_columns, ignition = flight.sensor_conversion[:2]
        dt = flight.scenario.dt_s
        self.loop_constants = np.zeros(1, dtype=LOOP_CONSTANTS)
        lf = self.loop_constants[0]  # (a structured array's element is a view of it)
        lf["ignition"] = ignition
        lf["end_after"] = flight.scenario.time_after_apogee_s - 1e-9
        lf["half_step"], lf["dt"] = 0.5 * dt + 1e-9, dt
        lf["delay"], lf["history_rows"], lf["period_steps"] = cfg.delay_s, feed.bank_history_rows, period_steps
        lf["brake_node"] = native.node_rows[flight.rocket.brake_command_property]
        rows = native.node_rows
        self.rail_rows = np.array(
            [rows[p] for p in (*RAIL_WRITES, *RAIL_FORCE_PROPERTIES, *BODY_VELOCITY_PROPERTIES)], dtype=np.int64
        )
        self.rail_constants = np.array([tuple(flight.rocket.rail_constants())], dtype=RAIL_CONSTANTS)
        state, inputs, self.tables = brakes.compiled
        self.decision_state, self.decision_in = state, inputs.copy()
        self.decision_loop = np.zeros(1, dtype=DECISION_LOOP)
        df = self.decision_loop[0]
        air = self.decision_in[fc.D_AIR :]
        air[fc.A_LAPSE], air[fc.A_G_PAD] = computer.estimator.lapse_rate_k_per_m, g_pad
        if oracle:  # the controller fed the truth, and the true air at the pad (fly)
            df["oracle"], df["pad_h"] = 1.0, flight.rocket.pad_reference[2]
            air[fc.A_LAPSE] = flight.scenario.atmosphere.lapse_rate_k_per_m
        df["target_from_air"] = not oracle and brakes.fixed_target_m is None
        df["aim_official"] = cfg.aim == "official"
        df["target_agl"], df["pad_elevation"] = cfg.target_agl_m, brakes.pad_elevation_m
        df["no_data_timeout"] = cfg.no_data_timeout_s
        model = estimator.model
        if "phi" in model.states:
            df["pitch_mode"], df["phi_index"] = PITCH_STATE, model.index("phi")
        elif estimator.config.projection == "attitude":
            df["pitch_mode"] = PITCH_ATTITUDE

    @classmethod
    def for_flight(
        cls,
        flight,
        feed,
        estimator,
        recorder,
        brakes,
        computer,
        period_steps: int,
        g_pad: float,
        n_periods_max: int,
        oracle: bool = False,
    ) -> CompiledPeriods | None:
        if (
            flight.rocket.native is None
            or brakes is None
            or brakes.compiled is None
            or not feed.compiled_periods_possible
        ):
            return None
        return cls(flight, feed, estimator, recorder, brakes, computer, period_steps, g_pad, n_periods_max, oracle)

    def run(self, pending, control: dict, stop_time_s: float) -> tuple[int, Partial | None]:
        """Fly compiled periods from now while each allows it (module docstring), ending before a
        period would reach stop_time_s (the next sample from outside the bank, the end of the noise
        plan). Returns (periods flown, the unfinished last period or None): with (0, None)
        nothing was flown, and the caller flies the next period from Python."""
        flight, feed, est = self.flight, self.feed, self.estimator
        entry = est.compiled_entry()
        if entry is None:
            return 0, None
        mode, x, P, memory, constants = entry
        cn, df = self.counts[0], self.decision_loop[0]  # views of the records
        self.counts[:] = 0
        cn["log_row"], cn["nan_row"], cn["est_time"] = self.recorder.k, -1, math.nan
        self.loop_constants[0]["stop_time"] = stop_time_s
        p0 = est.ground_pressure_pa  # fly's AirModel: fixed from lift-off on, unused before burnout
        df["p0"], df["t0"] = (p0 if p0 else STD_P_PA), est.ground_temperature_k  # standard: no calibration yet
        self.decision_in[fc.D_TARGET] = self.brakes.target_m(
            df["p0"], df["t0"], self.decision_in[fc.D_AIR + fc.A_LAPSE]
        )
        df["burnout_known"] = est.burnout_time_s is not None
        df["accepted_before"] = est.last_accepted_outside_compiled_s
        if mode == COMPILED_PAD:  # where the flight state is, for a lift-off in the stretch
            df["flight_memory_at"], df["flight_constants_at"] = est.compiled_flight_in_pad()
        df["o_baro"], df["n_baro"] = est.compiled_baro_rows()
        status, x, P, columns, starts, done, steps = _kernels.run_stretch(
            self.control.shape[1],
            JsbsimArrays(self.native.handles, self.native.nodes, self.native.wind_varies, self.native.wind),
            RailArrays(self.rail_rows, self.rail_constants),
            LoopArrays(
                flight.raw_buffer,
                flight.state,
                self.counts,
                self.loop_constants,
                pending.ring,
                pending.head_count,
                self.raw_columns,
                flight.sensor_buffer,
                flight.converted,
            ),
            feed.bank_arrays(),
            EstimatorArrays(mode, memory, constants, self.recorder.log),
            x,
            P,
            DecisionArrays(self.decision_state, self.decision_loop, self.decision_in, self.tables, self.control),
        )

        periods = int(cn["control"])
        if periods:
            c = self.control
            control["time_s"].extend(c[0, :periods].tolist())
            control["command"].extend(c[1, :periods].tolist())
            control["predicted_apogee_m"].extend(c[2, :periods].tolist())
            control["state"].extend(int(v) for v in c[3, :periods])
            self.brakes.commanded = float(self.decision_state[fc.DS_COMMANDED])
            self.brakes.last_state = STATE_NAMES[int(self.decision_state[fc.DS_LAST_STATE])]
        total_done = int(cn["done"])
        if total_done:
            est.compiled_exit(1, x, P, np.array([cn["est_time"]]))
            self.recorder.took_compiled(total_done)
        if status == E_NAN:
            t = flight.raw_buffer[int(cn["nan_row"]), _SIM_TIME] - self.loop_constants[0]["ignition"]
            raise TellsimError(f"JSBSim state became NaN at t = {t:.3f} s")
        if status == E_STOPPED:
            raise jsbsim_stopped()
        if status == E_COMMAND:
            raise TellsimError(f"airbrake command must be finite, got {flight.state[0]['command']}")
        if status == PARTIAL:
            return periods + 1, Partial(columns[0][columns.shape[1] - steps :], starts, done)
        return periods, None
