"""Landing dispersion of a campaign: the landing points, their 1-, 2- and 3-sigma ellipses over the
launch site, as a PNG and as KML (what range safety is briefed with; Google Earth opens it).

The ellipses are contours of the normal distribution fitted to the landing points: mean m and
covariance S of (north, east); the k-sigma ellipse is m + k sqrt(lambda_i) u_i rotated along S's
eigenvectors u_i (lambda_i its eigenvalues). For a 2-D normal they hold 39 %, 86 % and 99 % of
the landings. North/east offsets become latitude/longitude on the WGS84 ellipsoid around the
pad: dlat = dN / M(lat), dlon = dE / (N(lat) cos lat), M and N its meridional and prime-vertical
radii (a few kilometres from the pad this is exact to centimetres).
"""

from __future__ import annotations

import math
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np

from estimator.constants import WGS84_A_M, WGS84_E2

SIGMAS = (1, 2, 3)


def ellipse_points(north: np.ndarray, east: np.ndarray, k: float, n: int = 90) -> np.ndarray:
    """(n + 1, 2) points (north, east) of the k-sigma ellipse of the points, closed."""
    data = np.column_stack([north, east])
    mean = data.mean(axis=0)
    cov = np.cov(data.T) if len(data) > 2 else np.eye(2)
    values, vectors = np.linalg.eigh(cov)
    angle = np.linspace(0.0, 2.0 * math.pi, n + 1)
    circle = np.column_stack([np.cos(angle), np.sin(angle)]) * (k * np.sqrt(np.maximum(values, 0.0)))
    return mean + circle @ vectors.T


def to_lat_lon(north_m, east_m, latitude_deg: float, longitude_deg: float) -> tuple[np.ndarray, np.ndarray]:
    lat = math.radians(latitude_deg)
    s2 = math.sin(lat) ** 2
    meridional = WGS84_A_M * (1 - WGS84_E2) / (1 - WGS84_E2 * s2) ** 1.5
    prime_vertical = WGS84_A_M / math.sqrt(1 - WGS84_E2 * s2)
    return (
        latitude_deg + np.degrees(np.asarray(north_m) / meridional),
        longitude_deg + np.degrees(np.asarray(east_m) / (prime_vertical * math.cos(lat))),
    )


def landing_kml(
    north: np.ndarray,
    east: np.ndarray,
    latitude_deg: float,
    longitude_deg: float,
    name: str,
    range_radius_m: float | None = None,
) -> str:
    """KML 2.2: the pad, every landing, the 1/2/3-sigma ellipses and the range's radius."""

    def coordinates(points_ne: np.ndarray) -> str:
        lat, lon = to_lat_lon(points_ne[:, 0], points_ne[:, 1], latitude_deg, longitude_deg)
        return " ".join(f"{x:.7f},{y:.7f},0" for x, y in zip(lon, lat))

    colours = {1: "ff00ff00", 2: "ff00ffff", 3: "ff0000ff"}  # aabbggrr: green, yellow, red
    parts = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<kml xmlns="http://www.opengis.net/kml/2.2">',
        "<Document>",
        f"<name>{escape(name)}</name>",
    ]
    for k, colour in colours.items():
        parts.append(f'<Style id="sigma{k}"><LineStyle><color>{colour}</color><width>2</width></LineStyle></Style>')
    parts.append('<Style id="landing"><IconStyle><scale>0.5</scale></IconStyle></Style>')
    parts.append(
        f"<Placemark><name>pad</name><Point><coordinates>{longitude_deg:.7f},{latitude_deg:.7f},0"
        "</coordinates></Point></Placemark>"
    )
    if len(north) >= 3:
        for k in SIGMAS:
            parts.append(
                f"<Placemark><name>{k}-sigma landing ellipse</name><styleUrl>#sigma{k}</styleUrl>"
                f"<LineString><tessellate>1</tessellate><coordinates>"
                f"{coordinates(ellipse_points(north, east, k))}</coordinates></LineString></Placemark>"
            )
    if range_radius_m:
        angle = np.linspace(0.0, 2.0 * math.pi, 121)
        circle = np.column_stack([range_radius_m * np.cos(angle), range_radius_m * np.sin(angle)])
        parts.append(
            f"<Placemark><name>range, {range_radius_m:g} m</name><LineString><tessellate>1</tessellate>"
            f"<coordinates>{coordinates(circle)}</coordinates></LineString></Placemark>"
        )
    parts.append("<Folder><name>landings</name>")
    for i, (n, e) in enumerate(zip(north, east)):
        lat, lon = to_lat_lon(n, e, latitude_deg, longitude_deg)
        parts.append(
            f"<Placemark><name>{i}</name><styleUrl>#landing</styleUrl><Point><coordinates>"
            f"{float(lon):.7f},{float(lat):.7f},0</coordinates></Point></Placemark>"
        )
    parts += ["</Folder>", "</Document>", "</kml>"]
    return "\n".join(parts) + "\n"


def plot_landings(
    north: np.ndarray,
    east: np.ndarray,
    path: Path,
    title: str,
    range_radius_m: float | None = None,
    recovered: np.ndarray | None = None,
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 8))
    ok = np.ones(len(north), dtype=bool) if recovered is None else recovered
    ax.plot(east[ok], north[ok], ".", color="tab:blue", ms=4, label=f"landings ({ok.sum()})")
    if (~ok).any():
        ax.plot(east[~ok], north[~ok], "x", color="tab:red", ms=6, label=f"not recovered ({(~ok).sum()})")
    ax.plot(0, 0, "k^", ms=9, label="pad")
    if len(north) >= 3:
        for k, colour in zip(SIGMAS, ("tab:green", "goldenrod", "tab:red")):
            points = ellipse_points(north, east, k)
            ax.plot(points[:, 1], points[:, 0], color=colour, lw=1.2, label=f"{k}-sigma ellipse")
    if range_radius_m:
        angle = np.linspace(0.0, 2.0 * math.pi, 200)
        ax.plot(
            range_radius_m * np.sin(angle),
            range_radius_m * np.cos(angle),
            "k--",
            lw=0.8,
            label=f"range radius {range_radius_m:g} m",
        )
    ax.set_xlabel("east of pad [m]")
    ax.set_ylabel("north of pad [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
