"""Truth flight: JSBSim flies the rocket at 1 kHz and every step is recorded in SI units.

Time convention: `time_s` is time since the ignition command; the pad phase before it is
negative. Events (ignition, rail exit, burnout, apogee) are times on that same axis.

Columns of a `TruthRecord` (each a NumPy array, SI units in the names):

    time_s, north_m, east_m, up_m             position of the CG relative to its pad position
    altitude_agl_m                            CG height gained since the pad (what an altimeter
                                              zeroed on the pad reports; the scored quantity)
    latitude_deg, longitude_deg, altitude_msl_m
    v_north_mps, v_east_mps, v_down_mps       ground-relative velocity, NED
    q_w, q_x, q_y, q_z                        attitude quaternion (scalar first): v_ned = R(q) v_body
    roll_deg, pitch_deg, yaw_deg              Euler angles ZYX (meaningless near vertical: use the
    pitch_from_vertical_deg                   quaternion, or this angle between body x and up)
    p_rad_s, q_rad_s, r_rad_s                 body rates
    specific_force_x_mps2 .. _z_mps2          (total force - gravity) / mass in body axes: what a
                                              perfect accelerometer at the CG reads (+g on the pad)
    pressure_pa, temperature_k                static air at the rocket
    mach, dynamic_pressure_pa, airspeed_mps
    angle_of_attack_deg                       total angle of attack (0 below 1 m/s airspeed)
    wind_north_mps, wind_east_mps, wind_down_mps
    mass_kg, cg_x_m (CG from the nose tip), thrust_n, airbrake_cmd, airbrake_pos, on_rail
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from sim.atmosphere import Atmosphere
from sim.errors import TellsimError
from sim.jsbsim_adapter import (
    KG_PER_SLUG,
    M_PER_FT,
    N_PER_LBF,
    READ_PROPERTIES,
    JsbsimRocket,
    LaunchConditions,
    jsbsim_stopped,
    local_ned_m,
)
from sim.precompiled import kernels_of
from sim.rail_layout import rail_arrays
from sim.wind import Wind

_RAW_COLUMN = {name: i for i, name in enumerate(READ_PROPERTIES)}
_SIM_TIME, _H_SL, _U_FPS = (
    _RAW_COLUMN["simulation/sim-time-sec"],
    _RAW_COLUMN["position/h-sl-meters"],
    _RAW_COLUMN["velocities/u-fps"],
)
_THRUST, _V_DOWN = _RAW_COLUMN["propulsion/engine/thrust-lbs"], _RAW_COLUMN["velocities/v-down-fps"]
N_RAW = len(READ_PROPERTIES)
_kernels = kernels_of("sim.truth_kernels")  # sensor_columns_into, scan_events, ...: compiled
_rail_kernels = kernels_of("sim.rail_kernels")  # rail_steps: the pad and the rail, compiled

# The flight's state, one record: TruthFlight reads and writes it (through one-element views of its
# fields), and the compiled stretches that fly the flight on read and write the same memory in place
# (sim.compiled_periods), so nothing is carried between them by hand. Floats 1/0 for flags, NaN for
# times not reached yet; a misspelt field is a typing error where the kernels compile.
FLIGHT_STATE = np.dtype(
    [
        ("rows", np.int64),  # raw rows recorded
        ("time", np.float64),  # time since ignition of the last row, s
        ("thrust_seen", np.float64),  # thrust has reached BURNOUT_THRUST_N (1/0)
        ("burnt_out", np.float64),  # and fallen below it again (1/0)
        ("apogee", np.float64),  # apogee time, s
        ("burnout", np.float64),  # burnout time, s
        ("command", np.float64),  # the brake command in force
        ("applied", np.float64),  # the one JSBSim holds (NaN: none set yet)
        ("ignited", np.float64),  # (1/0)
        ("on_rail", np.float64),  # (1/0; JsbsimRocket's rail hold reads and writes it too)
        ("rail_exit", np.float64),  # rail exit time, s
        ("rail_speed", np.float64),  # speed along the rail at exit, m/s
    ]
)

# A brake policy gets (time since ignition, events so far) and returns a deployment or None.
BrakePolicy = Callable[[float, dict], "float | None"]

# Burnout: thrust has fallen below this after ignition. JSBSim's table tail decays exponentially
# (thrust is linear in propellant burned over the last row), so exact zero is never reached.
BURNOUT_THRUST_N = 1.0


# A rule the compiled stretch compiles too (njit of this very function): one implementation.
def ignition_due(time_s: float, dt_s: float) -> bool:
    """The motor is lit on the first step that starts within half a step of t = 0."""
    return time_s + 0.5 * dt_s >= 0.0


_FAST_COLUMNS = (
    "time_s",
    "specific_force_x_mps2",
    "specific_force_y_mps2",
    "specific_force_z_mps2",
    "p_rad_s",
    "q_rad_s",
    "r_rad_s",
    "mass_kg",
    "cg_x_m",
    "thrust_n",
    "pressure_pa",
    "temperature_k",
    "mach",
    "dynamic_pressure_pa",
    "pitch_from_vertical_deg",
    "latitude_deg",
    "longitude_deg",
    "altitude_msl_m",
    "v_north_mps",
    "v_east_mps",
    "v_down_mps",
)
SENSOR_COLUMNS = _FAST_COLUMNS  # the rows sensor_columns_into gives
_FAST_RAW = np.array(
    [
        _RAW_COLUMN[name]
        for name in (
            "simulation/sim-time-sec",
            "forces/fbx-total-lbs",
            "forces/fby-total-lbs",
            "forces/fbz-total-lbs",
            "inertia/mass-slugs",
            "velocities/p-rad_sec",
            "velocities/q-rad_sec",
            "velocities/r-rad_sec",
            "inertia/cg-x-in",
            "propulsion/engine/thrust-lbs",
            "tellsim/atmosphere/pressure-pa",
            "tellsim/atmosphere/temperature-k",
            "tellsim/aero/mach",
            "tellsim/aero/qbar-pa",
            "attitude/theta-rad",
            "position/lat-geod-rad",
            "position/long-gc-rad",
            "position/h-sl-meters",
            "velocities/v-north-fps",
            "velocities/v-east-fps",
            "velocities/v-down-fps",
        )
    ]
)


class RawConversion(NamedTuple):
    """What turns raw JSBSim rows into the SENSOR_COLUMNS (sensor_columns_into): the rows' indices
    of the read properties, the ignition's simulation time and the unit factors."""

    raw_columns: np.ndarray
    ignition_sim_time_s: float
    m_per_ft: float
    kg_per_slug: float
    n_per_lbf: float


