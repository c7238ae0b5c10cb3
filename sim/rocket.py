"""The rocket description: one TOML file validated once into an immutable record.

It is the single source for the JSBSim files (`sim.jsbsim_build`) and, later, for the flight
computer's own drag and mass model. Nothing about a particular rocket is written in Python.
Lengths are from the nose tip, positive aft (JSBSim's structural frame, x aft).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim import barrowman
from sim.config_reader import Section, raise_problems, read_number_pairs, read_number_rows, read_toml
from sim.errors import TellsimError
from sim.motor import ThrustCurve, load_thrust_curve, reshaped


@dataclass(frozen=True)
class Fins:
    count: int
    root_chord_m: float
    tip_chord_m: float
    span_m: float
    sweep_m: float
    root_leading_edge_m: float
    thickness_m: float
    body_diameter_m: float | None = None  # the body under the fins, when not the reference diameter


@dataclass(frozen=True)
class Transition:
    """A conical shoulder or boat tail: fore end `position_m` from the nose tip."""

    position_m: float
    length_m: float
    fore_diameter_m: float
    aft_diameter_m: float


@dataclass(frozen=True)
class Motor:
    curve: ThrustCurve
    total_mass_kg: float
    propellant_mass_kg: float
    length_m: float
    diameter_m: float
    aft_end_m: float
    grain_bore_m: float
    buildup_time_s: float
    cg_m: float | None = None  # the loaded motor's CG from the nose, when not its case's centre

    @property
    def case_mass_kg(self) -> float:
        """Zero when the file counts the case in the airframe's mass (total = propellant)."""
        return self.total_mass_kg - self.propellant_mass_kg

    @property
    def centre_m(self) -> float:
        """Where the case and the propellant sit: `cg_m`, or the middle of the case."""
        return self.cg_m if self.cg_m is not None else self.aft_end_m - 0.5 * self.length_m


@dataclass(frozen=True)
class Servo:
    """The airbrake's servo against the flaps' hinge moment ([airbrakes.servo]).

    Hinge moment, from the flaps' drag increment acting at an effective lever arm at the servo:
        M_h = q S_ref dCd(deployment, Mach) lever                                     [N m]
    A DC servo's torque-speed line: opening against M_h it moves at
        rate = no_load_rate (1 - M_h / M_stall), 0 from M_stall on (stalled);
    closing, the load helps: the no-load rate (CHOICE: conservative). Backlash is JSBSim's
    actuator hysteresis: a reversal first crosses `backlash` of free play."""

    stall_torque_nm: float
    hinge_lever_m: float
    backlash: float = 0.0

    def hinge_moment_nm(self, qbar_pa, delta_cd, reference_area_m2: float):
        return qbar_pa * reference_area_m2 * delta_cd * self.hinge_lever_m

    def opening_rate_per_s(self, no_load_rate_per_s: float, hinge_moment_nm):
        import numpy as np

        return no_load_rate_per_s * np.maximum(0.0, 1.0 - np.asarray(hinge_moment_nm) / self.stall_torque_nm)


@dataclass(frozen=True)
class Airbrakes:
    location_m: float
    rate_limit_per_s: float  # the no-load rate with a servo
    lag_time_constant_s: float
    deployment: tuple[float, ...]
    mach: tuple[float, ...]
    delta_cd: tuple[tuple[float, ...], ...]  # [deployment][mach]
    servo: Servo | None = None  # None: a constant rate limit

    def delta_cd_at(self, deployment: float, mach: float) -> float:
        """Bilinear interpolation, clamped at the table edges (as JSBSim's FGTable does)."""
        col = [np.interp(mach, self.mach, row) for row in self.delta_cd]
        return float(np.interp(deployment, self.deployment, col))


