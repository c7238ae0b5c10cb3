"""OpenRocket designs (.ork) to tellsim rocket files.

An `.ork` is a ZIP (or a gzip or a plain file) holding an XML component tree (OpenRocket's
`savers/*Saver.java` write it): `<openrocket><rocket><subcomponents><stage><subcomponents>`
with `nosecone`, `bodytube`, `transition`, and inside them `trapezoidfinset`, `freeformfinset`,
`innertube` (a motor mount), `masscomponent`, rings, bulkheads, couplers, parachutes,
streamers, shock cords, launch lugs and rail buttons. Lengths are metres, densities kg/m^3
(bulk), kg/m^2 (surface), kg/m (line).

Placement (OpenRocket's AxialMethod): a stage's children follow one another (`after`); an inner
component's `axialoffset` (or the older `position`) is `top`, `middle` or `bottom` relative to
its parent, or `absolute` from the nose tip.

Mass (each component, unless overridden): a shell of revolution is integrated numerically,
V = integral pi (r_o(x)^2 - r_i(x)^2) dx with r_i = max(r_o - t, 0) (radial thickness; `filled`:
r_i = 0), its CG the volume-weighted x; tubes, rings and bulkheads are exact annuli; a fin set is
N x planform area x thickness (planform centroid by the shoelace formula); a parachute is its
canopy (pi d^2/4 x surface density) plus its lines; a mass component is its mass at its middle.
`overridemass` replaces a component's mass (with `overridesubcomponentsmass`, its subtree's);
`overridecg` puts that CG at the given distance from the component's top. Inertia: each part as a
thin shell (Ixx = m r^2, Iyy = m (r^2/2 + L^2/12)) moved to the rocket's CG (parallel axes).

What cannot be mapped is refused, naming the component: pods and boosters, more than one
stage, elliptical and tube fins, canted fins, clustered mounts, nose shapes other than tangent
ogive, cone, von Karman (Haack C = 0) and parabolic (K = 1). A free-form fin set becomes the
trapezoid with the same root chord, span, area and tip leading edge.
"""

from __future__ import annotations

import gzip
import io
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree

import numpy as np

from sim.errors import TellsimError

STRUCTURAL = {"bodytube", "innertube", "tubecoupler", "centeringring", "bulkhead", "engineblock", "launchlug"}
RECOVERY = {"parachute", "streamer", "shockcord"}
KNOWN = {
    "nosecone",
    "transition",
    "trapezoidfinset",
    "freeformfinset",
    "masscomponent",
    "railbutton",
    *STRUCTURAL,
    *RECOVERY,
}
REFUSED = {
    "podset": "pods cannot be mapped: tellsim flies one body",
    "parallelstage": "boosters cannot be mapped: tellsim flies one stage",
    "ellipticalfinset": "elliptical fins cannot be mapped: give an equivalent trapezoid",
    "tubefinset": "tube fins cannot be mapped",
}
SHELL_POINTS = 400
OPENROCKET_PARACHUTE_CD = 0.8  # OpenRocket's parachute Cd when the design says `auto`


@dataclass
class Part:
    """One component's mass, CG (from the nose tip) and radius and length for its inertia."""

    name: str
    mass_kg: float
    cg_m: float
    radius_m: float
    length_m: float


@dataclass
class Design:
    name: str
    nose_shape: str = ""
    nose_length_m: float = 0.0
    length_m: float = 0.0
    reference_diameter_m: float = 0.0
    transitions: list = field(default_factory=list)  # (position, length, fore d, aft d)
    fins: list = field(default_factory=list)  # dicts, aft-most last
    parts: list = field(default_factory=list)
    motor: dict | None = None
    rail_button_aft_m: float | None = None
    parachutes: list = field(default_factory=list)  # (name, CdS m^2, deploy event, deploy altitude m)
    launch: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)