class TruthRows(NamedTuple):
    """One controller period's truth as the loop hands it to the sensor side (TruthFlight.rows_since),
    so the sensors read the rows and never call back: the SENSOR_COLUMNS of rows first_row..rows-1
    (a view of the flight's, each row converted once), the flight's time and true burnout time (inf
    before it) at the last row, and the same rows as a TruthRecord (its other columns converted
    when first read)."""

    columns: np.ndarray
    first_row: int
    rows: int
    time_s: float
    burnout_s: float
    record: TruthRecord


@dataclass(frozen=True)
class TruthScenario:
    """Everything about one truth flight that is not the rocket itself."""

    launch: LaunchConditions
    atmosphere: Atmosphere
    wind: Wind = field(default_factory=Wind)
    dt_s: float = 0.001
    pad_time_s: float = 1.0  # time on the pad before the ignition command
    max_time_s: float = 200.0  # after ignition; a flight that has not reached apogee fails
    time_after_apogee_s: float = 0.0
    turbulence_seed: int = 1

    def __post_init__(self) -> None:
        if not (0 < self.dt_s <= 0.01):
            raise TellsimError(f"time step must be in (0, 0.01] s, got {self.dt_s}")
        if not (0 <= self.pad_time_s <= 600) or not math.isfinite(self.pad_time_s):
            raise TellsimError(f"pad time must be 0..600 s, got {self.pad_time_s}")
        if not (self.time_after_apogee_s >= 0) or not math.isfinite(self.time_after_apogee_s):
            raise TellsimError(f"time after apogee must be >= 0 s, got {self.time_after_apogee_s}")


def brakes_from_burnout(deployment: float) -> BrakePolicy:
    """The truth-mode policy: airbrakes held at `deployment` from burnout on."""
    if not (0.0 <= deployment <= 1.0):
        raise TellsimError(f"brake deployment must be within 0..1, got {deployment}")

    def policy(t_s: float, events: dict) -> float | None:
        return deployment if "burnout_time_s" in events else None

    return policy