@dataclass(frozen=True)
class OfficialAltimeterMount:
    """The official (COTS) altimeter as flown: which product (sim/altimeters/, or a product TOML
    relative to the rocket file), where its bay's static port is, the bay's pressure lag, an
    optional port error cp(Mach) q, and whether its ejection's bay pressure transients are
    recorded (sim.official_altimeter)."""

    product: str
    position_m: float
    port_lag_s: float = 0.0
    static_port_mach: tuple[float, ...] = ()
    static_port_cp: tuple[float, ...] = ()
    ejection_transients: bool = False

    def product_path(self, relative_to: Path):
        from sim.altimeter_products import product_path

        return product_path(self.product, relative_to)


NO_AIRBRAKES = Airbrakes(
    location_m=0.0,
    rate_limit_per_s=2.0,
    lag_time_constant_s=0.0,
    deployment=(0.0, 1.0),
    mach=(0.0, 2.0),
    delta_cd=((0.0, 0.0), (0.0, 0.0)),
)  # a rocket file without [airbrakes]


@dataclass(frozen=True)
class LaunchSite:
    latitude_deg: float
    longitude_deg: float
    elevation_m: float
    rail_length_m: float
    rail_elevation_deg: float
    rail_azimuth_deg: float


def combined_cg_m(airframe_mass_kg: float, airframe_cg_m: float, motor: Motor, propellant_kg: float) -> float:
    """CG of airframe + motor case + remaining propellant (both at the motor centre)."""
    m_motor = motor.case_mass_kg + propellant_kg
    return (airframe_mass_kg * airframe_cg_m + m_motor * motor.centre_m) / (airframe_mass_kg + m_motor)


@dataclass(frozen=True)
class Rocket:
    """A validated rocket description (see aircraft/tell/rocket.toml for every field's meaning)."""

    name: str
    description: str
    source: Path
    target_apogee_agl_m: float
    length_m: float
    diameter_m: float
    nose_shape: str
    nose_length_m: float
    fins: Fins
    airframe_mass_kg: float
    airframe_cg_m: float
    airframe_ixx_kgm2: float
    airframe_iyy_kgm2: float
    motor: Motor
    cd_mach: tuple[float, ...]
    cd_power_off: tuple[float, ...]
    cd_power_on: tuple[float, ...] | None
    normal_force_slope_per_rad: float
    cp_m: float
    pitch_damping_cmq: float
    roll_damping_clp: float
    airbrakes: Airbrakes
    launch: LaunchSite
    official_altimeter: OfficialAltimeterMount
    recovery: object | None = None  # sim.recovery.Recovery: parachutes (None: the flight ends at apogee)
    transitions: tuple[Transition, ...] = ()
    rail_button_aft_m: float | None = None  # the aft-most rail button, from the nose tip

    @property
    def rail_guided_travel_m(self) -> float:
        """How far the rocket moves before it leaves the rail. With the aft rail button given, the
        rocket stands on the rail's foot and leaves when that last button passes the rail's top:
        travel = rail length - (length - aft button position). Without it, when the CG has moved
        one rail length (an upper bound)."""
        button = self.rail_button_aft_m
        return self.launch.rail_length_m - (self.length_m - button) if button is not None else self.launch.rail_length_m

    def barrowman_components(self) -> list:
        return barrowman_components(self.nose_shape, self.nose_length_m, self.transitions, self.fins, self.diameter_m)

    @property
    def has_airbrakes(self) -> bool:
        return any(v != 0.0 for row in self.airbrakes.delta_cd for v in row)

    @property
    def reference_area_m2(self) -> float:
        return math.pi * (0.5 * self.diameter_m) ** 2

    @property
    def liftoff_mass_kg(self) -> float:
        return self.airframe_mass_kg + self.motor.total_mass_kg

    @property
    def burnout_mass_kg(self) -> float:
        return self.liftoff_mass_kg - self.motor.propellant_mass_kg

    def cg_m(self, propellant_kg: float) -> float:
        """CG from the nose with `propellant_kg` left (propellant CG fixed at the motor centre)."""
        return combined_cg_m(self.airframe_mass_kg, self.airframe_cg_m, self.motor, propellant_kg)

    def static_margin_cal(self, propellant_kg: float) -> float:
        return (self.cp_m - self.cg_m(propellant_kg)) / self.diameter_m

    def cd_at(self, mach: float, burning: bool = False) -> float:
        table = self.cd_power_on if (burning and self.cd_power_on is not None) else self.cd_power_off
        return float(np.interp(mach, self.cd_mach, table))


