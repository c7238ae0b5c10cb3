"""The closed loop's compiled stretch (sim.compiled_periods holds the loop around it, the records
its state is typed by and the constants it reads): `run_stretch` flies whole controller periods
in one call, JSBSim, the sensors, the C estimator and decision, the rail and the commands. Python
reaches it through sim.precompiled (ahead-of-time code, no numba kernel to load).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from airbrake import aim
from airbrake import c_layout as fc
from airbrake.c_calls import predictive_decision
from airbrake.computer import no_data_holds_closed
from estimator import jitable
from estimator.barometric import STD_P_PA
from estimator.flight import COMPILED_FLIGHT, COMPILED_PAD, last_accepted_in_flight_state_s
from estimator.flight_layout import BARO_P0, COAST, N_BARO, O_Q, O_SCALARS, PAD_LIFTED_OFF, PHASE, T0_K
from sim import jsbsim_adapter
from sim.compiled_periods import (
    _PRESSURE,
    _TEMPERATURE,
    _V_DOWN,
    _V_EAST,
    _V_NORTH,
    _WIND_EAST,
    _WIND_NORTH,
    E_COMMAND,
    E_NAN,
    E_STOPPED,
    FINISHED,
    MAX_80_DEG,
    PARTIAL,
    PITCH_ATTITUDE,
    PITCH_STATE,
    RAN_ALL,
    STOP,
)
from sim.jsbsim_adapter import KG_PER_SLUG, M_PER_FT, N_PER_LBF
from sim.jsbsim_native import H_SET
from sim.jsbsim_native_kernels import _call_set_double, run_steps
from sim.rail_kernels import ignite_if_due, rail_hold
from sim.sensor_feed import EstimatorArrays
from sim.sensor_feed_kernels import period_kernel
from sim.truth import _H_SL, _SIM_TIME
from sim.truth_kernels import pop_due_commands, scan_events, sensor_columns_into

jitable.register_all()  # the formulas the kernels call from the flight computer's Python (airbrake.aim)

# a rule of the Python stepping (sim.jsbsim_adapter), compiled: one implementation (the ignition
# and the rail hold are sim.rail_kernels', shared with the truth's pad and rail steps)
_clamp_deployment = njit(cache=True)(jsbsim_adapter.clamp_deployment)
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
    x, P = x.copy(), P.copy()  # the stretch's own estimate, which its periods step in place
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
            ignite_if_due(handles, rail_rows, rf, tf)  # TruthFlight.step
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
                rail_hold(handles, rail_rows, rf, row, tf)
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
        columns, starts, done, x, P = period_kernel(
            sensor_columns[:, start:n], steps, t_now, burnout_true, bank, estimator, x, P, cn.log_row, True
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
