"""The closed loop's common periods, many in one compiled call: a stretch of flight without Python.

A closed-loop period is JSBSim's ten steps, the sensors' samples, the estimator's ten steps and
one controller decision. Each part is compiled already (sim.jsbsim_native, sim.sensor_feed,
the C flight code through estimator.c_calls and airbrake.c_calls); what was left was the Python
between them, about 20 us a period: more than the sensors, the estimator and the controller together. `run_stretch` runs
period after period in one call, the same parts in the same order as sim.loop.fly's Python:

    for each step: the brake commands due (TruthFlight._due_command), JSBSim's step and its row
    the events and the flight's end in the new rows (sim.truth._scan_events)
    the sensors and the estimator (sim.sensor_feed._period_kernel)
    the decision from the estimate (fly: FlightState from altitude, velocity and pitch;
    AirbrakeComputer.decide, compiled), or for the oracle from the truth's last row, queued with
    its delay and logged

and returns to Python as soon as a period needs it (CompiledPeriods.run tells which):

- the next period would reach a sample of a sensor outside the bank (the GPS, a faulted sensor)
  or the end of the sensors' noise plan (STOP: Python flies that period);
- the estimator's kernel stopped inside the period (lift-off, or on the pad a rejected or bad sample: PARTIAL,
  Python finishes the period's steps and decides);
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

from airbrake import c_calls as fc
from airbrake.c_calls import predictive_decision
from airbrake.computer import STATE_NAMES
from estimator.flight import COMPILED_FLIGHT, COMPILED_PAD
from estimator.flight_layout import COAST, O_Q, O_SCALARS, PAD_LIFTED_OFF, PHASE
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
from sim.jsbsim_native import H_GET, H_SET, _call_double, _call_set_double, run_steps
from sim.sensor_feed import EstimatorArrays, _period_kernel
from sim.truth import _H_SL, _SIM_TIME, _U_FPS, RawConversion, _scan_events

# statuses
RAN_ALL, STOP, PARTIAL, FINISHED, E_STOPPED, E_NAN, E_COMMAND = range(7)
# rows of the flight's float state (truth_f)
(
    T_TIME,
    T_THRUST_SEEN,
    T_BURNT_OUT,
    T_APOGEE,
    T_BURNOUT,
    T_COMMAND,
    T_APPLIED,
    T_IGNITED,
    T_ON_RAIL,
    T_RAIL_EXIT,
    T_RAIL_SPEED,
    T_EST_TIME,
    N_TRUTH_F,
) = range(13)
# rows of rail_rows: the handles rows of what the rail hold and ignition set and read (RAIL_WRITES, the
# body forces, the body velocities), and of rail_f (JsbsimRocket.rail_constants)
(R_THROTTLE, R_MAGNITUDE, R_X, R_Y, R_Z, R_RATE_ROT, R_POSITION_ROT, R_FORCES) = range(8)
R_UVW = R_FORCES + 9
(F_LENGTH, F_DIR_N, F_DIR_E, F_DIR_D, F_NORTH_PER_RAD, F_EAST_PER_RAD, F_COS_LAT0, F_LAT0, F_LON0, F_H0, F_DT) = range(
    11
)
# rows of the int state (counts)
C_ROWS, C_LOG_ROW, C_QUEUE_HEAD, C_QUEUE_COUNT, C_CONTROL, C_DONE, C_NAN_ROW, N_COUNTS = range(8)
# rows of the loop's constants (loop_f)
(
    L_IGNITION,
    L_END_AFTER,
    L_HALF_STEP,
    L_DT,
    L_STOP_TIME,
    L_DELAY,
    L_HISTORY_ROWS,
    L_PERIOD_STEPS,
    L_BRAKE_NODE,
    N_LOOP_F,
) = range(10)
# rows of what the loop needs around the decision (decision_f): the estimator's air at the pad, the
# pitch's source, what the estimator knows, the oracle's (the C decision's own inputs: decision_in)
(P_P0, P_T0, P_PITCH_MODE, P_PHI_INDEX, P_BURNOUT_KNOWN, P_ORACLE, P_PAD_H, N_DECISION_F) = range(8)
PITCH_NONE, PITCH_STATE, PITCH_ATTITUDE = 0, 1, 2
_LAT, _LON = READ_PROPERTIES.index("position/lat-geod-rad"), READ_PROPERTIES.index("position/long-gc-rad")
_MASS = READ_PROPERTIES.index("inertia/mass-slugs")
_V_NORTH, _V_EAST, _V_DOWN = (READ_PROPERTIES.index(f"velocities/v-{axis}-fps") for axis in ("north", "east", "down"))
_WIND_NORTH, _WIND_EAST = (READ_PROPERTIES.index(f"atmosphere/total-wind-{axis}-fps") for axis in ("north", "east"))
_PRESSURE, _TEMPERATURE = READ_PROPERTIES.index(PROP_P), READ_PROPERTIES.index(PROP_T)
MAX_80_DEG = math.radians(80.0)
# the rules of the Python stepping (sim.truth, sim.jsbsim_adapter), compiled: one implementation each
_ignition_due = njit(cache=True)(truth.ignition_due)
_clamp_deployment = njit(cache=True)(jsbsim_adapter.clamp_deployment)
_rail_travel = njit(cache=True)(jsbsim_adapter.rail_travel_m)
_rail_reaction = njit(cache=True)(jsbsim_adapter.rail_reaction)
_NO_INTS = np.zeros(0, dtype=np.int64)


@njit(cache=True)
def _due_command(truth_f, queue, counts, half_step):
    """TruthFlight._due_command: pop every queued (time, command) due by the step starting now;
    returns (whether to set it, the command), not when JSBSim already holds it."""
    cap = queue.shape[1]
    while counts[C_QUEUE_COUNT] > 0 and queue[0, counts[C_QUEUE_HEAD]] <= truth_f[T_TIME] + half_step:
        truth_f[T_COMMAND] = queue[1, counts[C_QUEUE_HEAD]]
        counts[C_QUEUE_HEAD] = (counts[C_QUEUE_HEAD] + 1) % cap
        counts[C_QUEUE_COUNT] -= 1
    if truth_f[T_COMMAND] != truth_f[T_APPLIED]:  # NaN (nothing applied yet) differs from everything
        truth_f[T_APPLIED] = truth_f[T_COMMAND]
        return True, truth_f[T_COMMAND]
    return False, 0.0


@njit(cache=True)
def _pitch_rad(x, memory, mode, decision_f, o_q):
    """FlightEstimator.pitch_rad: the pitch state, the gyro attitude's angle from vertical once
    launched (the compiled flight steps), else 0."""
    pitch_mode = decision_f[P_PITCH_MODE]
    if pitch_mode == PITCH_STATE:
        return x[int(decision_f[P_PHI_INDEX])]
    if pitch_mode == PITCH_ATTITUDE and mode == COMPILED_FLIGHT:
        qw, qx, qy, qz = memory[o_q], memory[o_q + 1], memory[o_q + 2], memory[o_q + 3]
        cos_pitch = -2.0 * (qx * qz - qw * qy)
        c = 1.0 if not cos_pitch < 1.0 else cos_pitch  # Python's min(1.0, c), max(-1.0, .)
        c = -1.0 if not c > -1.0 else c
        return math.acos(c)
    return 0.0


@njit(cache=True, inline="always")
def _rail_force_sum(get, handles, rail_rows, first):
    """aero + prop + weight of one body axis, summed in _apply_rail_force's order."""
    return (
        _call_double(get, handles[rail_rows[first]])
        + _call_double(get, handles[rail_rows[first + 1]])
        + _call_double(get, handles[rail_rows[first + 2]])
    )