def barrowman_components(nose_shape: str, nose_length_m: float, transitions, fins: Fins, diameter_m: float) -> list:
    """Nose, transitions and fins as Barrowman components (sim/barrowman.py), reference diameter d."""
    return [
        barrowman.nose_component(nose_shape, nose_length_m),
        *(
            barrowman.transition_component(t.position_m, t.length_m, t.fore_diameter_m, t.aft_diameter_m, diameter_m)
            for t in transitions
        ),
        barrowman.fin_component(
            fins.count,
            fins.root_chord_m,
            fins.tip_chord_m,
            fins.span_m,
            fins.sweep_m,
            fins.root_leading_edge_m,
            fins.body_diameter_m or diameter_m,
            diameter_m,
        ),
    ]


def _read_curve_file(path: Path, scale: float, name: str) -> tuple[list[float], list[float]]:
    if not path.is_file():
        raise TellsimError(f"{name}: drag curve file not found: {path}")
    pairs = read_number_pairs(path)
    mach = [m for m, _ in pairs]
    cd = [c * scale for _, c in pairs]
    if len(mach) < 2:
        raise TellsimError(f"{path}: fewer than two (mach, cd) rows")
    return mach, cd


DEFAULT_TARGET_AGL_M = 3048.0  # the 10k ft category; a rocket file may give its own target
GRAIN_BORE_FRACTION = 0.3  # CHOICE: a BATES core of 30 % of the motor's diameter (shapes the grain inertia only)
DEFAULT_ROLL_DAMPING_CLP = -5.0  # CHOICE: untwisted fins; only keeps the roll bounded
MAX_FIN_SPAN_CALIBRES = 5.0  # a fin reaching out further than five body diameters is a typo, not a design
MAX_RAIL_M = 30.0  # the longest launch towers are about 20 m
MIN_RAIL_TRAVEL_M = 0.5  # guided travel shorter than this is a typo, not a launcher
MIN_PLAUSIBLE_CD = 0.05  # a whole rocket below this is a corrupt table row, not a real drag coefficient


DRAG_CURVE_FORMS = (
    'either { file = "cd.csv", scale = 1.0, max_mach = 1.2 } (a CSV of mach, cd rows; scale and '
    "max_mach optional) or "
    "{ mach = [0.1, 0.5, 0.9], cd = [0.40, 0.38, 0.45] }"
)


def _drag_curve(sec: Section, key: str, base: Path) -> tuple[list[float], list[float]]:
    """A drag curve is either {file = "...", scale = x} or {mach = [...], cd = [...]}."""
    if not isinstance(sec.raw(key), dict):
        raise sec.error(key, f"must be a table: {DRAG_CURVE_FORMS}")
    sub = sec.section(key)
    if sub.has("file"):
        path = base / sub.string("file")
        scale = sub.number("scale", positive=True, default=1.0)
        mach, cd = _read_curve_file(path, scale, f"{sec.source}: {key}")
        max_mach = sub.optional_number("max_mach", positive=True)
        if max_mach is not None:  # rows beyond it dropped (a table corrupt above)
            kept = [(m, c) for m, c in zip(mach, cd) if m <= max_mach]
            mach, cd = [m for m, _ in kept], [c for _, c in kept]
    else:
        mach, cd = sub.number_list("mach", min_length=2), sub.number_list("cd", min_length=2)
        if len(mach) != len(cd):
            raise sub.error("cd", "must have as many values as mach")
    sub.finish()
    if any(b <= a for a, b in zip(mach, mach[1:])):
        raise sec.error(key, "Mach values must be strictly increasing")
    for m, c in zip(mach, cd):
        if not c >= MIN_PLAUSIBLE_CD:
            raise sec.error(
                key,
                f"drag coefficient {c:g} at Mach {m:g} is not drag (below {MIN_PLAUSIBLE_CD}): "
                "a corrupt row? (the Juno III file's rows above Mach 1 are; drop them)",
            )
    if any(m < 0 for m in mach):
        raise sec.error(key, "Mach values must not be negative")
    return mach, cd


