"""Barrowman's subsonic normal-force slope and centre of pressure, and pitch damping.

Source: J. Barrowman, "The Practical Calculation of the Aerodynamic Characteristics of Slender
Finned Vehicles", NASA/GSFC (1967), as summarised in Barrowman & Barrowman, "The Theoretical
Prediction of the Center of Pressure", NARAM-8 (1966). Per component i (reference area pi d^2/4):

- nose:  CNa_n = 2 /rad,  X_n = k * L_n,  k = 0.666 (cone), 0.466 (ogive), 0.5 (von Karman,
  parabolic)
- fins:  CNa_f = (1 + r/(s + r)) * 4 N (s/d)^2 / (1 + sqrt(1 + (2 l_f / (a + b))^2))
  with root chord a, tip chord b, span s, mid-chord line length l_f, body radius r;
  X_f = X_b + m (a + 2b) / (3 (a + b)) + (a + b - a b / (a + b)) / 6, sweep length m
- conical transition (shoulder or boat tail) from diameter d1 at X_t to d2 over length L:
  CNa_t = 2 ((d2/d)^2 - (d1/d)^2)  (negative for a boat tail),
  X_t' = X_t + L/3 (1 + (1 - d1/d2) / (1 - (d1/d2)^2)) = X_t + L/3 (1 + 1 / (1 + d1/d2))
- fins on a body of diameter d_b other than the reference d: r = d_b / 2 in the interference
  factor (1 + r/(s + r)); (s/d)^2 keeps the reference diameter
- total: CNa = sum CNa_i,  X_cp = sum CNa_i X_i / CNa

Static margin in calibres = (X_cp - X_cg) / d.

Pitch damping (the moment from the crossflow that a pitch rate q induces at each component,
local angle q (x_i - x_cg) / V): M = -qbar S sum_i CNa_i (x_i - x_cg)^2 q / V. Written in
JSBSim's form M = qbar S d Cmq (d / 2V) q this gives

    Cmq = -2 sum_i CNa_i ((x_i - x_cg) / d)^2                                (3)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

NOSE_CP_FRACTION = {"cone": 2.0 / 3.0, "ogive": 0.466, "von_karman": 0.5, "parabolic": 0.5}


@dataclass(frozen=True)
class Component:
    """One Barrowman component: its normal-force slope (per rad) and CP from the nose (m)."""

    name: str
    cna_per_rad: float
    cp_m: float


def nose_component(shape: str, length_m: float) -> Component:
    return Component("nose", 2.0, NOSE_CP_FRACTION[shape] * length_m)


def fin_component(
    count: int,
    root_chord_m: float,
    tip_chord_m: float,
    span_m: float,
    sweep_m: float,
    root_leading_edge_m: float,
    body_diameter_m: float,
    reference_diameter_m: float | None = None,
) -> Component:
    a, b, s, m = root_chord_m, tip_chord_m, span_m, sweep_m
    d = body_diameter_m if reference_diameter_m is None else reference_diameter_m
    r = 0.5 * body_diameter_m
    mid_chord_m = math.hypot(s, m + 0.5 * b - 0.5 * a)
    cna = 4.0 * count * (s / d) ** 2 / (1.0 + math.sqrt(1.0 + (2.0 * mid_chord_m / (a + b)) ** 2))
    cna *= 1.0 + r / (s + r)
    cp = root_leading_edge_m + m * (a + 2 * b) / (3 * (a + b)) + (a + b - a * b / (a + b)) / 6.0
    return Component("fins", cna, cp)


def transition_component(
    fore_m: float, length_m: float, fore_diameter_m: float, aft_diameter_m: float, reference_diameter_m: float
) -> Component:
    """A conical shoulder (aft wider) or boat tail (aft narrower) starting `fore_m` from the nose."""
    d1, d2, d = fore_diameter_m, aft_diameter_m, reference_diameter_m
    cna = 2.0 * ((d2 / d) ** 2 - (d1 / d) ** 2)
    cp = fore_m + length_m / 3.0 * (1.0 + 1.0 / (1.0 + d1 / d2))
    return Component("boat tail" if d2 < d1 else "transition", cna, cp)


def combine(components: list[Component]) -> tuple[float, float]:
    """Total normal-force slope (per rad) and CP from the nose (m)."""
    cna = sum(c.cna_per_rad for c in components)
    return cna, sum(c.cna_per_rad * c.cp_m for c in components) / cna


def pitch_damping_cmq(components: list[Component], cg_m: float, diameter_m: float) -> float:
    """Equation (3): Cmq with reference length d and JSBSim's d/(2V) normalisation."""
    return -2.0 * sum(c.cna_per_rad * ((c.cp_m - cg_m) / diameter_m) ** 2 for c in components)