@njit(cache=True)
def _rail_hold(handles, rail_rows, rail_f, row, truth_f):
    """JsbsimRocket.step's rail, after the step whose row this is: the travel along the rail
    (rail_travel_m, from the row's latitude, longitude and height); past the rail's length the
    rail lets go (_release_rail; the rail exit's time and speed into truth_f), else it holds
    (_apply_rail_force: cancel the forces across the rail, and along it while on the stop)."""
    set_value, get = handles[H_SET], handles[H_GET]
    north = (row[_LAT] - rail_f[F_LAT0]) * rail_f[F_NORTH_PER_RAD]
    east = (row[_LON] - rail_f[F_LON0]) * rail_f[F_EAST_PER_RAD] * rail_f[F_COS_LAT0]
    down = -(row[_H_SL] - rail_f[F_H0])
    travel = _rail_travel(north, east, down, rail_f[F_DIR_N], rail_f[F_DIR_E], rail_f[F_DIR_D])
    if travel >= rail_f[F_LENGTH]:
        _call_set_double(set_value, handles[rail_rows[R_MAGNITUDE]], 0.0)
        for r in (R_X, R_Y, R_Z):
            _call_set_double(set_value, handles[rail_rows[r]], 0.0)
        _call_set_double(set_value, handles[rail_rows[R_RATE_ROT]], 1.0)
        _call_set_double(set_value, handles[rail_rows[R_POSITION_ROT]], 1.0)
        truth_f[T_ON_RAIL] = 0.0
        truth_f[T_RAIL_EXIT] = truth_f[T_TIME]
        truth_f[T_RAIL_SPEED] = row[_U_FPS] * M_PER_FT
        return
    fx = _rail_force_sum(get, handles, rail_rows, R_FORCES)
    fy = _rail_force_sum(get, handles, rail_rows, R_FORCES + 3)
    fz = _rail_force_sum(get, handles, rail_rows, R_FORCES + 6)
    u = _call_double(get, handles[rail_rows[R_UVW]])
    v = _call_double(get, handles[rail_rows[R_UVW + 1]])
    w = _call_double(get, handles[rail_rows[R_UVW + 2]])
    rx, ry, rz = _rail_reaction(fx, fy, fz, row[_MASS], rail_f[F_DT], u, v, w, travel)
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
    """The rail hold's handle rows (R_*) and constants (F_*: JsbsimRocket.rail_constants)."""

    rows: np.ndarray
    constants: np.ndarray