def _official_altimeter(
    doc: Section, base: Path, length_m: float | None, airframe_cg_m: float
) -> OfficialAltimeterMount:
    """[official_altimeter] (optional): the default is an RRC3 at the airframe's CG, no lag."""
    from sim.altimeter_products import DEFAULT_PRODUCT, load_product, product_path

    if not doc.has("official_altimeter"):
        return OfficialAltimeterMount(DEFAULT_PRODUCT, airframe_cg_m)
    s = doc.section("official_altimeter")
    product = s.string("product", default=DEFAULT_PRODUCT)
    try:
        path = product_path(product, base)
        if not path.is_file():
            raise TellsimError(f"official altimeter product file not found: {path}")
        load_product(path)
    except TellsimError as exc:
        raise TellsimError(f"{doc.source}: official_altimeter.product: {exc}") from None
    mach, cp = (), ()
    if s.has("static_port"):
        port = s.section("static_port")
        mach, cp = port.number_list("mach", min_length=2), port.number_list("cp", min_length=2)
        if len(mach) != len(cp):
            raise port.error("cp", "must have as many values as mach")
        if any(b <= a for a, b in zip(mach, mach[1:])):
            raise port.error("mach", "must be strictly increasing")
        port.finish()
    mount = OfficialAltimeterMount(
        product=product,
        position_m=s.number("position_m", minimum=0.0, maximum=length_m, default=airframe_cg_m),
        port_lag_s=s.number("port_lag_s", minimum=0.0, maximum=5.0, default=0.0),
        static_port_mach=tuple(mach),
        static_port_cp=tuple(cp),
        ejection_transients=s.boolean("ejection_transients", default=False),
    )
    s.finish()
    return mount


def _whole_rocket_cd_table(b: Section, base: Path) -> tuple[list[float], list[float], list[list[float]]]:
    """`cd_total = { file = "cd.csv" }`: the whole rocket's Cd on a deployment x Mach grid, rows of
    (deployment, mach, cd), the form real teams' airbrake tables take (CFD or wind tunnel, e.g.
    Camoes 2023). The increment is dCd(d, M) = Cd(d, M) - Cd(0, M); the clean curve stays the
    file's cd_power_off. An increment below zero (the table's noise at small deployments) is zero."""
    if not isinstance(b.raw("cd_total"), dict):
        raise b.error("cd_total", 'must be a table: { file = "cd.csv" } with rows of deployment, mach, cd')
    sub = b.section("cd_total")
    path = base / sub.string("file")
    sub.finish()
    if not path.is_file():
        raise b.error("cd_total", f"file not found: {path}")
    rows = read_number_rows(path, 3)
    deployment = sorted({d for d, _, _ in rows})
    mach = sorted({m for _, m, _ in rows})
    cd = {(d, m): c for d, m, c in rows}
    if len(deployment) < 2 or len(mach) < 2:
        raise b.error("cd_total", f"{path}: needs at least two deployments and two Mach numbers")
    missing = [(d, m) for d in deployment for m in mach if (d, m) not in cd]
    if missing:
        raise b.error(
            "cd_total", f"{path}: not a full grid: no row for deployment {missing[0][0]:g}, Mach {missing[0][1]:g}"
        )
    if deployment[0] != 0.0 or deployment[-1] != 1.0:
        raise b.error("cd_total", f"{path}: deployments must run from 0 (stowed) to 1 (full)")
    table = [[max(0.0, cd[(d, m)] - cd[(0.0, m)]) for m in mach] for d in deployment]
    return deployment, mach, table


