"""The official altimeter: the team's COTS barometric altimeter, whose reading the judges score.

IREC / Spaceport America Cup rules (section 2.5): the apogee that counts is the one the COTS
altimeter records, not GPS and not the team's flight computer. A COTS altimeter converts pressure
with the *standard* atmosphere (sim.standard_atmosphere), so on a hot day, when the air column is
warmer than standard and the same pressure drop spans more metres, it reads low: Juno III at
the SA Cup 2023 read 3151.5 m where its GNSS climbed 3369 m (6.5 %).

This module is world-side: it reads the truth record the way the device would.

1. Pressure at the bay's static port, at the truth's 1 kHz rows: the static pressure at the CG
   moved to the mounting point, p_cg exp(-g0 dh / (R T)), plus the port's error cp(Mach) q if the
   mount gives one (sim.sensors.kernels.barometer, the same physics as the flight computer's
   barometers), then the bay's first-order lag (time constant tau, exact for a piecewise-constant
   input: y_k = y_{k-1} + (1 - exp(-dt / tau)) (x_k - y_{k-1})).
2. Past the truth's last row (the flight stops at apogee) the rocket falls freely:
   h(t) = h_e + v_e (t - t_e) - g0 (t - t_e)^2 / 2 and p(t) = p_e P(h(t)) / P(h_e) in the day's
   atmosphere P. Drag is neglected: below 30 m/s it changes the height by less than 0.3 m in the
   3 s modelled (a = rho V^2 Cd A / 2m < 0.06 m/s^2 for Tell); tests compare it with a truth flight
   flown on past apogee.
3. Samples at the product's rate (its clock not synchronised with ignition: a random phase), with
   white noise and quantisation of the pressure, optionally (`ejection_transients`) the bay
   pressure transients of the ejection, sized from the Juno III log.
4. The ground reference is the mean of the samples in the product's pad window before launch.
   Each sample's height is H(p) - H(p_ground), rounded to the product's altitude resolution.
5. The reported apogee is the maximum height after launch, of the raw samples or of their moving
   average (the product's `apogee_filter`).

Products are TOML files in sim/altimeters/ (rrc3, altos); the rocket file says which one is
flown and where ([official_altimeter]).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim import standard_atmosphere
from sim.altimeter_products import AltimeterProduct
from sim.atmosphere import Atmosphere
from sim.errors import TellsimError
from sim.precompiled import kernels_of
from sim.rocket import OfficialAltimeterMount
from sim.sensors.models import G0, R_AIR
from sim.truth import TruthRecord

kernels = kernels_of("sim.sensors.kernels")  # compiled (sim.precompiled)

FREE_FALL_S = 3.0  # modelled past the truth's last row: the ejection transients end 1.85 s after apogee

# The bay pressure transients of Juno III's ejection (SA Cup 2023, its RRC3 log, 20 Hz): relative
# to the ejection, 0.075 s after the first sample at the log's maximum (24.55 s; the next, 24.60 s,
# holds it, and the one after, 24.65 s, already shows the first transient), triangles of
# (start, peak, end) times and the pressure change at the peak. The first (+7.2 hPa, the charge
# pressurising the bay) lowers the reading; the second (-4.7 hPa, 1.4 s later) raised the log's
# maximum from 3151.5 m to 3213.4 m, and the flight card's apogee is 3213 m.
JUNO3_EJECTION_DELAY_S = 0.075
JUNO3_EJECTION_TRANSIENTS = ((0.000, 0.125, 0.350, +720.0), (1.375, 1.675, 1.825, -470.0))


@dataclass(frozen=True)
class OfficialReading:
    """What the official altimeter recorded; `apogee_agl_m` is the number the judges score."""

    product: str
    apogee_agl_m: float
    apogee_time_s: float
    ground_pressure_pa: float
    ejection_time_s: float | None
    transients: bool
    samples: dict[str, np.ndarray] = field(repr=False, default_factory=dict)


def read_altimeter(
    record: TruthRecord,
    mount: OfficialAltimeterMount,
    product: AltimeterProduct,
    atmosphere: Atmosphere,
    rng: np.random.Generator,
    ejection_s: float | None = None,
) -> OfficialReading:
    """The official reading of one flight (module docstring, steps 1-5); `ejection_s`, the time the
    flight computer fired the drogue (sim.recovery), times the ejection transients when given,
    else they follow the altimeter's own apogee."""
    times, port = _port_pressure(record, mount, atmosphere)
    period = 1.0 / product.sample_rate_hz
    first = -product.ground_average_s - period * rng.random()
    sample_t = np.arange(first, times[-1], period)
    ideal = np.interp(sample_t, times, port)  # before the truth's first row: the pad's pressure
    noise = rng.standard_normal(len(sample_t)) * product.pressure_noise_std_pa
    pressure = _quantise(ideal + noise, product.pressure_resolution_pa)
    pad = sample_t < 0.0
    if not pad.any() or not (sample_t >= 0.0).any():
        raise TellsimError("official altimeter: the flight has no samples on the pad or none after launch")
    ground = float(np.mean(pressure[pad]))
    if not (ground > 0 and np.all(pressure > 0)):
        raise TellsimError(
            f"official altimeter {product.name}: no positive pressure to convert (ground {ground:.1f} Pa)"
        )
    height, filtered = _heights(sample_t, pressure, ground, product)
    apogee_i = _apogee_index(sample_t, filtered)
    ejection = None
    if mount.ejection_transients:
        ejection = (
            float(ejection_s)
            if ejection_s is not None and math.isfinite(ejection_s)
            else float(sample_t[apogee_i] + JUNO3_EJECTION_DELAY_S)
        )
        pressure = _quantise(ideal + noise + ejection_transients(sample_t, ejection), product.pressure_resolution_pa)
        height, filtered = _heights(sample_t, pressure, ground, product)
        apogee_i = _apogee_index(sample_t, filtered)
    return OfficialReading(
        product=product.name,
        apogee_agl_m=float(filtered[apogee_i]),
        apogee_time_s=float(sample_t[apogee_i]),
        ground_pressure_pa=ground,
        ejection_time_s=ejection,
        transients=mount.ejection_transients,
        samples={
            "time_s": sample_t,
            "pressure_pa": pressure,
            "altitude_agl_m": height,
            "filtered_altitude_agl_m": filtered,
        },
    )


