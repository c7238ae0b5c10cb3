"""The truth side's small rules, each written once as a plain function.

The Python stepping (sim.truth, sim.jsbsim_adapter, sim.wind) calls them as they are; the
compiled stretch (sim.compiled_periods) and the compiled JSBSim stepping (sim.jsbsim_native)
compile the same functions with numba (`njit(f)`), so there is one implementation of each rule
and the two paths give the same bits (tests/test_compiled_periods.py, tests/test_golden.py).
This module imports no numba: commands that never compile pay nothing for it.
"""

from __future__ import annotations


def ignition_due(time_s: float, dt_s: float) -> bool:
    """The motor is lit on the first step that starts within half a step of t = 0."""
    return time_s + 0.5 * dt_s >= 0.0


def clamp_deployment(command: float) -> float:
    """An airbrake command as JSBSim's actuator takes it: within [0, 1] (a finite command; the
    callers refuse others first)."""
    v = 0.0 if 0.0 > command else command
    return 1.0 if 1.0 < v else v


def wind_profile_speed_mps(
    height_agl_m: float, speed_mps: float, reference_height_m: float, exponent: float, floor_m: float
) -> float:
    """The power-law wind profile V(h) = V_ref (max(h, floor) / h_ref)^alpha (sim.wind.Wind)."""
    return speed_mps * (max(height_agl_m, floor_m) / reference_height_m) ** exponent


def rail_travel_m(
    north_m: float, east_m: float, down_m: float, rail_north: float, rail_east: float, rail_down: float
) -> float:
    """How far the CG has moved along the rail: its displacement from the pad (NED) on the
    rail's unit direction."""
    return north_m * rail_north + east_m * rail_east + down_m * rail_down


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