def read_ork_xml(path: Path) -> ElementTree.Element:
    path = Path(path)
    if not path.is_file():
        raise TellsimError(f"OpenRocket design not found: {path}")
    raw = path.read_bytes()
    try:
        if raw[:2] == b"PK":
            with zipfile.ZipFile(io.BytesIO(raw)) as archive:
                names = [n for n in archive.namelist() if n.endswith((".ork", ".xml")) or n == "rocket.ork"]
                if not names:
                    raise TellsimError(f"{path}: a ZIP without an OpenRocket document inside")
                raw = archive.read(names[0])
        elif raw[:2] == b"\x1f\x8b":
            raw = gzip.decompress(raw)
        root = ElementTree.fromstring(raw)
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise TellsimError(f"{path}: not a readable .ork ({exc})") from None
    except ElementTree.ParseError as exc:
        raise TellsimError(f"{path}: not valid OpenRocket XML ({exc})") from None
    if root.tag != "openrocket" or root.find("rocket") is None:
        raise TellsimError(f"{path}: not an OpenRocket document (no <openrocket><rocket>)")
    return root


def _text(el, tag: str, default=None):
    child = el.find(tag)
    if child is None or child.text is None:
        if default is None:
            raise TellsimError(f"<{el.tag}> {_label(el)}: <{tag}> is missing")
        return default
    return child.text.strip()


def _num(el, tag: str, default: float | None = None) -> float:
    """A number, with OpenRocket's `auto 0.075` form read as its value."""
    text = _text(el, tag, None if default is None else str(default))
    try:
        return float(text.split()[-1])
    except ValueError:
        raise TellsimError(f"<{el.tag}> {_label(el)}: <{tag}> is not a number: {text!r}") from None


def _label(el) -> str:
    name = el.find("name")
    return repr(name.text.strip()) if name is not None and name.text else ""


def _density(el, tag: str = "material") -> float:
    mat = el.find(tag)
    if mat is None or "density" not in mat.attrib:
        raise TellsimError(f"<{el.tag}> {_label(el)}: no <{tag} density=...>")
    return float(mat.attrib["density"])


def _placement(el) -> tuple[str, float]:
    """(method, offset) from <axialoffset method=...> or the older <position type=...>."""
    for tag, key in (("axialoffset", "method"), ("position", "type")):
        child = el.find(tag)
        if child is not None:
            return child.attrib.get(key, "top").lower(), float(child.text or 0.0)
    return "after", 0.0


def _top_of(el, parent_top: float, parent_length: float, own_length: float, after_m: float) -> float:
    method, offset = _placement(el)
    if method == "absolute":
        return offset
    if method == "after":
        return after_m + offset
    if method == "middle":
        return parent_top + offset + 0.5 * (parent_length - own_length)
    if method == "bottom":
        return parent_top + offset + parent_length - own_length
    return parent_top + offset  # top


def _profile(shape: str, parameter: float, length: float, r_fore: float, r_aft: float, x: np.ndarray):
    """Outer radius along a nose (r_fore = 0) or transition; x from its fore end."""
    s = np.clip(x / length, 0.0, 1.0)
    if shape == "conical":
        return r_fore + (r_aft - r_fore) * s
    if r_fore != 0.0:  # transitions: the mass of a conical one (a shape note is printed)
        return r_fore + (r_aft - r_fore) * s
    if shape == "ogive":
        rho = (r_aft**2 + length**2) / (2 * r_aft)
        return np.sqrt(np.maximum(rho**2 - (length - x) ** 2, 0.0)) + r_aft - rho
    if shape == "haack":
        theta = np.arccos(1 - 2 * s)
        return (
            r_aft
            / math.sqrt(math.pi)
            * np.sqrt(np.maximum(theta - np.sin(2 * theta) / 2 + parameter * np.sin(theta) ** 3, 0.0))
        )
    if shape == "parabolic":
        return r_aft * (2 * s - parameter * s**2) / (2 - parameter)
    raise TellsimError(f"nose shape {shape!r} is not one tellsim can take")


def shell_of_revolution(
    shape: str, parameter: float, length: float, r_fore: float, r_aft: float, thickness: float | None
) -> tuple[float, float]:
    """(volume m^3, CG from the fore end m) of a shell of radial thickness t (None: filled)."""
    x = np.linspace(0.0, length, SHELL_POINTS + 1)
    r_o = _profile(shape, parameter, length, r_fore, r_aft, x)
    r_i = np.zeros_like(r_o) if thickness is None else np.maximum(r_o - thickness, 0.0)
    area = math.pi * (r_o**2 - r_i**2)
    volume = float(np.trapezoid(area, x))
    return volume, float(np.trapezoid(area * x, x) / volume) if volume > 0 else 0.5 * length