@dataclass(frozen=True)
class BrakeSchedule:
    """A deployment history to replay: deployment(t) linear between the rows, the first row's
    value before it and the last row's after it; t is time since ignition. The actuator model
    (rate limit, servo) still acts on it, as it does on any command."""

    time_s: tuple[float, ...]
    deployment: tuple[float, ...]
    source: str = ""

    def __post_init__(self):
        if len(self.time_s) == 0 or len(self.time_s) != len(self.deployment):
            raise TellsimError(f"{self.source or 'brake schedule'}: needs rows of (time_s, deployment)")
        if any(b < a for a, b in zip(self.time_s, self.time_s[1:])):
            raise TellsimError(f"{self.source or 'brake schedule'}: time_s must not decrease")
        if self.time_s[0] < 0.0:
            raise TellsimError(
                f"{self.source or 'brake schedule'}: time_s starts at ignition (0), got {self.time_s[0]}"
            )
        bad = [d for d in self.deployment if not 0.0 <= d <= 1.0]
        if bad:
            raise TellsimError(f"{self.source or 'brake schedule'}: deployment must be within 0..1, got {bad[0]}")

    def policy(self) -> BrakePolicy:
        """Called every 1 ms step: the rows are turned into arrays once, here."""
        times, deployments = np.asarray(self.time_s), np.asarray(self.deployment)
        return lambda t_s, events: float(np.interp(t_s, times, deployments))


def load_brake_schedule(path: Path) -> BrakeSchedule:
    """A CSV of time_s (since ignition), deployment (0..1) rows; a header row is skipped."""
    from sim.config_reader import read_number_pairs

    path = Path(path)
    if not path.is_file():
        raise TellsimError(f"brake schedule not found: {path}")
    pairs = read_number_pairs(path)
    return BrakeSchedule(tuple(t for t, _ in pairs), tuple(d for _, d in pairs), str(path))


@dataclass
class TruthRecord:
    columns: Mapping[str, np.ndarray]  # a dict, or LazyColumns for a closed-loop window
    events: dict[str, float]
    dt_s: float
    jsbsim_stepping: str = "compiled"  # or "python: <why compiled stepping was unavailable>"

    def __len__(self) -> int:
        return len(self.columns["time_s"])

    @property
    def apogee_index(self) -> int:
        return int(np.argmax(self.columns["altitude_agl_m"]))

    def at_event(self, column: str, event: str) -> float:
        """Value of a column at the step nearest an event time."""
        i = int(np.argmin(np.abs(self.columns["time_s"] - self.events[event])))
        return float(self.columns[column][i])


class CommandQueue:
    """The airbrake commands waiting out their computation delay, (time_s, deployment) in time
    order: a ring of arrays that the Python loop appends to, TruthFlight takes from
    (pop_due_commands) and the compiled stretches read and append to in place (sim.compiled_periods).
    It grows when an append finds it full (the stretches stop before it can be)."""

    def __init__(self, capacity: int = 16):
        self.ring = np.zeros((2, max(1, capacity)))  # rows: due time, command
        self.head_count = np.zeros(2, dtype=np.int64)  # the first's index, how many

    def __len__(self) -> int:
        return int(self.head_count[1])

    def __iter__(self):
        head, count, cap = int(self.head_count[0]), int(self.head_count[1]), self.ring.shape[1]
        for k in range(count):
            j = (head + k) % cap
            yield float(self.ring[0, j]), float(self.ring[1, j])

    @property
    def next_time_s(self) -> float:
        """When the first command is due (inf: none queued)."""
        return float(self.ring[0, self.head_count[0]]) if self.head_count[1] else math.inf

    def append(self, item: tuple[float, float]) -> None:
        head, count, cap = int(self.head_count[0]), int(self.head_count[1]), self.ring.shape[1]
        if count == cap:  # twice the room, the queued commands first in order
            ordered = np.array(list(self), dtype=float).T
            self.ring = np.zeros((2, 2 * cap))
            self.ring[:, :count] = ordered
            head, cap = 0, 2 * cap
            self.head_count[0] = 0
        tail = (head + count) % cap
        self.ring[0, tail], self.ring[1, tail] = item
        self.head_count[1] = count + 1


def _steps_before(lead_s: float, dt_s: float) -> int:
    """How many steps, the first starting now, start more than `lead_s` before a command's due
    time less half a step (step i starts at now + i dt; it is not due while i < lead_s / dt). At
    least 1; one fewer when lead_s / dt lies within 1e-3 of a whole number, where the rounding of
    JSBSim's clock could decide (the step after is then checked against the clock itself)."""
    x = lead_s / dt_s
    whole = math.floor(x)
    return max(1, math.ceil(x) if x - whole > 1e-3 else whole)


class _StateField:
    """A TruthFlight attribute kept in its state record (FLIGHT_STATE), read and written through
    the field's one-element view (0.1 us a read) as a Python value of `kind`."""

    def __init__(self, field_name: str, kind: type):
        self.field_name, self.kind = field_name, kind

    def __get__(self, flight, owner=None):
        return self if flight is None else self.kind(flight._views[self.field_name][0])

    def __set__(self, flight, value) -> None:
        flight._views[self.field_name][0] = value