def _airbrakes(doc: Section, length: float | None, base: Path) -> Airbrakes:
    """[airbrakes]: the deployment x Mach table of dCd, the actuator and (optional) its servo."""
    b = doc.section("airbrakes")
    if b.has("cd_total"):
        for key in ("deployment", "mach", "delta_cd"):
            if b.has(key):
                raise b.error(key, "and cd_total both given: give the increment table or the whole-rocket table")
        b.know("deployment", "mach", "delta_cd")
        deployment, brake_mach, table = _whole_rocket_cd_table(b, base)
    else:
        b.know("cd_total")
        deployment = b.number_list("deployment", min_length=2)
        brake_mach = b.number_list("mach", min_length=2)
        table = b.matrix("delta_cd", len(deployment), len(brake_mach))
    if deployment[0] != 0.0 or deployment[-1] != 1.0 or any(y <= x for x, y in zip(deployment, deployment[1:])):
        raise b.error("deployment", "must rise strictly from 0.0 to 1.0")
    if any(y <= x for x, y in zip(brake_mach, brake_mach[1:])):
        raise b.error("mach", "must be strictly increasing")
    if any(v != 0.0 for v in table[0]):
        raise b.error("delta_cd", "first row (deployment 0) must be all zero: stowed brakes add no drag")
    if any(v < 0 for row in table for v in row):
        raise b.error("delta_cd", "must not be negative")
    servo = None
    if b.has("servo"):
        sv = b.section("servo")
        servo = Servo(
            stall_torque_nm=sv.number("stall_torque_nm", positive=True, maximum=1000.0),
            hinge_lever_m=sv.number("hinge_lever_m", positive=True, maximum=1.0),
            backlash=sv.number("backlash", minimum=0.0, maximum=0.2, default=0.0),
        )
        sv.finish()
    airbrakes = Airbrakes(
        location_m=b.number("location_m", minimum=0.0, maximum=length, default=0.0),  # not used by the physics
        rate_limit_per_s=b.number("rate_limit_per_s", positive=True),
        lag_time_constant_s=b.number("lag_time_constant_s", minimum=0.0),
        deployment=tuple(deployment),
        mach=tuple(brake_mach),
        delta_cd=tuple(tuple(row) for row in table),
        servo=servo,
    )
    b.finish()

    return airbrakes


def _buildup_from(curve: ThrustCurve) -> float:
    """JSBSim's thrust build-up time when the file gives none: the curve's first knot after zero,
    held to 10-200 ms (the rise a RASP file resolves)."""
    knots = curve.time_s[curve.time_s > 0]
    return float(min(max(knots[0] if len(knots) else 0.05, 0.01), 0.2))


def load_rocket(path: Path) -> Rocket:
    """Read and validate a rocket description; raises one `TellsimError` naming every problem of
    the file (keys missing, misspelt, of the wrong type or out of range, and checks between keys:
    all of them in one line, as a compiler reports a file's errors)."""
    path = Path(path).resolve() if Path(path).exists() else Path(path)
    data = read_toml(path)
    problems: list[str] = []
    doc = Section(data, "", path, problems)
    rocket = doc.attempt(lambda: _read_rocket(doc, path))
    raise_problems(problems, path)
    return rocket