def _thickness(el) -> float | None:
    text = _text(el, "thickness", "0")
    return None if text == "filled" else float(text)


def polygon_area_centroid(points: list[tuple[float, float]]) -> tuple[float, float, float]:
    """(area, x_c, y_c) of a simple polygon (shoelace)."""
    pts = points + [points[0]]
    a = sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(pts, pts[1:])) / 2
    if a == 0:
        raise TellsimError("a fin outline with no area")
    cx = sum((x0 + x1) * (x0 * y1 - x1 * y0) for (x0, y0), (x1, y1) in zip(pts, pts[1:])) / (6 * a)
    cy = sum((y0 + y1) * (x0 * y1 - x1 * y0) for (x0, y0), (x1, y1) in zip(pts, pts[1:])) / (6 * a)
    return abs(a), cx, cy


def _fin_outline(el) -> list[tuple[float, float]]:
    if el.tag == "trapezoidfinset":
        a, b = _num(el, "rootchord"), _num(el, "tipchord")
        s, m = _num(el, "height"), _num(el, "sweeplength")
        return [(0.0, 0.0), (m, s), (m + b, s), (a, 0.0)]
    points = el.find("finpoints")
    if points is None:
        raise TellsimError(f"<freeformfinset> {_label(el)}: no <finpoints>")
    return [(float(p.attrib["x"]), float(p.attrib["y"])) for p in points.findall("point")]


def _equivalent_trapezoid(outline) -> dict:
    xs = [x for x, _ in outline]
    root = max(xs) - min(xs)
    span = max(y for _, y in outline)
    area, _, _ = polygon_area_centroid(outline)
    tip_le = min(x for x, y in outline if abs(y - span) < 1e-9) - min(xs)
    tip = max(0.0, 2 * area / span - root)
    return {"root_chord_m": root, "tip_chord_m": tip, "span_m": span, "sweep_m": tip_le}


