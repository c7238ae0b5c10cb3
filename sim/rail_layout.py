"""The rail hold as compiled code sees it (sim.rail_kernels): its constants' record, the rows of its
handles, and the arrays one flight gives it. Plain numpy, so Python callers (sim.compiled_periods,
sim.truth) build them without loading numba."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sim.jsbsim_adapter import BODY_VELOCITY_PROPERTIES, RAIL_FORCE_PROPERTIES, RAIL_WRITES, READ_PROPERTIES

F64 = np.float64
# the rail's constants (JsbsimRocket.rail_constants, in its order)
RAIL_CONSTANTS = np.dtype(
    [("length", F64), ("dir_n", F64), ("dir_e", F64), ("dir_d", F64), ("north_per_rad", F64), ("east_per_rad", F64),
     ("cos_lat0", F64), ("lat0", F64), ("lon0", F64), ("h0", F64), ("dt", F64)]
)  # fmt: skip
# rows of rail_rows: the handles rows of what the rail hold and ignition set and read (RAIL_WRITES, the
# body forces, the body velocities)
(R_THROTTLE, R_MAGNITUDE, R_X, R_Y, R_Z, R_RATE_ROT, R_POSITION_ROT, R_FORCES) = range(8)
R_UVW = R_FORCES + 9
# the raw row's columns the rail hold reads
LAT, LON = READ_PROPERTIES.index("position/lat-geod-rad"), READ_PROPERTIES.index("position/long-gc-rad")
MASS = READ_PROPERTIES.index("inertia/mass-slugs")


class RailArrays(NamedTuple):
    """The rail hold's handle rows (R_*) and constants (a RAIL_CONSTANTS record array of one)."""

    rows: np.ndarray
    constants: np.ndarray


def rail_arrays(rocket) -> RailArrays:
    """A JsbsimRocket's rail for compiled code: its native stepper's handle rows of RAIL_WRITES, the
    rail forces and the body velocities, and its rail_constants()."""
    node_rows = rocket.native.node_rows
    rows = np.array(
        [node_rows[p] for p in (*RAIL_WRITES, *RAIL_FORCE_PROPERTIES, *BODY_VELOCITY_PROPERTIES)], dtype=np.int64
    )
    return RailArrays(rows, np.array([tuple(rocket.rail_constants())], dtype=RAIL_CONSTANTS))