def scenario_rocket(jsbsim_root, model_name: str, scenario: TruthScenario) -> JsbsimRocket:
    """The scenario's JSBSim rocket, loaded, on its rail and settled (what a TruthFlight flies)."""
    return JsbsimRocket(
        jsbsim_root,
        model_name,
        scenario.launch,
        scenario.atmosphere,
        scenario.wind,
        dt_s=scenario.dt_s,
        turbulence_seed=scenario.turbulence_seed,
    )


class TruthFlight:
    """Steps one JSBSim flight and records raw truth; `record()` converts it to SI columns."""

    def __init__(self, jsbsim_root, model_name: str, scenario: TruthScenario):
        self.scenario = scenario
        self.rocket = scenario_rocket(jsbsim_root, model_name, scenario)
        n_max = int(round((scenario.pad_time_s + scenario.max_time_s) / scenario.dt_s)) + 2
        self._raw = np.empty((n_max, N_RAW))
        # each step's row goes straight into _raw: one struct.pack_into of the values read (a
        # numpy assignment per row, or lists stored a period at a time, cost twice as much)
        self._raw_bytes = memoryview(self._raw).cast("B")
        self._pack_row = struct.Struct(f"{N_RAW}d").pack_into
        self._row_bytes = 8 * N_RAW
        # the SENSOR_COLUMNS of the rows flown, each row converted once (sensor_columns); `converted`
        # rows so far (an array: a compiled caller converts on, sim.compiled_periods)
        self._sensor_buffer = np.empty((len(SENSOR_COLUMNS), n_max))
        self.converted = np.zeros(1, dtype=np.int64)
        self._ignition_sim_time_s = self.rocket.start_time_s + scenario.pad_time_s
        self.state = np.zeros(1, dtype=FLIGHT_STATE)  # FLIGHT_STATE: the one copy of the flight's state
        self._views = {name: self.state[name] for name in FLIGHT_STATE.names}  # fast field access from Python
        v = self._views
        v["time"][0] = self.rocket.start_time_s - self._ignition_sim_time_s
        for not_yet in ("apogee", "burnout", "applied", "rail_exit", "rail_speed"):
            v[not_yet][0] = math.nan
        v["on_rail"][0] = 1.0  # (rows, flags and the command start at 0)
        self.rocket.keep_rail_flag_in(self._views["on_rail"])
        self._rail_arrays = None  # the rail for compiled steps (sim.rail_layout), made at first use

    _n = _StateField("rows", int)  # raw rows recorded
    _time_s = _StateField("time", float)

    @property
    def _apogee_time_s(self) -> float | None:
        apogee = float(self._views["apogee"][0])
        return None if math.isnan(apogee) else apogee

    @property
    def events(self) -> dict[str, float]:
        """The events so far, from the state, in the order a flight meets them (ignition, rail
        exit and its speed, burnout, apogee), times in s since ignition."""
        v = self._views
        events = {"ignition_time_s": 0.0} if v["ignited"][0] != 0.0 else {}
        rail_exit = float(v["rail_exit"][0])
        if not math.isnan(rail_exit):
            events["rail_exit_time_s"] = rail_exit
            events["rail_exit_speed_mps"] = float(v["rail_speed"][0])
        for key, field_name in (("burnout_time_s", "burnout"), ("apogee_time_s", "apogee")):
            t = float(v[field_name][0])
            if not math.isnan(t):
                events[key] = t
        return events

    @property
    def time_s(self) -> float:
        return self._time_s

    def _record_full(self) -> TellsimError:
        """The error for a record with no room left: the flight outlasted max_time_s."""
        return TellsimError(
            f"flight did not reach apogee within max_time_s = {self.scenario.max_time_s} s after ignition"
        )

    def _record_step(self) -> list[float]:
        if self._n >= len(self._raw):
            raise self._record_full()
        values = self.rocket.read()
        self._pack_row(self._raw_bytes, self._n * self._row_bytes, *values)
        self._n += 1
        self._time_s = values[_SIM_TIME] - self._ignition_sim_time_s
        if not math.isfinite(values[_H_SL]):
            raise TellsimError(f"JSBSim state became NaN at t = {self.time_s:.3f} s")
        return values

    def step(self, brake_command: float | None = None) -> None:
        """One dt: ignition when due, the brake command if given, JSBSim, events, recording."""
        v = self._views
        if v["ignited"][0] == 0.0 and ignition_due(self._time_s, self.scenario.dt_s):
            self.rocket.ignite()
            v["ignited"][0] = 1.0
        if brake_command is not None:
            self.rocket.set_brake_command(brake_command)
        left_rail = self.rocket.step()
        row = self._record_step()
        t = self._time_s
        if left_rail:
            v["rail_exit"][0] = t
            v["rail_speed"][0] = row[_U_FPS] * M_PER_FT
        if v["burnt_out"][0] == 0.0:
            if row[_THRUST] * N_PER_LBF >= BURNOUT_THRUST_N:
                v["thrust_seen"][0] = 1.0
            elif v["thrust_seen"][0] != 0.0:
                v["burnt_out"][0] = 1.0
                v["burnout"][0] = t
        if v["burnt_out"][0] != 0.0 and math.isnan(v["apogee"][0]) and row[_V_DOWN] >= 0.0:
            v["apogee"][0] = t

    def advance(self, steps: int, commands: CommandQueue | None = None) -> int:
        """Up to `steps` steps (fewer when the flight finishes); returns how many were taken.

        `commands`, if given, is the airbrake command queue (CommandQueue): (time_s, deployment)
        pairs in time order, each in force from the first step that starts at or after its time (within half a
        step); the command in force (0 until the first) is set on JSBSim whenever it changes.
        The same steps as calling `step` (with the command when it changed), with the per-step
        work done in one loop once the rocket is off the rail (JsbsimRocket.stepper)."""
        half_step = 0.5 * self.scenario.dt_s + 1e-9
        done = 0
        while done < steps and not self.finished:
            if self._views["ignited"][0] != 0.0 and self.rocket.plain_stepping:
                return done + self._advance_plain(steps - done, commands, half_step)
            if commands is None and self.rocket.native is not None and self.rocket.on_rail:
                done += self._advance_on_rail(steps - done)
                continue
            command = self._due_command(commands, half_step)
            self.step(command)
            done += 1
        return done

    def _advance_on_rail(self, steps: int) -> int:
        """`advance` on the pad and the rail with no brake commands, in compiled code
        (sim.rail_kernels.rail_steps: the ignition, JSBSim's step and its row, the rail hold, as
        `step` does them), up to the step the rail lets go; the events and the NaN check are then
        found in the rows (_scan_rows). Returns the steps kept."""
        n = self._n
        todo = min(steps, len(self._raw) - n)
        if todo <= 0:
            raise self._record_full()
        if self._rail_arrays is None:
            self._rail_arrays = rail_arrays(self.rocket)
        taken = _rail_kernels.rail_steps(
            self.rocket.native.arrays(), self._rail_arrays, self._raw, self.state, n, todo, self._ignition_sim_time_s
        )
        kept = self._scan_rows(n, n + taken) if taken else 0
        if taken < todo and self.rocket.on_rail:
            raise jsbsim_stopped()
        return kept

    def _due_command(self, commands: CommandQueue | None, half_step: float) -> float | None:
        """The command to set before this step (None: JSBSim already holds it)."""
        if commands is None:
            return None
        v = self._views
        if commands.head_count[1]:
            v["command"][0] = _kernels.pop_due_commands(
                commands.ring, commands.head_count, self._time_s, half_step, float(v["command"][0])
            )
        command = float(v["command"][0])
        if command != v["applied"][0]:  # NaN (nothing applied yet) differs from everything
            v["applied"][0] = command
            return command
        return None

    def _advance_plain(self, steps: int, commands, half_step: float) -> int:
        """`advance` off the rail, in runs of steps between brake commands. A run is JSBSim stepped
        from compiled code (sim.jsbsim_native: run() and the reads into _raw, the height-dependent
        wind written before each run() as `step` does), or, where that is not available, the same
        from Python: fdm.run() and the row packed into _raw. The events, the NaN check and the
        flight's end are then found in the run's rows (_scan_rows). A run that passes the flight's
        end is cut back to it (the record ends where step-by-step would have stopped; JSBSim,
        already past it, is not stepped again)."""
        native = self.rocket.native
        run, getters, before_run = self.rocket.stepper()
        pack, buffer, row_bytes = self._pack_row, self._raw_bytes, self._row_bytes
        dt = self.scenario.dt_s
        done = 0
        while done < steps and not self.finished:
            if commands is not None:
                command = self._due_command(commands, half_step)
                if command is not None:
                    self.rocket.set_brake_command(command)
            n = self._n
            todo = steps - done
            if commands:  # up to the step before the next command can be due (checked then, as above)
                todo = min(todo, _steps_before(commands.next_time_s - half_step - self._time_s, dt))
            if n + todo > len(self._raw):
                raise self._record_full()
            if native is not None:
                taken = native.run(self._raw, n, todo)
            else:
                taken = 0
                offset = n * row_bytes
                while taken < todo:
                    if before_run is not None:
                        before_run()
                    if not run():
                        break
                    pack(buffer, offset, *[g() for g in getters])
                    offset += row_bytes
                    taken += 1
            done += self._scan_rows(n, n + taken)
            if taken < todo and not self.finished:
                raise jsbsim_stopped()
        return done

    def _scan_rows(self, first: int, stop: int) -> int:
        """Take the rows first..stop-1 just stepped: the NaN check, burnout and apogee as `step`
        finds them, the end of the flight (rows past it dropped). Returns the rows kept."""
        v = self._views
        state = _kernels.scan_events(
            self._raw,
            first,
            stop,
            self._ignition_sim_time_s,
            N_PER_LBF,
            v["thrust_seen"][0] != 0.0,
            v["burnt_out"][0] != 0.0,
            float(v["apogee"][0]),
            self.scenario.time_after_apogee_s - 1e-9,
        )
        kept, nan_row, thrust_seen, burnt_out, burnout_s, apogee_s = state
        v["thrust_seen"][0], v["burnt_out"][0] = float(thrust_seen), float(burnt_out)
        if nan_row >= 0:
            self._n = nan_row + 1
            t = self._raw[nan_row, _SIM_TIME] - self._ignition_sim_time_s
            raise TellsimError(f"JSBSim state became NaN at t = {t:.3f} s")
        if not math.isnan(burnout_s):
            v["burnout"][0] = burnout_s
        if math.isnan(v["apogee"][0]):
            v["apogee"][0] = apogee_s
        self._n = first + kept
        self._time_s = self._raw[self._n - 1, _SIM_TIME] - self._ignition_sim_time_s
        return kept

    @property
    def finished(self) -> bool:
        t_apogee = self._apogee_time_s
        return t_apogee is not None and self._time_s >= t_apogee + self.scenario.time_after_apogee_s - 1e-9

    def record(self) -> TruthRecord:
        events = dict(self.events)
        why = self.rocket.native_unavailable
        conversion = self._columns(self._raw[: self._n], events)
        conversion.take_sensor_columns(self.sensor_columns(0))
        return TruthRecord(
            LazyColumns(conversion),  # each group converted when first read: a campaign reads few
            events,
            self.scenario.dt_s,
            "compiled" if self.rocket.native is not None else f"python: {why}",
        )

    @property
    def rows(self) -> int:
        return self._n

    @property
    def raw_buffer(self) -> np.ndarray:
        """The whole raw record, rows beyond `rows` not yet flown (for compiled callers that step
        the flight on: sim.compiled_periods)."""
        return self._raw

    def window(self, start_row: int) -> TruthRecord:
        """The rows from start_row to now as a TruthRecord (rows_since's): its columns are
        converted when first read (a window's readers need about half of them)."""
        return self.rows_since(start_row).record

    def sensor_columns(self, start_row: int = 0) -> np.ndarray:
        """The SENSOR_COLUMNS of the rows from start_row to now, a view (rows not yet converted are
        converted now, once)."""
        n = self._n
        done = int(self.converted[0])
        if done < n:
            _kernels.sensor_columns_into(
                self._raw,
                done,
                n,
                self._sensor_buffer,
                _FAST_RAW,
                self._ignition_sim_time_s,
                M_PER_FT,
                KG_PER_SLUG,
                N_PER_LBF,
            )
            self.converted[0] = n
        return self._sensor_buffer[:, start_row:n]

    @property
    def sensor_buffer(self) -> np.ndarray:
        """Every row's SENSOR_COLUMNS, those beyond `converted` not yet converted (for compiled
        callers that fly the flight on and convert as they go: sim.compiled_periods)."""
        return self._sensor_buffer

    def rows_since(self, start_row: int) -> TruthRows:
        """The rows from start_row to now (clipped as `window` clips them), for the sensor side of
        a controller period: their SENSOR_COLUMNS, and as a TruthRecord."""
        start = max(0, min(start_row, self._n - 1))
        columns = self.sensor_columns(start)
        events = dict(self.events)
        conversion = self._columns(self._raw[start : self._n], events)
        conversion.take_sensor_columns(columns)
        record = TruthRecord(LazyColumns(conversion), events, self.scenario.dt_s)
        return TruthRows(columns, start, self._n, self._time_s, events.get("burnout_time_s", math.inf), record)

    @property
    def sensor_conversion(self) -> RawConversion:
        """What turns this flight's raw rows into the SENSOR_COLUMNS (for compiled callers that
        convert rows as they fly them: sim.compiled_periods)."""
        return RawConversion(_FAST_RAW, self._ignition_sim_time_s, M_PER_FT, KG_PER_SLUG, N_PER_LBF)

    def _columns(self, raw: np.ndarray, events: dict) -> _Conversion:
        return _Conversion(raw, self.rocket.pad_reference, self._ignition_sim_time_s, events)