class _Walker:
    def __init__(self, design: Design):
        self.d = design

    def subtree(self, el, parent_top: float, parent_length: float, parent_radius: float):
        """Place and weigh every child of `el`, in order (a stage's children follow one another)."""
        sub = el.find("subcomponents")
        after = parent_top
        for child in [] if sub is None else list(sub):
            after = self.component(child, parent_top, parent_length, parent_radius, after)

    def component(self, el, parent_top, parent_length, parent_radius, after) -> float:
        tag = el.tag
        if tag in REFUSED:
            raise TellsimError(f"<{tag}> {_label(el)}: {REFUSED[tag]}")
        if tag == "stage":
            raise TellsimError(f"<stage> {_label(el)}: a second stage cannot be mapped: tellsim flies one stage")
        if tag not in KNOWN:
            raise TellsimError(f"<{tag}> {_label(el)}: an OpenRocket component tellsim does not know")
        length = _num(el, "length", 0.0) if tag not in ("trapezoidfinset", "freeformfinset", "railbutton") else 0.0
        if tag in ("masscomponent", "parachute", "streamer", "shockcord"):
            length = _num(el, "packedlength", 0.0)
        top = _top_of(el, parent_top, parent_length, length, after)
        first = len(self.d.parts)
        radius = parent_radius
        if tag in ("nosecone", "transition"):
            radius = self.body_of_revolution(el, top, length)
        elif tag in STRUCTURAL:
            radius = self.structural(el, top, length, parent_radius)
        elif tag in ("trapezoidfinset", "freeformfinset"):
            self.fins(el, parent_top, parent_length, parent_radius)
        elif tag == "masscomponent":
            self.d.parts.append(
                Part(f"mass {_label(el)}", _num(el, "mass"), top + 0.5 * length, _num(el, "packedradius", 0.0), length)
            )
        elif tag in RECOVERY:
            self.recovery(el, top, length)
        elif tag == "railbutton":
            count = int(_num(el, "instancecount", 1))
            aft = top + (count - 1) * _num(el, "instanceseparation", 0.0)
            self.d.rail_button_aft_m = max(self.d.rail_button_aft_m or 0.0, aft)
        self.subtree(el, top, length, radius)
        self.overrides(el, first, top)
        return top + length if tag in ("nosecone", "bodytube", "transition") else after

    def body_of_revolution(self, el, top, length) -> float:
        shape = _text(el, "shape", "conical").lower()
        parameter = _num(el, "shapeparameter", 1.0 if shape in ("ogive", "parabolic") else 0.0)
        density = _density(el)
        if el.tag == "nosecone":
            if self.d.nose_shape:
                raise TellsimError(f"<nosecone> {_label(el)}: a second nose cone")
            if _text(el, "isflipped", "false") == "true":
                raise TellsimError(f"<nosecone> {_label(el)}: a flipped nose cone (a tail cone) cannot be mapped")
            tellsim_shape = {
                ("ogive", 1.0): "ogive",
                ("conical", None): "cone",
                ("haack", 0.0): "von_karman",
                ("parabolic", 1.0): "parabolic",
            }
            key = (shape, None if shape == "conical" else parameter)
            if key not in tellsim_shape:
                raise TellsimError(
                    f"<nosecone> {_label(el)}: shape {shape} (parameter {parameter:g}) cannot be "
                    "mapped: tellsim takes a tangent ogive, a cone, a von Karman (haack 0) or a "
                    "parabolic (1) nose"
                )
            r_fore, r_aft = 0.0, _num(el, "aftradius")
            self.d.nose_shape, self.d.nose_length_m = tellsim_shape[key], length
        else:
            r_fore, r_aft = _num(el, "foreradius"), _num(el, "aftradius")
            if shape != "conical":
                self.d.notes.append(f"transition {_label(el)}: {shape} taken as conical (Barrowman's transition)")
            self.d.transitions.append((top, length, 2 * r_fore, 2 * r_aft))
        volume, cg = shell_of_revolution(shape, parameter, length, r_fore, r_aft, _thickness(el))
        self.d.parts.append(Part(f"{el.tag} {_label(el)}", volume * density, top + cg, max(r_fore, r_aft), length))
        self.shoulders(el, top, length, density)
        self.d.reference_diameter_m = max(self.d.reference_diameter_m, 2 * r_fore, 2 * r_aft)
        self.d.length_m = max(self.d.length_m, top + length)
        return r_aft

    def shoulders(self, el, top, length, density):
        for side, at in (("fore", top), ("aft", top + length)):
            ln = _num(el, f"{side}shoulderlength", 0.0)
            if ln <= 0:
                continue
            r, t = _num(el, f"{side}shoulderradius"), _num(el, f"{side}shoulderthickness", 0.0)
            mass = density * math.pi * (r**2 - max(r - t, 0.0) ** 2) * ln
            centre = at - 0.5 * ln if side == "fore" else at + 0.5 * ln
            self.d.parts.append(Part(f"{side} shoulder {_label(el)}", mass, centre, r, ln))

    def structural(self, el, top, length, parent_radius) -> float:
        tag = el.tag
        outer = (
            _num(el, "radius", 0.005)
            if tag == "launchlug"
            else _num(el, "radius" if tag == "bodytube" else "outerradius", parent_radius)
        )
        if tag in ("bulkhead",):
            inner = 0.0
        elif tag in ("centeringring", "engineblock"):
            inner = _num(el, "innerradius", 0.0)
        else:
            inner = max(outer - (_thickness(el) or outer), 0.0)
        if tag == "innertube" and _text(el, "clusterconfiguration", "single") != "single":
            raise TellsimError(f"<innertube> {_label(el)}: a clustered motor mount cannot be mapped")
        self.d.parts.append(
            Part(
                f"{tag} {_label(el)}",
                _density(el) * math.pi * (outer**2 - inner**2) * length,
                top + 0.5 * length,
                outer,
                length,
            )
        )
        if tag == "bodytube":
            self.d.reference_diameter_m = max(self.d.reference_diameter_m, 2 * outer)
            self.d.length_m = max(self.d.length_m, top + length)
        mount = el.find("motormount")
        if mount is not None:
            self.motor(el, mount, top, length, outer)
        return outer

    def fins(self, el, parent_top, parent_length, body_radius):
        if abs(_num(el, "cant", 0.0)) > 1e-9:
            raise TellsimError(f"<{el.tag}> {_label(el)}: canted fins cannot be mapped (tellsim's fins are untwisted)")
        outline = _fin_outline(el)
        trap = (
            _equivalent_trapezoid(outline)
            if el.tag == "freeformfinset"
            else {
                "root_chord_m": _num(el, "rootchord"),
                "tip_chord_m": _num(el, "tipchord"),
                "span_m": _num(el, "height"),
                "sweep_m": _num(el, "sweeplength"),
            }
        )
        root = trap["root_chord_m"]
        le = _top_of(el, parent_top, parent_length, root, parent_top)
        count = int(_num(el, "instancecount", _num(el, "fincount", 3)))
        area, cx, cy = polygon_area_centroid(outline)
        thickness = _num(el, "thickness")
        mass = count * area * thickness * _density(el)
        self.d.parts.append(
            Part(f"{el.tag} {_label(el)}", mass, le + cx - min(x for x, _ in outline), body_radius + cy, root)
        )
        self.d.fins.append(
            {
                **trap,
                "count": count,
                "root_leading_edge_m": le,
                "thickness_m": thickness,
                "body_diameter_m": 2 * body_radius,
                "name": _label(el),
            }
        )

    def recovery(self, el, top, length):
        if el.tag == "parachute":
            d = _num(el, "diameter")
            cd_text = _text(el, "cd", "auto")
            cd = OPENROCKET_PARACHUTE_CD if cd_text.startswith("auto") else float(cd_text.split()[-1])
            self.d.parachutes.append(
                (
                    _label(el).strip("'") or "parachute",
                    cd * math.pi * d * d / 4,
                    _text(el, "deployevent", "apogee").lower(),
                    _num(el, "deployaltitude", 0.0),
                )
            )
            mass = math.pi * d * d / 4 * _density(el) + int(_num(el, "linecount", 0)) * _num(el, "linelength", 0.0) * (
                _density(el, "linematerial") if el.find("linematerial") is not None else 0.0
            )
        elif el.tag == "streamer":
            mass = _num(el, "striplength") * _num(el, "stripwidth") * _density(el)
        else:
            mass = _num(el, "cordlength") * _density(el)
        self.d.parts.append(
            Part(f"{el.tag} {_label(el)}", mass, top + 0.5 * length, _num(el, "packedradius", 0.0), length)
        )

    def motor(self, el, mount, top, length, radius):
        motors = mount.findall("motor")
        if not motors:
            return
        if self.d.motor is not None:
            raise TellsimError(f"<{el.tag}> {_label(el)}: a second motor mount with a motor (tellsim flies one motor)")
        chosen = next((m for m in motors if m.attrib.get("configid") == self.d.launch.get("configid")), motors[0])
        motor_length = _num(chosen, "length")
        aft = top + length + _num(mount, "overhang", 0.0)
        self.d.motor = {
            "designation": _text(chosen, "designation"),
            "manufacturer": _text(chosen, "manufacturer", ""),
            "diameter_m": _num(chosen, "diameter"),
            "length_m": motor_length,
            "aft_end_m": aft,
        }

    def overrides(self, el, first: int, top: float):
        if el.find("overridemass") is None and el.find("overridecg") is None:
            return
        whole = _text(el, "overridesubcomponentsmass", "false") == "true"
        parts = self.d.parts[first:] if whole else self.d.parts[first : first + 1]
        if not parts:
            return
        mass = sum(p.mass_kg for p in parts)
        cg = sum(p.mass_kg * p.cg_m for p in parts) / mass if mass > 0 else parts[0].cg_m
        if el.find("overridemass") is not None:
            mass = _num(el, "overridemass")
        if el.find("overridecg") is not None:
            cg = top + _num(el, "overridecg")
        merged = Part(
            f"{el.tag} {_label(el)} (overridden)",
            mass,
            cg,
            max(p.radius_m for p in parts),
            max(p.length_m for p in parts),
        )
        if whole:
            del self.d.parts[first:]
        else:
            del self.d.parts[first]
        self.d.parts.insert(first, merged)