def _read_rocket(doc: Section, path: Path) -> Rocket | None:
    """Each section is read on its own (`Section.attempt`), so a problem in one does not hide the
    problems of the next; checks that need another section's values run only when it was clean."""
    base = path.parent

    r = doc.section("rocket")
    name = r.string("name")
    if name and not name.isidentifier():
        doc.attempt(lambda: _raise(r.error("name", f"must be a plain identifier (letters, digits, _), got {name!r}")))
    description = r.string("description", default="")
    target = r.number("target_apogee_agl_m", positive=True, default=DEFAULT_TARGET_AGL_M)
    r.finish()

    before = doc.problem_count()
    g = doc.section("geometry")
    length = g.number("length_m", positive=True)
    diameter = g.number("diameter_m", positive=True)
    length_ok = doc.problem_count() == before
    length_bound = length if length_ok else None
    n = g.section("nose")
    nose_shape = n.string("shape", choices=tuple(barrowman.NOSE_CP_FRACTION))
    nose_length = n.number("length_m", positive=True, maximum=length_bound)
    n.finish()
    fins = doc.attempt(lambda: _fins(g.section("fins"), length, diameter, length_ok))
    transitions = _transitions(g, length, diameter, length_ok)
    button = g.optional_number("rail_button_aft_m", positive=True, maximum=length_bound)
    g.finish()
    geometry_ok = doc.problem_count() == before

    before = doc.problem_count()
    m = doc.section("mass")
    a = m.section("airframe")
    airframe_mass = a.number("mass_kg", positive=True)
    airframe_cg = a.number("cg_m", minimum=0.0, maximum=length_bound)
    ixx = a.number("ixx_kgm2", positive=True)
    iyy = a.number("iyy_kgm2", positive=True)
    a.finish()
    m.finish()
    mass_ok = doc.problem_count() == before

    before = doc.problem_count()
    motor = doc.attempt(lambda: _motor(doc, base, length_bound, diameter if length_ok else None))
    motor_ok = doc.problem_count() == before and motor is not None

    ae = doc.section("aerodynamics")
    drag = doc.attempt(lambda: _drag_curve(ae, "cd_power_off", base))
    cd_on = None
    if ae.has("cd_power_on"):
        drag_on = doc.attempt(lambda: _drag_curve(ae, "cd_power_on", base))
        if drag is not None and drag_on is not None:
            cd_on = tuple(float(x) for x in np.interp(drag[0], *drag_on))
    cna_given = ae.optional_number("normal_force_slope_per_rad", positive=True)
    cp_given = ae.optional_number("cp_m", minimum=0.0, maximum=length_bound)
    cmq = ae.optional_number("pitch_damping_cmq", maximum=0.0)
    clp = ae.number("roll_damping_clp", maximum=0.0, default=DEFAULT_ROLL_DAMPING_CLP)
    ae.finish()

    airbrakes = doc.attempt(lambda: _airbrakes(doc, length_bound, base)) if doc.has("airbrakes") else NO_AIRBRAKES

    la = doc.section("launch")
    launch = LaunchSite(
        latitude_deg=la.number("latitude_deg", minimum=-89.0, maximum=89.0),
        longitude_deg=la.number("longitude_deg", minimum=-180.0, maximum=360.0),
        elevation_m=la.number("elevation_m", minimum=-400.0, maximum=8000.0),
        rail_length_m=la.number("rail_length_m", minimum=0.5, maximum=MAX_RAIL_M),
        rail_elevation_deg=la.number("rail_elevation_deg", minimum=45.0, maximum=90.0),
        rail_azimuth_deg=la.number("rail_azimuth_deg", minimum=-360.0, maximum=360.0),
    )
    la.finish()
    if button is not None and length_ok and launch.rail_length_m - (length - button) < MIN_RAIL_TRAVEL_M:
        doc.attempt(
            lambda: _raise(
                g.error(
                    "rail_button_aft_m",
                    f"is {length - button:g} m above the tail: the "
                    f"rocket would leave a {launch.rail_length_m:g} m rail within "
                    f"{MIN_RAIL_TRAVEL_M} m",
                )
            )
        )
    altimeter = doc.attempt(lambda: _official_altimeter(doc, base, length_bound, airframe_cg if mass_ok else 0.0))
    from sim.recovery import read_recovery

    recovery = doc.attempt(lambda: read_recovery(doc))
    doc.finish()
    if doc.problem_count() or not (geometry_ok and mass_ok and motor_ok):
        return None

    # Every key is good: the values that need several sections.
    prop_mass = motor.propellant_mass_kg
    components = barrowman_components(nose_shape, nose_length, transitions, fins, diameter)
    cna_b, cp_b = barrowman.combine(components)
    cna = cna_given or cna_b
    cp = cp_given or cp_b
    if cmq is None:
        # Damping about the mean of the lift-off and burnout CGs (the CG moves ~0.1 m in the burn).
        mean_cg = 0.5 * (
            combined_cg_m(airframe_mass, airframe_cg, motor, prop_mass)
            + combined_cg_m(airframe_mass, airframe_cg, motor, 0.0)
        )
        cmq = barrowman.pitch_damping_cmq(components, mean_cg, diameter)
    cd_mach, cd_off = drag
    rocket = Rocket(
        name=name,
        description=description,
        source=path,
        target_apogee_agl_m=target,
        length_m=length,
        diameter_m=diameter,
        nose_shape=nose_shape,
        nose_length_m=nose_length,
        fins=fins,
        airframe_mass_kg=airframe_mass,
        airframe_cg_m=airframe_cg,
        airframe_ixx_kgm2=ixx,
        airframe_iyy_kgm2=iyy,
        motor=motor,
        cd_mach=tuple(cd_mach),
        cd_power_off=tuple(cd_off),
        cd_power_on=cd_on,
        normal_force_slope_per_rad=cna,
        cp_m=cp,
        pitch_damping_cmq=cmq,
        roll_damping_clp=clp,
        airbrakes=airbrakes,
        launch=launch,
        official_altimeter=altimeter,
        recovery=recovery,
        transitions=transitions,
        rail_button_aft_m=button,
    )
    if rocket.static_margin_cal(prop_mass) <= 0:
        raise TellsimError(
            f"{path}: rocket is statically unstable at lift-off: CP {cp:.3f} m is ahead of "
            f"CG {rocket.cg_m(prop_mass):.3f} m"
        )
    return rocket