class LoopArrays(NamedTuple):
    """The flight's record and loop state: raw JSBSim rows, truth_f (T_*), counts (C_*), loop_f
    (L_*), the command queue (times, commands) and the raw rows' indices of the read properties."""

    raw: np.ndarray
    truth_f: np.ndarray
    counts: np.ndarray
    loop_f: np.ndarray
    queue: np.ndarray
    raw_columns: np.ndarray


class DecisionArrays(NamedTuple):
    """The airbrake decision's state (airbrake.c_calls DS_*), this module's P_* scalars, the C
    decision's inputs (D_*), its tables, and the control record written per period."""

    state: np.ndarray
    f: np.ndarray
    inputs: np.ndarray
    tables: np.ndarray
    control: np.ndarray


@njit(cache=True)
def run_stretch(max_periods, jsbsim, rail, loop, bank, estimator, x, P, decision):
    """Up to max_periods closed-loop periods (module docstring). The state arrays (the loop's
    truth_f, counts and queue, the bank's and the estimator's, the decision's state and control)
    carry everything in place (decision.inputs: the C decision's inputs, airbrake.c_calls D_*, its
    rules, vehicle, target and lapse rate filled in by the caller); returns (status, x, P, the last
    period's sensor columns, its bank starts, the estimator steps it ran, its truth steps)."""
    handles, nodes, wind_varies, wind = jsbsim
    rail_rows, rail_f = rail
    raw, truth_f, counts, loop_f, queue, raw_columns = loop
    mode, memory = estimator.mode, estimator.memory
    decision_state, decision_f, decision_in, tables, control = decision
    half_step, dt = loop_f[L_HALF_STEP], loop_f[L_DT]
    period_steps = int(loop_f[L_PERIOD_STEPS])
    brake_node = handles[int(loop_f[L_BRAKE_NODE])]
    decision_out = np.zeros(2)
    columns = np.empty((0, 0))
    starts = _NO_INTS
    done = 0
    steps = 0
    cap = queue.shape[1]
    for _ in range(max_periods):
        first = counts[C_ROWS]
        if (
            truth_f[T_TIME] + period_steps * dt + 0.5 * dt >= loop_f[L_STOP_TIME]
            or first + period_steps > raw.shape[0]
            or counts[C_QUEUE_COUNT] >= cap
        ):
            return STOP, x, P, columns, starts, done, steps  # Python flies it (and raises if the record is full)
        # -- JSBSim's steps, each after the commands due (TruthFlight._advance_plain)
        taken = 0
        while taken < period_steps:
            if truth_f[T_IGNITED] == 0.0 and _ignition_due(truth_f[T_TIME], rail_f[F_DT]):  # TruthFlight.step
                _call_set_double(handles[H_SET], handles[rail_rows[R_THROTTLE]], 1.0)
                truth_f[T_IGNITED] = 1.0
            due, command = _due_command(truth_f, queue, counts, half_step)
            if due:
                if not math.isfinite(command):
                    return E_COMMAND, x, P, columns, starts, done, steps
                _call_set_double(handles[H_SET], brake_node, _clamp_deployment(command))
            if run_steps(handles, nodes, raw, first + taken, 1, wind_varies, wind) < 1:
                break
            row = raw[first + taken]
            taken += 1
            truth_f[T_TIME] = row[_SIM_TIME] - loop_f[L_IGNITION]
            if truth_f[T_ON_RAIL] != 0.0:
                _rail_hold(handles, rail_rows, rail_f, row, truth_f)
        kept, nan_row, seen, burnt, burnout_s, apogee_s = _scan_events(
            raw,
            first,
            first + taken,
            loop_f[L_IGNITION],
            N_PER_LBF,
            truth_f[T_THRUST_SEEN] != 0.0,
            truth_f[T_BURNT_OUT] != 0.0,
            truth_f[T_APOGEE],
            loop_f[L_END_AFTER],
        )
        truth_f[T_THRUST_SEEN], truth_f[T_BURNT_OUT], truth_f[T_APOGEE] = (
            (1.0 if seen else 0.0),
            (1.0 if burnt else 0.0),
            apogee_s,
        )
        if not math.isnan(burnout_s):
            truth_f[T_BURNOUT] = burnout_s
        counts[C_ROWS] = first + kept
        if nan_row >= 0:
            counts[C_NAN_ROW] = nan_row
            return E_NAN, x, P, columns, starts, done, steps
        n = counts[C_ROWS]
        truth_f[T_TIME] = raw[n - 1, _SIM_TIME] - loop_f[L_IGNITION]
        finished = not math.isnan(apogee_s) and truth_f[T_TIME] >= apogee_s + loop_f[L_END_AFTER]
        if taken < period_steps and not finished:
            return E_STOPPED, x, P, columns, starts, done, steps
        # -- the sensors and the estimator (SensorFeed.period)
        steps = kept
        start = max(0, min(first - int(loop_f[L_HISTORY_ROWS]), n - 1))
        t_now = truth_f[T_TIME]
        burnout_true = truth_f[T_BURNOUT] if not math.isnan(truth_f[T_BURNOUT]) else math.inf
        conversion = RawConversion(raw_columns, loop_f[L_IGNITION], M_PER_FT, KG_PER_SLUG, N_PER_LBF)
        columns, starts, done, x, P = _period_kernel(
            raw[start:n], conversion, steps, t_now, burnout_true, bank, estimator, x, P, counts[C_LOG_ROW]
        )
        counts[C_LOG_ROW] += done
        counts[C_DONE] += done
        if done > 0:
            truth_f[T_EST_TIME] = columns[0, columns.shape[1] - steps + done - 1]
        if done < steps or (mode == COMPILED_PAD and memory[PAD_LIFTED_OFF] != 0.0):
            # (after a lift-off Python takes the estimator's new state and the period's decision)
            return PARTIAL, x, P, columns, starts, done, steps
        # -- the decision (fly): from the estimate, or for the oracle from the truth; queued with its delay
        if decision_f[P_ORACLE] != 0.0:
            last = raw[n - 1]
            h = last[_H_SL] - decision_f[P_PAD_H]
            vz = -(last[_V_DOWN] * M_PER_FT)
            dn = last[_V_NORTH] * M_PER_FT - last[_WIND_NORTH] * M_PER_FT
            de = last[_V_EAST] * M_PER_FT - last[_WIND_EAST] * M_PER_FT
            vh = math.sqrt(dn * dn + de * de)
            burnout = not math.isnan(truth_f[T_BURNOUT])
            p0, t0 = raw[0, _PRESSURE], raw[0, _TEMPERATURE]  # the true air at the pad
        else:
            h, vz = x[0], x[1]
            pitch = abs(_pitch_rad(x, memory, mode, decision_f, O_Q))
            pitch = MAX_80_DEG if MAX_80_DEG < pitch else pitch  # Python's min(|pitch|, 80 deg)
            vh = abs(vz) * math.tan(pitch)
            burnout = decision_f[P_BURNOUT_KNOWN] != 0.0 or (
                mode == COMPILED_FLIGHT and memory[O_SCALARS + PHASE] == COAST
            )
            p0, t0 = decision_f[P_P0], decision_f[P_T0]
        decision_in[fc.D_H], decision_in[fc.D_VZ], decision_in[fc.D_VH] = h, vz, vh
        decision_in[fc.D_BURNOUT] = 1.0 if burnout else 0.0
        decision_in[fc.D_AIR + fc.A_P0], decision_in[fc.D_AIR + fc.A_T0] = p0, t0
        code = predictive_decision(decision_state, decision_in, tables, decision_out)
        command, predicted = decision_out[0], decision_out[1]
        tail = (counts[C_QUEUE_HEAD] + counts[C_QUEUE_COUNT]) % cap
        queue[0, tail], queue[1, tail] = t_now + loop_f[L_DELAY], command
        counts[C_QUEUE_COUNT] += 1
        k = counts[C_CONTROL]
        control[0, k], control[1, k], control[2, k], control[3, k] = t_now, command, predicted, code
        counts[C_CONTROL] = k + 1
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
        cap = int(math.ceil(cfg.delay_s * cfg.rate_hz)) + 8  # commands waiting out their delay
        self.queue = np.zeros((2, cap))
        self.counts = np.zeros(N_COUNTS, dtype=np.int64)
        self.truth_f = np.zeros(N_TRUTH_F)
        self.control = np.zeros((4, n_periods_max))
        self.raw_columns, ignition = flight.raw_window(0)[1][:2]
        loop_f = np.zeros(N_LOOP_F)
        loop_f[L_IGNITION] = ignition
        dt = flight.scenario.dt_s
        loop_f[L_END_AFTER] = flight.scenario.time_after_apogee_s - 1e-9
        loop_f[L_HALF_STEP], loop_f[L_DT] = 0.5 * dt + 1e-9, dt
        loop_f[L_DELAY], loop_f[L_HISTORY_ROWS], loop_f[L_PERIOD_STEPS] = (
            cfg.delay_s,
            feed.bank_history_rows,
            period_steps,
        )
        loop_f[L_BRAKE_NODE] = native.node_rows[flight.rocket.brake_command_property]
        rows = native.node_rows
        self.rail_rows = np.array(
            [rows[p] for p in (*RAIL_WRITES, *RAIL_FORCE_PROPERTIES, *BODY_VELOCITY_PROPERTIES)], dtype=np.int64
        )
        self.rail_f = np.array(flight.rocket.rail_constants(), dtype=float)
        self.loop_f = loop_f
        state, inputs, self.tables = brakes.compiled
        self.decision_state, self.decision_in = state, inputs.copy()
        decision_f = np.zeros(N_DECISION_F)
        air = self.decision_in[fc.D_AIR :]
        air[fc.A_LAPSE], air[fc.A_G_PAD] = computer.estimator.lapse_rate_k_per_m, g_pad
        if oracle:  # the controller fed the truth, and the true air at the pad (fly)
            decision_f[P_ORACLE], decision_f[P_PAD_H] = 1.0, flight.rocket.pad_reference[2]
            air[fc.A_LAPSE] = flight.scenario.atmosphere.lapse_rate_k_per_m
        model = estimator.model
        if "phi" in model.states:
            decision_f[P_PITCH_MODE], decision_f[P_PHI_INDEX] = PITCH_STATE, model.index("phi")
        elif estimator.config.projection == "attitude":
            decision_f[P_PITCH_MODE] = PITCH_ATTITUDE
        self.decision_f = decision_f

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
        truth_f, counts, queue = self.truth_f, self.counts, self.queue
        truth_f[:T_EST_TIME] = flight.loop_state()
        truth_f[T_EST_TIME] = math.nan
        counts[:] = 0
        counts[C_ROWS], counts[C_LOG_ROW], counts[C_NAN_ROW] = flight.rows, self.recorder.k, -1
        if len(pending) > queue.shape[1]:
            return 0, None
        for k, (t, command) in enumerate(pending):
            queue[0, k], queue[1, k] = t, command
        counts[C_QUEUE_COUNT] = len(pending)
        self.loop_f[L_STOP_TIME] = stop_time_s
        p0 = est.ground_pressure_pa  # fly's AirModel: fixed from lift-off on, unused before burnout
        self.decision_f[P_P0], self.decision_f[P_T0] = (p0 if p0 else 101325.0), est.ground_temperature_k
        self.decision_in[fc.D_TARGET] = self.brakes.target_m(
            self.decision_f[P_P0], self.decision_f[P_T0], self.decision_in[fc.D_AIR + fc.A_LAPSE]
        )
        self.decision_f[P_BURNOUT_KNOWN] = est.burnout_time_s is not None
        status, x, P, columns, starts, done, steps = run_stretch(
            self.control.shape[1],
            JsbsimArrays(self.native.handles, self.native.nodes, self.native.wind_varies, self.native.wind),
            RailArrays(self.rail_rows, self.rail_f),
            LoopArrays(flight.raw_buffer, truth_f, counts, self.loop_f, queue, self.raw_columns),
            feed.bank_arrays(),
            EstimatorArrays(mode, memory, constants, self.recorder.log),
            x,
            P,
            DecisionArrays(self.decision_state, self.decision_f, self.decision_in, self.tables, self.control),
        )

        flight.resume(int(counts[C_ROWS]), *truth_f[:T_EST_TIME].tolist())
        pending.clear()
        head, cap = int(counts[C_QUEUE_HEAD]), queue.shape[1]
        for k in range(int(counts[C_QUEUE_COUNT])):
            j = (head + k) % cap
            pending.append((float(queue[0, j]), float(queue[1, j])))
        periods = int(counts[C_CONTROL])
        if periods:
            c = self.control
            control["time_s"].extend(c[0, :periods].tolist())
            control["command"].extend(c[1, :periods].tolist())
            control["predicted_apogee_m"].extend(c[2, :periods].tolist())
            control["state"].extend(int(v) for v in c[3, :periods])
            self.brakes.commanded = float(self.decision_state[fc.DS_COMMANDED])
            self.brakes.last_state = STATE_NAMES[int(self.decision_state[fc.DS_LAST_STATE])]
        total_done = int(counts[C_DONE])
        if total_done:
            est.compiled_exit(1, x, P, np.array([truth_f[T_EST_TIME]]))
            self.recorder.took_compiled(total_done)
        if status == E_NAN:
            t = flight.raw_buffer[int(counts[C_NAN_ROW]), _SIM_TIME] - self.loop_f[L_IGNITION]
            raise TellsimError(f"JSBSim state became NaN at t = {t:.3f} s")
        if status == E_STOPPED:
            raise jsbsim_stopped()
        if status == E_COMMAND:
            raise TellsimError(f"airbrake command must be finite, got {truth_f[T_COMMAND]}")
        if status == PARTIAL:
            return periods + 1, Partial(columns[0][columns.shape[1] - steps :], starts, done)
        return periods, None