class _Conversion:
    """Raw JSBSim rows (READ_PROPERTIES) to the SI columns of a TruthRecord, in groups of columns
    that are computed together; `all()` gives every column in the record's order."""

    def __init__(
        self, raw: np.ndarray, pad_reference: tuple[float, float, float], ignition_sim_time_s: float, events: dict
    ):
        self.raw = raw
        self.pad_reference = pad_reference
        self.ignition_sim_time_s = ignition_sim_time_s
        self.events = events
        self._fast_columns: dict[str, np.ndarray] | None = None

    def col(self, name: str) -> np.ndarray:
        return self.raw[:, _RAW_COLUMN[name]]

    def _fast(self) -> dict[str, np.ndarray]:
        """The sensors' columns, converted together (sensor_columns_into), once."""
        if self._fast_columns is None:
            rows = np.empty((len(SENSOR_COLUMNS), self.raw.shape[0]))
            _kernels.sensor_columns_into(
                self.raw,
                0,
                self.raw.shape[0],
                rows,
                _FAST_RAW,
                self.ignition_sim_time_s,
                M_PER_FT,
                KG_PER_SLUG,
                N_PER_LBF,
            )
            self._fast_columns = {name: rows[i] for i, name in enumerate(_FAST_COLUMNS)}
        return self._fast_columns

    def take_sensor_columns(self, rows: np.ndarray) -> None:
        """Use rows already computed (sensor_columns_into) for these raw rows."""
        self._fast_columns = {name: rows[i] for i, name in enumerate(_FAST_COLUMNS)}

    def _pick(self, *names: str) -> dict[str, np.ndarray]:
        fast = self._fast()
        return {name: fast[name] for name in names}

    def time(self):
        return self._pick("time_s")

    def position(self):
        lat0, lon0, h0 = self.pad_reference
        col = self.col
        north, east, down = local_ned_m(
            lat0, lon0, h0, col("position/lat-geod-rad"), col("position/long-gc-rad"), col("position/h-sl-meters")
        )
        return {"north_m": north, "east_m": east, "up_m": -down}

    def geodetic(self):
        return {
            "altitude_agl_m": self.col("position/h-sl-meters") - self.pad_reference[2],
            **self._pick("latitude_deg", "longitude_deg", "altitude_msl_m"),
        }

    def velocity(self):
        return self._pick("v_north_mps", "v_east_mps", "v_down_mps")

    def attitude(self):
        phi, theta, psi = self.col("attitude/phi-rad"), self.col("attitude/theta-rad"), self.col("attitude/psi-rad")
        # body -> NED is Rz(psi) Ry(theta) Rx(phi); scalar part >= 0, continuous
        q = _kernels.euler_zyx_to_quaternion(
            np.ascontiguousarray(phi), np.ascontiguousarray(theta), np.ascontiguousarray(psi)
        )
        return {
            "q_w": q[0],
            "q_x": q[1],
            "q_y": q[2],
            "q_z": q[3],
            "roll_deg": np.degrees(phi),
            "pitch_deg": np.degrees(theta),
            "yaw_deg": np.degrees(psi) % 360.0,
        }

    def pitch_from_vertical(self):
        # angle between body x and up: 90 deg - theta (theta is within +-90 deg)
        return self._pick("pitch_from_vertical_deg")

    def rates(self):
        return self._pick("p_rad_s", "q_rad_s", "r_rad_s")

    def specific_force(self):
        # (total force - gravity) / mass, body axes: f / m * m_per_ft (lbf / slug = ft/s^2)
        return self._pick("specific_force_x_mps2", "specific_force_y_mps2", "specific_force_z_mps2")

    def air_data(self):
        return self._pick("pressure_pa", "temperature_k", "mach", "dynamic_pressure_pa")

    def airflow(self):
        u, v, w = (self.col(f"velocities/{a}-aero-fps") for a in ("u", "v", "w"))
        airspeed = np.sqrt(u * u + v * v + w * w) * M_PER_FT
        # Undefined without airflow: reported as 0 below 1 m/s airspeed (on the pad in calm air).
        return {
            "airspeed_mps": airspeed,
            "angle_of_attack_deg": np.where(airspeed >= 1.0, np.degrees(np.arctan2(np.hypot(v, w), u)), 0.0),
        }

    def wind(self):
        return {
            f"wind_{axis}_mps": self.col(f"atmosphere/total-wind-{axis}-fps") * M_PER_FT
            for axis in ("north", "east", "down")
        }

    def mass_and_motor(self):
        return self._pick("mass_kg", "cg_x_m", "thrust_n")

    def brakes_and_rail(self):
        on_rail = np.ones(len(self.raw))
        if "rail_exit_time_s" in self.events:
            on_rail[self.time()["time_s"] >= self.events["rail_exit_time_s"] - 1e-9] = 0.0
        return {
            "airbrake_cmd": self.col("fcs/airbrake-cmd-norm").copy(),
            "airbrake_pos": self.col("fcs/airbrake-pos-norm").copy(),
            "on_rail": on_rail,
        }

    GROUPS = (
        ("time", ("time_s",)),
        ("position", ("north_m", "east_m", "up_m")),
        ("geodetic", ("altitude_agl_m", "latitude_deg", "longitude_deg", "altitude_msl_m")),
        ("velocity", ("v_north_mps", "v_east_mps", "v_down_mps")),
        ("attitude", ("q_w", "q_x", "q_y", "q_z", "roll_deg", "pitch_deg", "yaw_deg")),
        ("pitch_from_vertical", ("pitch_from_vertical_deg",)),
        ("rates", ("p_rad_s", "q_rad_s", "r_rad_s")),
        ("specific_force", ("specific_force_x_mps2", "specific_force_y_mps2", "specific_force_z_mps2")),
        ("air_data", ("pressure_pa", "temperature_k", "mach", "dynamic_pressure_pa")),
        ("airflow", ("airspeed_mps", "angle_of_attack_deg")),
        ("wind", ("wind_north_mps", "wind_east_mps", "wind_down_mps")),
        ("mass_and_motor", ("mass_kg", "cg_x_m", "thrust_n")),
        ("brakes_and_rail", ("airbrake_cmd", "airbrake_pos", "on_rail")),
    )

    def all(self) -> dict[str, np.ndarray]:
        c: dict[str, np.ndarray] = {}
        for group, _ in self.GROUPS:
            c.update(getattr(self, group)())
        return c