def _raise(exc: Exception) -> None:
    raise exc


def _fin_sweep_m(f: Section, span_m: float) -> float:
    """The leading edge's sweep as a length along the body (`sweep_m`) or as an angle from the
    normal to the body (`sweep_angle_deg`, OpenRocket's and RocketPy's form): sweep = span tan(angle)."""
    if not f.has("sweep_angle_deg"):
        f.know("sweep_angle_deg")
        return f.number("sweep_m", minimum=0.0)
    if f.has("sweep_m"):
        f.know("sweep_m")
        f.attempt(lambda: _raise(f.error("sweep_angle_deg", "and sweep_m both given: give one of them")))
    angle = f.number("sweep_angle_deg", minimum=0.0, maximum=80.0)
    return span_m * math.tan(math.radians(angle))


def _fins(f: Section, length: float, diameter: float, length_ok: bool) -> Fins:
    """[geometry.fins]: one trapezoidal fin set, checked against the body it sits on."""
    before = f.problem_count()
    count = f.integer("count", minimum=2)
    root_chord_m = f.number("root_chord_m", positive=True)
    tip_chord_m = f.number("tip_chord_m", minimum=0.0)
    span_m = f.number("span_m", positive=True)
    fins = Fins(
        count=count,
        root_chord_m=root_chord_m,
        tip_chord_m=tip_chord_m,
        span_m=span_m,
        sweep_m=_fin_sweep_m(f, span_m),
        root_leading_edge_m=f.number("root_leading_edge_m", positive=True, maximum=length if length_ok else None),
        thickness_m=f.number("thickness_m", positive=True, default=0.005),  # not used: Barrowman ignores it
        body_diameter_m=f.optional_number("body_diameter_m", positive=True, maximum=diameter),
    )
    f.finish()
    if not length_ok or f.problem_count() != before:
        return fins
    if fins.root_leading_edge_m + fins.root_chord_m > length + 1e-9:
        raise f.error(
            "root_leading_edge_m",
            f"+ root_chord_m = {fins.root_leading_edge_m + fins.root_chord_m:g} m "
            f"puts the fins past the tail ({length:g} m)",
        )
    if fins.span_m > MAX_FIN_SPAN_CALIBRES * diameter:
        raise f.error("span_m", f"{fins.span_m:g} m is more than {MAX_FIN_SPAN_CALIBRES} body diameters: a typo?")
    if fins.sweep_m + fins.tip_chord_m > length:
        raise f.error("sweep_m", "+ tip_chord_m is longer than the rocket")
    return fins