def ejection_transients(times: np.ndarray, ejection_s: float) -> np.ndarray:
    """Bay pressure change at `times` [Pa]: the Juno III triangles after an ejection at `ejection_s`."""
    out = np.zeros(len(times))
    for start, peak, end, delta in JUNO3_EJECTION_TRANSIENTS:
        out += delta * np.interp(times - ejection_s, [start, peak, end], [0.0, 1.0, 0.0], left=0.0, right=0.0)
    return out


def _port_pressure(record: TruthRecord, mount: OfficialAltimeterMount, atmosphere: Atmosphere):
    """Steps 1 and 2: (times, pressure at the port after the bay's lag), 1 kHz, free fall appended."""
    c = record.columns
    t = c["time_s"]
    port_mach = np.asarray(mount.static_port_mach, dtype=float)
    port_cp = np.asarray(mount.static_port_cp, dtype=float)
    if len(port_mach):
        mach, qbar = c["mach"], c["dynamic_pressure_pa"]
    else:
        mach = qbar = port_mach
    p = kernels.barometer(
        t,
        t,
        (c["pressure_pa"], c["temperature_k"], mach, qbar),
        (c["pitch_from_vertical_deg"], c["cg_x_m"]),
        float(mount.position_m),
        (G0, R_AIR),
        (port_mach, port_cp),
    )[0]
    dt = record.dt_s
    tau = np.arange(1, int(round(FREE_FALL_S / dt)) + 1) * dt
    h_end, vz_end = float(c["altitude_msl_m"][-1]), -float(c["v_down_mps"][-1])
    h_fall = h_end + vz_end * tau - 0.5 * G0 * tau**2
    p_fall = p[-1] * atmosphere.pressure_pa(h_fall) / atmosphere.pressure_pa(h_end)
    times = np.concatenate([t, t[-1] + tau])
    port = np.concatenate([p, p_fall])
    if mount.port_lag_s > 0:
        port = kernels.first_order_lag(port, 1.0 - math.exp(-dt / mount.port_lag_s))
    return times, port


def _quantise(values: np.ndarray, resolution: float) -> np.ndarray:
    return np.round(values / resolution) * resolution if resolution > 0 else values


def _heights(times: np.ndarray, pressure: np.ndarray, ground_pa: float, product: AltimeterProduct):
    """(each sample's height, the height the apogee is taken from) above the ground reference."""
    height = _quantise(standard_atmosphere.height_above_ground_m(pressure, ground_pa), product.altitude_resolution_m)
    if product.apogee_filter == "none":
        return height, height
    n = max(1, int(round(product.average_window_s * product.sample_rate_hz)))
    averaged = np.convolve(pressure, np.ones(n) / n, mode="full")[: len(pressure)]
    averaged[: n - 1] = pressure[: n - 1]
    filtered = _quantise(standard_atmosphere.height_above_ground_m(averaged, ground_pa), product.altitude_resolution_m)
    return height, filtered


def _apogee_index(times: np.ndarray, filtered: np.ndarray) -> int:
    after = np.flatnonzero(times >= 0.0)
    return int(after[np.argmax(filtered[after])])


def official_reading(
    record: TruthRecord,
    rocket,
    atmosphere: Atmosphere,
    seed: int,
    product: AltimeterProduct | None = None,
    ejection_transients: bool | None = None,
    ejection_s: float | None = None,
) -> OfficialReading:
    """The official altimeter of `rocket` (its [official_altimeter]) on one flight; `product` and
    `ejection_transients` override the rocket file's. Its noise comes from its own stream of the
    flight's seed, so a flight and its unbraked and oracle twins share it."""
    from dataclasses import replace

    from sim.altimeter_products import load_product
    from sim.sensors.sampling import sensor_rng

    mount = rocket.official_altimeter
    if ejection_transients is not None:
        mount = replace(mount, ejection_transients=ejection_transients)
    if product is None:
        product = load_product(mount.product_path(rocket.source.parent))
    return read_altimeter(record, mount, product, atmosphere, sensor_rng(seed, "official_altimeter"), ejection_s)