_GROUP_OF = {name: group for group, names in _Conversion.GROUPS for name in names}
COLUMNS = tuple(_GROUP_OF)


class LazyColumns(Mapping):
    """A TruthRecord's columns, each group converted on first read (then kept)."""

    def __init__(self, conversion: _Conversion):
        self._conversion = conversion
        self._done: dict[str, np.ndarray] = {}

    def __getitem__(self, name: str) -> np.ndarray:
        column = self._done.get(name)
        if column is None:
            self._done.update(getattr(self._conversion, _GROUP_OF[name])())  # KeyError: no such column
            column = self._done[name]
        return column

    def __contains__(self, name) -> bool:
        return name in _GROUP_OF

    def __iter__(self):
        return iter(COLUMNS)

    def __len__(self) -> int:
        return len(COLUMNS)


def check_flew(record: TruthRecord) -> TruthRecord:
    """A flight that did not fly is an error, never a score: it must have left the rail (with a
    speed), burnt out, and reached apogee, each named in the error if it did not."""
    ev = record.events
    speed = ev.get("rail_exit_speed_mps")
    if ev.get("rail_exit_time_s") is None or speed is None or not math.isfinite(speed) or speed <= 0.0:
        peak = float(np.max(record.columns["altitude_agl_m"])) if len(record) else 0.0
        raise TellsimError(
            f"the rocket never left the rail (highest {peak:.2f} m above the pad): is the thrust "
            "below the weight, or the rail too short to leave?"
        )
    if ev.get("burnout_time_s") is None:
        raise TellsimError("the motor never burnt out before the flight ended")
    if ev.get("apogee_time_s") is None:
        raise TellsimError("the flight never reached apogee")
    return record


def fly_truth(
    jsbsim_root, model_name: str, scenario: TruthScenario, brake_policy: BrakePolicy | None = None
) -> TruthRecord:
    """Fly from the pad to apogee (plus `time_after_apogee_s`) with an optional brake policy."""
    flight = TruthFlight(jsbsim_root, model_name, scenario)
    while not flight.finished:
        if brake_policy is None:
            flight.advance(1000)  # the same steps, in TruthFlight's own loop
            continue
        flight.step(brake_policy(flight.time_s, flight.events))
    return check_flew(flight.record())