def read_design(path: Path) -> Design:
    root = read_ork_xml(path)
    rocket = root.find("rocket")
    design = Design(name=_text(rocket, "name", Path(path).stem))
    default = rocket.find("motorconfiguration[@default='true']")
    if default is not None:
        design.launch["configid"] = default.attrib.get("configid")
    stages = rocket.find("subcomponents")
    stage_list = [] if stages is None else list(stages)
    if len(stage_list) != 1 or stage_list[0].tag != "stage":
        raise TellsimError(f"{path}: {len(stage_list)} top-level components; tellsim maps one <stage>")
    _Walker(design).subtree(stage_list[0], 0.0, 0.0, 0.0)
    if not design.nose_shape:
        raise TellsimError(f"{path}: no nose cone")
    if not design.fins:
        raise TellsimError(f"{path}: no fin set (trapezoidal or free-form)")
    if len(design.fins) > 1:
        design.notes.append(f"{len(design.fins)} fin sets: the aft-most ({design.fins[-1]['name']}) is mapped")
        design.fins.sort(key=lambda f: f["root_leading_edge_m"])
    if design.motor is None:
        raise TellsimError(f"{path}: no motor in any motor mount (load one in OpenRocket first)")
    sim = root.find("simulations/simulation/conditions")
    if sim is not None:
        for key, tag in (
            ("rail_length_m", "launchrodlength"),
            ("rod_angle_deg", "launchrodangle"),
            ("rail_azimuth_deg", "launchroddirection"),
            ("elevation_m", "launchaltitude"),
            ("latitude_deg", "launchlatitude"),
            ("longitude_deg", "launchlongitude"),
        ):
            if sim.find(tag) is not None:
                design.launch[key] = _num(sim, tag)
    return design


