"""The closed loop's common periods, many in one compiled call: a stretch of flight without Python.

A closed-loop period is JSBSim's ten steps, the sensors' samples, the estimator's ten steps and
one controller decision. Each part is compiled already (sim.jsbsim_native, sim.sensor_feed,
the C flight code through estimator.c_calls and airbrake.c_calls); what was left was the Python
between them, about 20 us a period: more than the sensors, the estimator and the controller
together. `run_stretch` (sim/stretch_kernels.py; from Python, ahead-of-time code: sim.precompiled)
runs period after period in one call, the same parts in the same order as sim.loop.fly's Python:

    for each step: the brake commands due (TruthFlight._due_command), JSBSim's step and its row
    the events and the flight's end in the new rows (sim.truth_kernels.scan_events)
    the sensors and the estimator (sim.sensor_feed_kernels.period_kernel)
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

tests/test_compiled_periods.py flies both ways and requires every record to be the same. This module
holds the loop around the kernels (CompiledPeriods) and the records and constants they read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from airbrake import c_layout as fc
from airbrake.computer import STATE_NAMES
from estimator.barometric import STD_P_PA
from estimator.flight import COMPILED_PAD
from sim.errors import TellsimError
from sim.jsbsim_adapter import (
    PROP_P,
    PROP_T,
    READ_PROPERTIES,
    jsbsim_stopped,
)
from sim.precompiled import kernels_of
from sim.rail_layout import rail_arrays
from sim.sensor_feed import EstimatorArrays
from sim.truth import _SIM_TIME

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
PITCH_NONE, PITCH_STATE, PITCH_ATTITUDE = 0, 1, 2
_V_NORTH, _V_EAST, _V_DOWN = (READ_PROPERTIES.index(f"velocities/v-{axis}-fps") for axis in ("north", "east", "down"))
_WIND_NORTH, _WIND_EAST = (READ_PROPERTIES.index(f"atmosphere/total-wind-{axis}-fps") for axis in ("north", "east"))
_PRESSURE, _TEMPERATURE = READ_PROPERTIES.index(PROP_P), READ_PROPERTIES.index(PROP_T)
MAX_80_DEG = math.radians(80.0)
_kernels = kernels_of("sim.stretch_kernels")  # run_stretch from Python: ahead-of-time code (sim.precompiled)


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
        self.rail = rail_arrays(flight.rocket)
        self.period_steps = period_steps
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
            self.native.arrays(),
            self.rail,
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
            feed.bank_arrays(self.period_steps),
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
            control["state"].extend(c[3, :periods].astype(np.int64).tolist())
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
