"""The fixed furniture of every task scene and where things count as placed.

Frame: the FR3 base at the origin, x forward, z up, table top at z = 0. Units: metres.
The shelf has three coloured slots (paper, Appendix E: liquid yellow, granular purple, solid
green); the recycle bin and the sink sit on the robot's right.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BIN", "PLACE_OFFSETS", "PLACES", "Region", "SHELF_SLOTS", "SINK", "SPAWN", "region_of"]


@dataclass(frozen=True)
class Region:
    """An axis-aligned place: centre (x, y), inner half sizes (hx, hy), floor and wall top (z)."""

    name: str
    center: tuple[float, float]
    half: tuple[float, float]
    floor_z: float
    wall_z: float
    rgba: tuple[float, float, float, float]

    def contains_xy(self, xy: np.ndarray, margin: float = 0.0) -> bool:
        dx = abs(float(xy[0]) - self.center[0])
        dy = abs(float(xy[1]) - self.center[1])
        return dx <= self.half[0] + margin and dy <= self.half[1] + margin


#: Shelf slots by content (liquid, granular, solid), floor raised 6 cm above the table.
SHELF_SLOTS: dict[str, Region] = {
    "liquid": Region("liquid", (0.28, 0.42), (0.07, 0.08), 0.06, 0.10, (0.95, 0.85, 0.2, 1.0)),
    "granular": Region("granular", (0.44, 0.42), (0.07, 0.08), 0.06, 0.10, (0.55, 0.3, 0.75, 1.0)),
    "solid": Region("solid", (0.60, 0.42), (0.07, 0.08), 0.06, 0.10, (0.3, 0.7, 0.35, 1.0)),
}
#: The recycle bin (walls 14 cm high).
BIN = Region("recycle", (0.30, -0.45), (0.09, 0.09), 0.0, 0.14, (0.25, 0.4, 0.8, 1.0))
#: The sink basin a filled container is poured over.
SINK = Region("sink", (0.58, -0.40), (0.10, 0.10), 0.0, 0.05, (0.6, 0.6, 0.62, 1.0))

#: Where the k-th object put into one place stands, offset from the place's centre (x, y) (m):
#: a slot holds two objects one behind the other (the far one first, so that the hand, which
#: is 20 cm wide across its fingers, never sweeps past a placed object), the bin takes more.
PLACE_OFFSETS: tuple[tuple[float, float], ...] = ((0.0, 0.035), (0.0, -0.035), (0.04, 0.0))

#: Every placement target by name (strategy suffixes).
PLACES: dict[str, Region] = {**SHELF_SLOTS, "recycle": BIN}

#: Where objects are spawned: x range, y range (m).
SPAWN = ((0.45, 0.60), (-0.20, 0.20))


def region_of(xy: np.ndarray, margin: float = 0.0) -> str:
    """Name of the placement region that contains ``xy`` ((2,) m), or ``"table"``."""
    for name, region in PLACES.items():
        if region.contains_xy(xy, margin):
            return name
    if SINK.contains_xy(xy, margin):
        return "sink"
    return "table"