def _transitions(g: Section, length: float, diameter: float, length_ok: bool) -> tuple[Transition, ...]:
    """[[geometry.transitions]]: conical shoulders and boat tails (fore_diameter_m defaults to the body's)."""
    if not g.has("transitions"):
        return ()
    items = g.raw("transitions")
    if not isinstance(items, list):
        g.attempt(lambda: _raise(g.error("transitions", "must be a list of tables: [[geometry.transitions]]")))
        return ()
    out = []
    for i, item in enumerate(items):
        t = g.item_section("transitions", i, item)
        before = t.problem_count()
        transition = Transition(
            position_m=t.number("position_m", minimum=0.0, maximum=length if length_ok else None),
            length_m=t.number("length_m", positive=True),
            fore_diameter_m=t.number("fore_diameter_m", positive=True, default=diameter),
            aft_diameter_m=t.number("aft_diameter_m", positive=True),
        )
        t.finish()
        if t.problem_count() != before:
            continue
        if length_ok and transition.position_m + transition.length_m > length + 1e-9:
            t.attempt(lambda t=t: _raise(t.error("length_m", "puts the transition's aft end past the tail")))
            continue
        out.append(transition)
    return tuple(out)


def _motor(doc: Section, base: Path, length: float | None, diameter: float | None) -> Motor | None:
    """[motor]: the thrust curve file and the motor's masses and size (None bounds: unknown body)."""
    mo = doc.section("motor")
    before = mo.problem_count()
    curve_file = mo.string("thrust_curve")
    curve = mo.attempt(lambda: load_thrust_curve(base / curve_file)) if curve_file else None
    burn_time = mo.optional_number("burn_time_s", positive=True, maximum=60.0)
    impulse = mo.optional_number("total_impulse_ns", positive=True, maximum=1e7)
    if curve is not None and (burn_time is not None or impulse is not None):
        curve = reshaped(curve, burn_time, impulse)  # the file's curve rescaled to the stated motor
    total_mass = mo.number("total_mass_kg", positive=True)
    prop_mass = mo.number("propellant_mass_kg", positive=True)
    motor_diameter = mo.number("diameter_m", positive=True, maximum=diameter)
    motor = Motor(
        curve=curve,
        total_mass_kg=total_mass,
        propellant_mass_kg=prop_mass,
        length_m=mo.number("length_m", positive=True),
        diameter_m=motor_diameter,
        aft_end_m=mo.number("aft_end_m", positive=True, maximum=length),
        grain_bore_m=mo.number("grain_bore_m", positive=True, default=GRAIN_BORE_FRACTION * motor_diameter),
        buildup_time_s=mo.number(
            "buildup_time_s", minimum=0.0, maximum=1.0, default=_buildup_from(curve) if curve is not None else 0.05
        ),
        cg_m=mo.optional_number("cg_m", positive=True, maximum=length),
    )
    mo.finish()
    if mo.problem_count() != before or curve is None:
        return None
    if prop_mass > total_mass:
        raise mo.error(
            "propellant_mass_kg",
            f"({prop_mass}) must not exceed total_mass_kg ({total_mass}); equal "
            "means the case is counted in the airframe",
        )
    if motor.cg_m is not None and not motor.aft_end_m - motor.length_m <= motor.cg_m <= motor.aft_end_m:
        raise mo.error(
            "cg_m",
            f"({motor.cg_m:g} m) must lie within the motor ({motor.aft_end_m - motor.length_m:g}-"
            f"{motor.aft_end_m:g} m from the nose)",
        )
    if motor.grain_bore_m >= motor.diameter_m:
        raise mo.error("grain_bore_m", "must be smaller than the motor diameter")
    return motor
