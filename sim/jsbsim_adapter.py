"""The one boundary between tellsim (SI) and JSBSim (ft, lbf, slug, psf).

`JsbsimRocket` owns one FGFDMExec flying one flight (JSBSim's rocket engine cannot be reset, so
every flight gets a new executive). It sets the launch initial conditions, holds the rocket on
the rail, writes the wind profile and the airbrake command, and reads the truth of each step
through cached property nodes (the cheapest read, shared/notes/jsbsim.md section 7).

The rail (shared/notes/jsbsim.md section 3): an external body-frame force cancels every force
across the rail, and along it while the rocket rests on the rail stop; rotational integration is
frozen until the rocket has travelled the rail length, then released. (Frozen in inertial space:
the Earth turns under it by 0.004 deg/s, negligible over a pad time of seconds.)

    R = -F_other - m v_body / (2 dt)     (lateral axes; axial only while resting on the stop)
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from estimator.constants import WGS84_A_M, WGS84_E2
from sim.atmosphere import Atmosphere, geopotential_m
from sim.errors import TellsimError
from sim.jsbsim_build import (
    PROP_BRAKE_CMD,
    PROP_BRAKE_POS,
    PROP_GROUND_P,
    PROP_GROUND_T,
    PROP_LAPSE,
    PROP_MACH,
    PROP_P,
    PROP_PAD_H,
    PROP_QBAR_PA,
    PROP_T,
)
from sim.jsbsim_native import NativeStepper, native_stepper
from sim.rocket import LaunchSite
from sim.wind import PROFILE_FLOOR_M, Wind

M_PER_FT = 0.3048
N_PER_LBF = 4.4482216152605
KG_PER_SLUG = 14.59390293720636
SETTLE_TIME_S = 0.1

# Truth read every step, in this order (JSBSim units; sim.truth converts them to SI columns).
READ_PROPERTIES = (
    "simulation/sim-time-sec",
    "position/lat-geod-rad",
    "position/long-gc-rad",
    "position/h-sl-meters",
    "velocities/v-north-fps",
    "velocities/v-east-fps",
    "velocities/v-down-fps",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "forces/fbx-total-lbs",
    "forces/fby-total-lbs",
    "forces/fbz-total-lbs",
    "inertia/mass-slugs",
    PROP_P,
    PROP_T,
    PROP_MACH,
    PROP_QBAR_PA,
    "velocities/u-aero-fps",
    "velocities/v-aero-fps",
    "velocities/w-aero-fps",
    "propulsion/engine/thrust-lbs",
    PROP_BRAKE_CMD,
    PROP_BRAKE_POS,
    "atmosphere/total-wind-north-fps",
    "atmosphere/total-wind-east-fps",
    "atmosphere/total-wind-down-fps",
    "velocities/u-fps",
    "inertia/cg-x-in",
    # attitude as JSBSim's Euler angles (ZYX, from its quaternion): three cheap reads, where
    # get_propagate().get_Tl2b() costs more than a whole JSBSim step (it builds a numpy matrix);
    # the matrix rebuilt from them matches Tl2b to 2e-9 (8e-7 within 0.4 deg of vertical)
    "attitude/phi-rad",
    "attitude/theta-rad",
    "attitude/psi-rad",
)
RAIL_FORCE_PROPERTIES = tuple(
    f"forces/fb{a}-{kind}-lbs" for a in ("x", "y", "z") for kind in ("aero", "prop", "weight")
)
BODY_VELOCITY_PROPERTIES = tuple(f"velocities/{a}-fps" for a in ("u", "v", "w"))
# what the rail hold sets (JsbsimRocket._apply_rail_force, _release_rail) and ignition
RAIL_WRITES = (
    "fcs/throttle-cmd-norm",
    "external_reactions/rail/magnitude",
    "external_reactions/rail/x",
    "external_reactions/rail/y",
    "external_reactions/rail/z",
    "simulation/integrator/rate/rotational",
    "simulation/integrator/position/rotational",
)
WRITE_PROPERTIES = (
    "fcs/throttle-cmd-norm",
    PROP_BRAKE_CMD,
    "atmosphere/wind-north-fps",
    "atmosphere/wind-east-fps",
    "external_reactions/rail/magnitude",
    "external_reactions/rail/x",
    "external_reactions/rail/y",
    "external_reactions/rail/z",
    "simulation/integrator/rate/rotational",
    "simulation/integrator/position/rotational",
    PROP_GROUND_T,
    PROP_GROUND_P,
    PROP_LAPSE,
    PROP_PAD_H,
    "atmosphere/turb-type",
    "atmosphere/turbulence/milspec/severity",
    "atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps",
    "atmosphere/randomseed",
)


# A rule the compiled stretch compiles too (njit of this very function): one implementation.
def clamp_deployment(command: float) -> float:
    """An airbrake command as JSBSim's actuator takes it: within [0, 1] (a finite command; the
    callers refuse others first)."""
    v = 0.0 if 0.0 > command else command
    return 1.0 if 1.0 < v else v


# A rule the compiled stretch compiles too (njit of this very function): one implementation.
def rail_travel_m(
    north_m: float, east_m: float, down_m: float, rail_north: float, rail_east: float, rail_down: float
) -> float:
    """How far the CG has moved along the rail: its displacement from the pad (NED) on the
    rail's unit direction."""
    return north_m * rail_north + east_m * rail_east + down_m * rail_down