def mass_properties(parts: list[Part]) -> tuple[float, float, float, float]:
    """(mass, CG, Ixx, Iyy about the CG) of the parts (module docstring)."""
    mass = sum(p.mass_kg for p in parts)
    if mass <= 0:
        raise TellsimError("the design weighs nothing: give its materials or mass overrides")
    cg = sum(p.mass_kg * p.cg_m for p in parts) / mass
    ixx = sum(p.mass_kg * p.radius_m**2 for p in parts)
    iyy = sum(p.mass_kg * (p.radius_m**2 / 2 + p.length_m**2 / 12 + (p.cg_m - cg) ** 2) for p in parts)
    return mass, cg, ixx, iyy


def _motor_file_masses(path: Path) -> tuple[float, float] | None:
    """(propellant, total) kg from a RASP .eng header, None for a CSV."""
    if path.suffix.lower() != ".eng":
        return None
    for line in path.read_text(errors="replace").splitlines():
        words = line.split()
        if words and not line.lstrip().startswith(";"):
            try:
                return float(words[4]), float(words[5])
            except (IndexError, ValueError):
                raise TellsimError(f"{path}: the RASP header line has no propellant and total masses") from None
    raise TellsimError(f"{path}: no RASP header line")


def design_to_toml(design: Design, source: Path, motor_file: Path, cd: str, motor_masses=None) -> str:
    """The rocket file, every value not from the design marked ASSUMED."""
    mass, cg, ixx, iyy = mass_properties(design.parts)
    recovery = _recovery_lines(design)  # first: it may add a note to the header
    fins = design.fins[-1]
    motor = design.motor
    masses = _motor_file_masses(motor_file) if motor_masses is None else motor_masses
    if masses is None:
        raise TellsimError(
            f"{motor_file}: a CSV thrust curve has no masses: use a RASP .eng file "
            "(thrustcurve.org) or give --motor-masses PROPELLANT,TOTAL"
        )
    propellant, total = masses
    launch = design.launch
    lines = [
        f"# {design.name}: imported from {source.name} by tellsim import-ork. Values from the design unless",
        "# marked ASSUMED. Masses, CG and inertia are summed from the design's components (sim/ork_import.py).",
        *[f"# note: {n}" for n in design.notes],
        "",
        "[rocket]",
        f'name = "{_identifier(design.name)}"',
        f'description = "{design.name} (from {source.name})"',
        "",
        "[geometry]",
        f"length_m = {design.length_m:.6g}",
        f"diameter_m = {design.reference_diameter_m:.6g}",
    ]
    if design.rail_button_aft_m is not None:
        lines.append(f"rail_button_aft_m = {design.rail_button_aft_m:.6g}")
    lines += [
        "",
        "[geometry.nose]",
        f'shape = "{design.nose_shape}"',
        f"length_m = {design.nose_length_m:.6g}",
        "",
        "[geometry.fins]",
        f"count = {fins['count']}",
        f"root_chord_m = {fins['root_chord_m']:.6g}",
        f"tip_chord_m = {fins['tip_chord_m']:.6g}",
        f"span_m = {fins['span_m']:.6g}",
        f"sweep_m = {fins['sweep_m']:.6g}",
        f"root_leading_edge_m = {fins['root_leading_edge_m']:.6g}",
        f"thickness_m = {fins['thickness_m']:.6g}",
    ]
    if abs(fins["body_diameter_m"] - design.reference_diameter_m) > 1e-9:
        lines.append(f"body_diameter_m = {fins['body_diameter_m']:.6g}")
    for position, length, fore, aft in design.transitions:
        lines += [
            "",
            "[[geometry.transitions]]",
            f"position_m = {position:.6g}",
            f"length_m = {length:.6g}",
            f"fore_diameter_m = {fore:.6g}",
            f"aft_diameter_m = {aft:.6g}",
        ]
    lines += recovery
    lines += [
        "",
        "[mass.airframe]",
        "# everything but the motor",
        f"mass_kg = {mass:.6g}",
        f"cg_m = {cg:.6g}",
        f"ixx_kgm2 = {ixx:.6g}",
        f"iyy_kgm2 = {iyy:.6g}",
        "",
        "[motor]",
        f"# {motor['manufacturer']} {motor['designation']}",
        f'thrust_curve = "{motor_file}"',
        f"total_mass_kg = {total:.6g}",
        f"propellant_mass_kg = {propellant:.6g}",
        f"length_m = {motor['length_m']:.6g}",
        f"diameter_m = {motor['diameter_m']:.6g}",
        f"aft_end_m = {motor['aft_end_m']:.6g}",
        "",
        "[aerodynamics]",
        "# the .ork holds no drag curve (OpenRocket computes it): given to import-ork",
        f"cd_power_off = {cd}",
        "",
        "[launch]",
    ]
    site = {
        "latitude_deg": 32.94,
        "longitude_deg": -106.91,
        "elevation_m": 1401.0,
        "rail_length_m": 5.18,
        "rail_azimuth_deg": 0.0,
    }
    for key, default in site.items():
        value = launch.get(key)
        lines.append(
            f"{key} = {default if value is None else value:.6g}"
            + ("   # ASSUMED: Spaceport America" if value is None else "")
        )
    angle = launch.get("rod_angle_deg")
    lines.append(
        f"rail_elevation_deg = {84.0 if angle is None else 90.0 - angle:.6g}"
        + ("   # ASSUMED: 84 deg" if angle is None else "")
    )
    return "\n".join(lines) + "\n"


