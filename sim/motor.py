"""Solid-motor thrust curves: reading RASP `.eng` and CSV files, and the JSBSim thrust table.

JSBSim's solid rocket (FGRocket with a `<thrust_table>`) looks thrust up by *propellant burned*
(lb) and burns propellant at ``mdot = F / (Isp g0)``. So the total impulse is always
``I = Isp g0 m_prop``, whatever the table shape, and we choose

    Isp = I_total / (m_prop g0)                                   (1)

and key the table by the propellant burned up to time t:

    m_burned(t) = (1 / (Isp g0)) * integral_0^t F dt = m_prop * I(t) / I_total     (2)

During the first ``buildup_time_s`` JSBSim multiplies the table value by sin(pi/2 * t/B); to
reproduce the curve's ramp, table values in that region are divided by that factor
(see shared/notes/jsbsim.md, section 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from estimator.constants import G0_MPS2
from sim.config_reader import read_number_pairs
from sim.errors import TellsimError


@dataclass(frozen=True)
class ThrustCurve:
    """A motor's thrust against time, starting at (0, 0) and ending at zero thrust."""

    time_s: np.ndarray
    thrust_n: np.ndarray
    source: str
    clipped_points: int = 0  # small negative points (logging noise) set to zero; see load_thrust_curve

    @property
    def total_impulse_ns(self) -> float:
        """Trapezoidal integral of the curve (the standard for RASP curves)."""
        return float(np.trapezoid(self.thrust_n, self.time_s))

    @property
    def burn_time_s(self) -> float:
        """Time of the last point of the curve (thrust has fallen to zero there)."""
        return float(self.time_s[-1])

    def impulse_at(self, t_s: np.ndarray) -> np.ndarray:
        """Cumulative impulse I(t) in N s (exact for the piecewise-linear curve)."""
        cumulative = np.concatenate(
            [[0.0], np.cumsum(np.diff(self.time_s) * 0.5 * (self.thrust_n[1:] + self.thrust_n[:-1]))]
        )
        t_s = np.asarray(t_s, dtype=float)
        idx = np.clip(np.searchsorted(self.time_s, t_s, side="right") - 1, 0, len(self.time_s) - 2)
        t0 = self.time_s[idx]
        f0 = self.thrust_n[idx]
        slope = (self.thrust_n[idx + 1] - f0) / (self.time_s[idx + 1] - t0)
        dt = np.clip(t_s - t0, 0.0, None)
        value = cumulative[idx] + f0 * dt + 0.5 * slope * dt**2
        return np.where(t_s >= self.time_s[-1], cumulative[-1], value)


def _read_pairs_eng(path: Path) -> list[tuple[float, float]]:
    pairs: list[tuple[float, float]] = []
    header_seen = False
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise TellsimError(f"{path}: not a text (UTF-8) file") from None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split(";", 1)[0].strip()
        if not line:
            continue
        if not header_seen:
            header_seen = True  # "name diameter length delays prop_mass total_mass maker"
            continue
        fields = line.split()
        if len(fields) < 2:
            raise TellsimError(f"{path}:{lineno}: expected 'time_s thrust_N', got {raw!r}")
        try:
            pairs.append((float(fields[0]), float(fields[1])))
        except ValueError:
            raise TellsimError(f"{path}:{lineno}: not a number in {raw!r}") from None
    return pairs


NEGATIVE_NOISE_FRACTION = 0.02  # the Juno III static test's tail reaches -1.8 % of its peak