# A rule the compiled stretch compiles too (njit of this very function): one implementation.
def rail_reaction(
    force_x: float,
    force_y: float,
    force_z: float,
    mass_slug: float,
    dt_s: float,
    u_fps: float,
    v_fps: float,
    w_fps: float,
    travel_m: float,
) -> tuple[float, float, float]:
    """The rail's reaction on the rocket in body axes (lbf), from the body forces summed (aero,
    propulsion, weight) and the body velocities: it cancels the forces across the rail and the
    velocity across it within half a step's worth of impulse (k = m / dt / 2), and along the rail
    it holds the rocket on its stop while the thrust has not overcome the weight (x force not
    positive, travel at most 0.1 mm)."""
    k = mass_slug / dt_s * 0.5
    rx = (-force_x - k * u_fps) if (force_x <= 0.0 and travel_m <= 1e-4) else 0.0
    return rx, -force_y - k * v_fps, -force_z - k * w_fps


@dataclass(frozen=True)
class LaunchConditions(LaunchSite):
    """The launch site and rail of one flight, and where the CG sits above the ground on the pad."""

    pad_cg_height_m: float

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not math.isfinite(value):
                raise TellsimError(f"launch: {name} must be finite, got {value}")
        if not 45.0 <= self.rail_elevation_deg <= 90.0:
            raise TellsimError(f"launch: rail elevation must be 45..90 deg, got {self.rail_elevation_deg}")
        if self.rail_length_m <= 0:
            raise TellsimError(f"launch: rail length must be positive, got {self.rail_length_m}")

    @property
    def rail_direction_ned(self) -> np.ndarray:
        el, az = math.radians(self.rail_elevation_deg), math.radians(self.rail_azimuth_deg)
        return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), -math.sin(el)])


def ned_factors(lat0_rad: float, h0_m: float) -> tuple[float, float, float]:
    """(metres north per radian of latitude, metres east per radian of longitude before the
    cos(latitude) factor, cos(latitude)) at a reference point on WGS84 (local_ned_m's factors)."""
    s = math.sin(lat0_rad)
    w = math.sqrt(1.0 - WGS84_E2 * s * s)
    r_meridian = WGS84_A_M * (1.0 - WGS84_E2) / w**3
    r_normal = WGS84_A_M / w
    return r_meridian + h0_m, r_normal + h0_m, math.cos(lat0_rad)


def local_ned_m(lat0_rad: float, lon0_rad: float, h0_m: float, lat_rad, lon_rad, h_m):
    """North, east, down of a point relative to a reference, on WGS84 (local tangent, small offsets)."""
    north_per_rad, east_per_rad, cos_lat0 = ned_factors(lat0_rad, h0_m)
    north = (np.asarray(lat_rad) - lat0_rad) * north_per_rad
    east = (np.asarray(lon_rad) - lon0_rad) * east_per_rad * cos_lat0
    down = -(np.asarray(h_m) - h0_m)
    return north, east, down


def jsbsim_failed(exc: BaseException) -> TellsimError:
    """A C++ exception of JSBSim (through its Python wrapper) as one line for people."""
    message = " ".join(str(exc).split()) or type(exc).__name__
    return TellsimError(f"JSBSim failed during the flight: {message}")