def _recovery_lines(design: Design) -> list[str]:
    """[recovery] from a dual-deployment design: the chute fired at apogee is the drogue, the one
    fired at an altitude the main. Other designs get none (and a note): tellsim flies dual deployment."""
    drogues = [p for p in design.parachutes if p[2] == "apogee"]
    mains = [p for p in design.parachutes if p[2] == "altitude"]
    if len(drogues) != 1 or len(mains) != 1:
        if design.parachutes:
            design.notes.append(
                f"{len(design.parachutes)} parachute(s), not one at apogee and one at an altitude: "
                "no [recovery] (flights end at apogee); add it by hand"
            )
        return []
    (dn, dcds, _, _), (mn, mcds, _, main_alt) = drogues[0], mains[0]
    return [
        "",
        "[recovery]",
        f"# drogue {dn!r} at apogee, main {mn!r} at {main_alt:g} m (from the design)",
        f"main_deploy_agl_m = {main_alt:.6g}",
        f"main_min_agl_m = {0.5 * main_alt:.6g}   # ASSUMED: half the main's altitude",
        "drogue_backup_s = 60.0   # ASSUMED: set it to a few seconds after your apogee time",
        "main_backup_s = 200.0    # ASSUMED: set it to a little more than the drogue's descent to the main",
        "range_radius_m = 5000.0  # ASSUMED",
        "[recovery.drogue]",
        f"cd_s_m2 = {dcds:.6g}",
        "inflation_s = 0.5             # ASSUMED",
        "max_opening_speed_mps = 80.0  # ASSUMED",
        "[recovery.main]",
        f"cd_s_m2 = {mcds:.6g}",
        "inflation_s = 1.5             # ASSUMED",
        "max_opening_speed_mps = 40.0  # ASSUMED",
    ]


def _identifier(name: str) -> str:
    out = "".join(c if c.isalnum() else "_" for c in name.strip().lower()).strip("_") or "rocket"
    return out if not out[0].isdigit() else f"r_{out}"