def load_thrust_curve(path: Path) -> ThrustCurve:
    """Read a RASP `.eng` or a CSV thrust curve and check it is a usable solid-motor curve.

    An implicit (0 s, 0 N) start is added if the file does not begin at t = 0. Negative thrust
    down to NEGATIVE_NOISE_FRACTION of the peak (logging noise of static tests, e.g. the tail of the
    Juno III motor's curve) is set to zero and counted in `clipped_points`, which `tellsim fly` and
    `tellsim build` report; a more negative point is refused.
    """
    path = Path(path)
    if not path.is_file():
        raise TellsimError(f"motor thrust curve not found: {path}")
    pairs = _read_pairs_eng(path) if path.suffix.lower() == ".eng" else read_number_pairs(path)
    if len(pairs) < 2:
        raise TellsimError(f"{path}: fewer than two (time, thrust) points")
    t = np.array([p[0] for p in pairs])
    f = np.array([p[1] for p in pairs])
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(f))):
        raise TellsimError(f"{path}: thrust curve contains NaN or infinite values")
    negative = f < 0.0
    if np.any(f < -NEGATIVE_NOISE_FRACTION * max(f.max(), 0.0)):
        i = int(np.argmin(f))
        raise TellsimError(
            f"{path}: thrust {f[i]:g} N at {t[i]:g} s is negative beyond logging noise "
            f"({100 * NEGATIVE_NOISE_FRACTION:g} % of the peak); fix the curve"
        )
    f = np.where(negative, 0.0, f)
    if np.any(np.diff(t) <= 0):
        raise TellsimError(f"{path}: thrust curve times must be strictly increasing")
    if t[0] < 0:
        raise TellsimError(f"{path}: thrust curve starts at negative time {t[0]} s")
    if t[0] > 0:
        t = np.concatenate([[0.0], t])
        f = np.concatenate([[0.0], f])
    if f[-1] > 0:
        raise TellsimError(f"{path}: thrust curve must end at zero thrust (last point {f[-1]} N)")
    if f.max() <= 0:
        raise TellsimError(f"{path}: thrust curve has no positive thrust")
    return ThrustCurve(time_s=t, thrust_n=f, source=str(path), clipped_points=int(np.count_nonzero(negative)))


def reshaped(
    curve: ThrustCurve, burn_time_s: float | None = None, total_impulse_ns: float | None = None
) -> ThrustCurve:
    """The curve stretched in time to `burn_time_s` and scaled in thrust to `total_impulse_ns`
    (either may be None: kept), the way teams quote a motor from a static test rescaled to its
    measured burn and impulse (RocketPy's `reshape_thrust_curve`):

        t' = t B / B0,    F' = F (I / I0) (B0 / B),    so that  integral F' dt' = I.
    """
    stretch = 1.0 if burn_time_s is None else burn_time_s / curve.burn_time_s
    impulse = curve.total_impulse_ns if total_impulse_ns is None else total_impulse_ns
    return ThrustCurve(
        time_s=curve.time_s * stretch,
        thrust_n=curve.thrust_n * (impulse / curve.total_impulse_ns) / stretch,
        source=curve.source,
        clipped_points=curve.clipped_points,
    )


@dataclass(frozen=True)
class JsbsimThrustTable:
    """The rows of a JSBSim `<thrust_table>`: propellant burned (kg) -> vacuum thrust (N)."""

    propellant_burned_kg: np.ndarray
    thrust_n: np.ndarray
    isp_s: float


def jsbsim_thrust_table(
    curve: ThrustCurve, propellant_mass_kg: float, buildup_time_s: float, step_s: float = 0.005
) -> JsbsimThrustTable:
    """Resample the curve every `step_s` and key it by propellant burned, equations (1) and (2).

    Keys are rounded to 1e-6 kg and made strictly increasing (JSBSim rejects a table whose keys
    repeat once printed). The last key equals the propellant mass, so the tank empties exactly as
    the table ends.
    """
    impulse = curve.total_impulse_ns
    isp_s = impulse / (propellant_mass_kg * G0_MPS2)
    t = np.arange(0.0, curve.burn_time_s, step_s)
    t = np.concatenate([t, [curve.burn_time_s]])
    thrust = np.interp(t, curve.time_s, curve.thrust_n)
    burned = propellant_mass_kg * curve.impulse_at(t) / impulse
    if buildup_time_s > 0:
        ramp = np.sin(0.5 * math.pi * np.clip(t / buildup_time_s, 0.0, 1.0))
        in_ramp = (t > 0) & (t < buildup_time_s)
        thrust = np.where(in_ramp, thrust / np.where(in_ramp, ramp, 1.0), thrust)
        # At t = 0 use the limit of F(t)/sin(pi t / 2B) = F'(0) * 2B / pi (must be > 0 to ignite).
        slope0 = (np.interp(step_s, curve.time_s, curve.thrust_n) - curve.thrust_n[0]) / step_s
        thrust[0] = max(slope0 * 2.0 * buildup_time_s / math.pi, 1.0)
    else:
        thrust[0] = max(thrust[0], np.interp(step_s, curve.time_s, curve.thrust_n))
    keys = np.round(burned, 6)
    keep = np.concatenate([[True], np.diff(keys) > 0])
    keys, thrust = keys[keep], thrust[keep]
    keys[-1] = round(propellant_mass_kg, 6)
    thrust[-1] = curve.thrust_n[-1]
    return JsbsimThrustTable(propellant_burned_kg=keys, thrust_n=thrust, isp_s=isp_s)