def jsbsim_stopped() -> TellsimError:
    """Run() returned false: JSBSim stopped, or (compiled stepping) a C++ exception was caught in
    sim/native/safe_run.cpp, whose message this names."""
    from sim.jsbsim_native import last_jsbsim_error

    caught = last_jsbsim_error()
    if caught:
        return TellsimError(f"JSBSim failed during the flight: {' '.join(caught.split())}")
    return TellsimError("JSBSim stopped the simulation unexpectedly")


class JsbsimRocket:
    """One JSBSim flight of a rocket model, stepped at a fixed dt."""

    def __init__(
        self,
        jsbsim_root: Path,
        model_name: str,
        launch: LaunchConditions,
        atmosphere: Atmosphere,
        wind: Wind,
        dt_s: float = 0.001,
        turbulence_seed: int = 1,
    ):
        os.environ.setdefault("JSBSIM_DEBUG", "0")
        import jsbsim  # imported here so that the banner setting above is in force

        self.dt_s = dt_s
        self.launch = launch
        self.wind = wind
        self._wind_varies = not wind.is_uniform  # a height profile: written every step
        towards = math.radians(wind.from_deg) + math.pi  # the direction the air moves, from north
        self._wind_north_east = (math.cos(towards), math.sin(towards))
        self._fdm = jsbsim.FGFDMExec(str(Path(jsbsim_root).resolve()))
        self._fdm.set_dt(dt_s)  # before load: FCS components cache dt at construction
        if not self._fdm.load_model(model_name):
            raise TellsimError(f"JSBSim could not load model {model_name!r} from {jsbsim_root}")
        pm = self._fdm.get_property_manager()
        self._getters = []
        self._read_nodes = []
        for path in READ_PROPERTIES:
            node = pm.get_node(path)
            if node is None:
                raise TellsimError(f"JSBSim model {model_name!r} lacks property {path}")
            self._getters.append(node.get_double_value)
            self._read_nodes.append(node)
        self._nodes = {}
        for path in WRITE_PROPERTIES:
            node = pm.get_node(path)
            if node is None:
                raise TellsimError(f"JSBSim model {model_name!r} lacks property {path}")
            self._nodes[path] = node
        self._set = {path: node.set_double_value for path, node in self._nodes.items()}

        self._set[PROP_GROUND_T](atmosphere.ground_temperature_k)
        self._set[PROP_GROUND_P](atmosphere.ground_pressure_pa)
        self._set[PROP_LAPSE](atmosphere.effective_lapse_rate_k_per_m)
        self._set[PROP_PAD_H](geopotential_m(launch.elevation_m))
        if wind.turbulence_severity > 0:
            self._set["atmosphere/turb-type"](4)  # Tustin; Milspec (3) goes unstable at rocket speeds
            self._set["atmosphere/turbulence/milspec/severity"](wind.turbulence_severity)
            self._set["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"](wind.speed_mps / M_PER_FT)
            self._set["atmosphere/randomseed"](turbulence_seed)

        fdm = self._fdm
        fdm["ic/lat-geod-deg"] = launch.latitude_deg
        fdm["ic/long-gc-deg"] = launch.longitude_deg
        fdm["ic/terrain-elevation-ft"] = launch.elevation_m / M_PER_FT
        fdm["ic/h-agl-ft"] = launch.pad_cg_height_m / M_PER_FT
        # Exactly 90 deg loses the heading in JSBSim's Euler setters (notes section 2).
        fdm["ic/theta-deg"] = min(launch.rail_elevation_deg, 89.9999)
        fdm["ic/psi-true-deg"] = launch.rail_azimuth_deg % 360.0
        fdm["ic/phi-deg"] = 0.0
        for axis in ("u", "v", "w"):
            fdm[f"ic/{axis}-fps"] = 0.0
        for axis in ("p", "q", "r"):
            fdm[f"ic/{axis}-rad_sec"] = 0.0
        if not fdm.run_ic():
            raise TellsimError("JSBSim failed to initialise the launch conditions")
        self._write_wind(launch.pad_cg_height_m)  # after run_ic, which resets the wind

        self._lat0 = self._getters[1]()
        self._lon0 = self._getters[2]()
        self._h0 = self._getters[3]()
        self._rail_flag = np.ones(1)  # 1.0 while on the rail (keep_rail_flag_in: the flight's state)
        self._rail_dir_floats = tuple(float(c) for c in launch.rail_direction_ned)
        self._ned_factors = ned_factors(self._lat0, self._h0)
        self._rail_force_nodes = {path: pm.get_node(path) for path in RAIL_FORCE_PROPERTIES}
        self._uvw_nodes = {path: pm.get_node(path) for path in BODY_VELOCITY_PROPERTIES}
        self._rail_forces = [node.get_double_value for node in self._rail_force_nodes.values()]
        self._uvw = [node.get_double_value for node in self._uvw_nodes.values()]
        self._set["external_reactions/rail/magnitude"](1.0)
        self._set["simulation/integrator/rate/rotational"](0)
        self._set["simulation/integrator/position/rotational"](0)
        self._apply_rail_force(0.0)
        self.native, self.native_unavailable = self._native_stepper()
        # Let the rail reaction settle (the multistep integrator needs ~40 steps) before anyone
        # looks: the flight's record starts at `start_time_s`.
        self._settle(int(round(SETTLE_TIME_S / dt_s)))
        self.start_time_s = float(self._getters[0]())

    def _settle(self, steps: int) -> None:
        """`steps` of `step` on the pad, in compiled code when JSBSim can be stepped from it
        (sim.rail_kernels.settle_steps: the same steps, a hundred Python calls fewer a flight)."""
        if self.native is None:
            for _ in range(steps):
                self.step()
            return
        from sim.precompiled import kernels_of
        from sim.rail_layout import rail_arrays
        from sim.truth import FLIGHT_STATE

        state = np.zeros(1, dtype=FLIGHT_STATE)
        state["on_rail"] = self._rail_flag[0]
        row = np.empty((1, len(READ_PROPERTIES)))
        taken = kernels_of("sim.rail_kernels").settle_steps(self.native.arrays(), rail_arrays(self), row, state, steps)
        self.on_rail = state["on_rail"][0] != 0.0
        if taken < steps:
            raise jsbsim_stopped()

    def _native_stepper(self) -> tuple[NativeStepper | None, str]:
        """JSBSim stepped from compiled code (sim.jsbsim_native), or (None, why not)."""
        writes = {
            PROP_BRAKE_CMD: self._nodes[PROP_BRAKE_CMD],
            **{path: self._nodes[path] for path in RAIL_WRITES},
            **self._rail_force_nodes,
            **self._uvw_nodes,
        }
        if not self._wind_varies:
            return native_stepper(self._fdm, self._read_nodes, other_nodes=writes)
        wind = self.wind
        rows = [
            wind.speed_mps,
            wind.reference_height_m,
            wind.profile_exponent,
            PROFILE_FLOOR_M,
            *self._wind_north_east,
            self._h0,
            self.launch.pad_cg_height_m,
            M_PER_FT,
        ]
        return native_stepper(
            self._fdm,
            self._read_nodes,
            (self._nodes["atmosphere/wind-north-fps"], self._nodes["atmosphere/wind-east-fps"]),
            self._read_nodes[READ_PROPERTIES.index("position/h-sl-meters")],
            np.array(rows),
            other_nodes=writes,
        )

    # -- commands ---------------------------------------------------------------------------
    def ignite(self) -> None:
        self._set["fcs/throttle-cmd-norm"](1.0)

    brake_command_property = PROP_BRAKE_CMD

    def set_brake_command(self, deployment: float) -> None:
        if not math.isfinite(deployment):
            raise TellsimError(f"airbrake command must be finite, got {deployment}")
        self._set[PROP_BRAKE_CMD](clamp_deployment(deployment))

    # -- stepping ---------------------------------------------------------------------------
    def rail_travel_m(self) -> float:
        """Distance the CG has moved along the rail: local_ned_m from the pad, projected on the rail
        (its factors kept from the pad: the same arithmetic, in floats rather than arrays)."""
        lat0, lon0, h0 = self._lat0, self._lon0, self._h0
        north_per_rad, east_per_rad, cos_lat0 = self._ned_factors
        north = (self._getters[1]() - lat0) * north_per_rad
        east = (self._getters[2]() - lon0) * east_per_rad * cos_lat0
        down = -(self._getters[3]() - h0)
        return rail_travel_m(north, east, down, *self._rail_dir_floats)

    def rail_constants(self) -> tuple[float, ...]:
        """What the rail hold computes with, for compiled callers (sim.compiled_periods): rail
        length, the rail direction (NED), ned_factors, the pad's latitude, longitude and height,
        and dt."""
        return (
            self.launch.rail_length_m,
            *self._rail_dir_floats,
            *self._ned_factors,
            self._lat0,
            self._lon0,
            self._h0,
            self.dt_s,
        )

    def _apply_rail_force(self, travel: float) -> None:
        f = [g() for g in self._rail_forces]
        fx, fy, fz = f[0] + f[1] + f[2], f[3] + f[4] + f[5], f[6] + f[7] + f[8]
        u, v, w = [g() for g in self._uvw]
        rx, ry, rz = rail_reaction(fx, fy, fz, self._getters[13](), self.dt_s, u, v, w, travel)
        self._set["external_reactions/rail/x"](rx)
        self._set["external_reactions/rail/y"](ry)
        self._set["external_reactions/rail/z"](rz)

    @property
    def on_rail(self) -> bool:
        return self._rail_flag[0] != 0.0

    @on_rail.setter
    def on_rail(self, held: bool) -> None:
        self._rail_flag[0] = 1.0 if held else 0.0

    def keep_rail_flag_in(self, flag: np.ndarray) -> None:
        """Keep the on-the-rail flag in `flag` (a one-element float array: the flight's state,
        sim.truth.FLIGHT_STATE's on_rail), which compiled code that holds the rail writes too."""
        flag[0] = self._rail_flag[0]
        self._rail_flag = flag

    def _release_rail(self) -> None:
        self.on_rail = False
        self._set["external_reactions/rail/magnitude"](0.0)
        for axis in ("x", "y", "z"):
            self._set[f"external_reactions/rail/{axis}"](0.0)
        self._set["simulation/integrator/rate/rotational"](1)
        self._set["simulation/integrator/position/rotational"](1)

    def _write_wind(self, height_agl_m: float) -> None:
        """The wind at a height (Wind.velocity_ne_mps, its direction's cosines kept) into JSBSim."""
        speed = self.wind.speed_at(height_agl_m)
        self._set["atmosphere/wind-north-fps"](speed * self._wind_north_east[0] / M_PER_FT)
        self._set["atmosphere/wind-east-fps"](speed * self._wind_north_east[1] / M_PER_FT)

    def _write_wind_here(self) -> None:
        """The wind at the CG's height now (what the next step flies through)."""
        self._write_wind(self._getters[3]() - self._h0 + self.launch.pad_cg_height_m)

    def step(self) -> bool:
        """Advance one dt. Returns True on the step the rocket leaves the rail."""
        if self._wind_varies:
            self._write_wind_here()
        try:
            running = self._fdm.run()
        except Exception as exc:  # noqa: BLE001 - jsbsim's Cython wrapper raises its own exception types
            raise jsbsim_failed(exc) from None
        if not running:
            raise jsbsim_stopped()
        if self.on_rail:
            travel = self.rail_travel_m()
            if travel >= self.launch.rail_length_m:
                self._release_rail()
                return True
            self._apply_rail_force(travel)
        return False

    @property
    def plain_stepping(self) -> bool:
        """True once a step is only fdm.run(), after writing the wind when it varies with height:
        off the rail (then `stepper()` may stand in for `step()`)."""
        return not self.on_rail

    def safe_run(self) -> bool:
        """fdm.run() with jsbsim's exceptions as TellsimError (the Python stepping's Run())."""
        try:
            return self._fdm.run()
        except Exception as exc:  # noqa: BLE001 - jsbsim's Cython wrapper raises its own exception types
            raise jsbsim_failed(exc) from None

    def stepper(self):
        """(run, getters, before_run) for callers that step many times in a row while
        `plain_stepping` (TruthFlight.advance): JSBSim's run() (False: it stopped), the
        READ_PROPERTIES getters, and what to call before each run() (None: nothing; else it
        writes the wind at the current height, as `step` does)."""
        return self.safe_run, self._getters, (self._write_wind_here if self._wind_varies else None)

    # -- reading ----------------------------------------------------------------------------
    def read(self) -> list[float]:
        """This step's raw truth: READ_PROPERTIES, in order."""
        return [g() for g in self._getters]

    @property
    def pad_reference(self) -> tuple[float, float, float]:
        """Geodetic latitude (rad), longitude (rad) and MSL height (m) of the CG on the pad."""
        return self._lat0, self._lon0, self._h0

    def property(self, path: str) -> float:
        """Read any property (slow path, for tests and diagnostics)."""
        return float(self._fdm[path])
