"""The occupancy grid every map loader produces (world metres, rows from the bottom)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: The values of ``OccupancyGrid.occ``.
FREE = 0
OCCUPIED = 1
UNKNOWN = 2
#: the planner's terrain classes (index = terrain code): ``natural`` is the paper's natural-like
#: ground (Table III; a world YAML's ``irregular`` regions), ``cluttered`` a sheet over bumps
TERRAIN_CLASSES = ("flat", "natural", "cluttered")
FLAT = 0
NATURAL = 1
CLUTTERED = 2


@dataclass(frozen=True)
class Slope:
    """A tilted floor region of a world YAML (axis-aligned box, rising along +heading)."""

    x_min_m: float
    y_min_m: float
    x_max_m: float
    y_max_m: float
    angle_rad: float
    heading_rad: float = 0.0


@dataclass(frozen=True)
class Relief:
    """A region of a world YAML whose floor is not flat (axis-aligned box, world metres).

    ``kind`` ``irregular``: seeded random relief, heights 0..``amplitude_m`` with features of
    ``grain_m``; ``cluttered``: bumps of ``amplitude_m`` every ``grain_m`` under a sheet.
    ``friction``: the combined coefficient a contact on it sees; ``preset``: its name.
    """

    kind: str
    x_min_m: float
    y_min_m: float
    x_max_m: float
    y_max_m: float
    amplitude_m: float
    grain_m: float
    seed: int = 0
    friction: float = 0.6
    preset: str = ""


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """Pixel (i, j) = column i from the left, row j from the bottom.

    ``occ[j, i]`` is FREE, OCCUPIED or UNKNOWN; ``terrain[j, i]`` indexes
    :data:`TERRAIN_CLASSES`. Pixel (i, j) covers the closed square
    [ox + i res, ox + (i+1) res] x [oy + j res, oy + (j+1) res].
    """

    occ: np.ndarray
    terrain: np.ndarray
    resolution_m: float
    origin_x_m: float = 0.0
    origin_y_m: float = 0.0
    source: str = "<memory>"
    start_xy_m: tuple[float, float] | None = None
    start_limbs: tuple[int, int, int, int] | None = None
    slopes: tuple[Slope, ...] = field(default_factory=tuple)
    goal_xy_m: tuple[float, float] | None = None
    relief: tuple[Relief, ...] = field(default_factory=tuple)

    @property
    def has_ground(self) -> bool:
        """Whether the floor is not flat everywhere (slopes or relief)."""
        return any(s.angle_rad > 0 for s in self.slopes) or bool(self.relief)

    @property
    def height(self) -> int:
        return int(self.occ.shape[0])

    @property
    def width(self) -> int:
        return int(self.occ.shape[1])

    @property
    def bounds_m(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max)."""
        return (
            self.origin_x_m,
            self.origin_y_m,
            self.origin_x_m + self.width * self.resolution_m,
            self.origin_y_m + self.height * self.resolution_m,
        )

    def contains(self, x: float, y: float) -> bool:
        x0, y0, x1, y1 = self.bounds_m
        return x0 <= x <= x1 and y0 <= y <= y1

    def pixel_at(self, x: float, y: float) -> tuple[int, int] | None:
        """(i, j) of the pixel holding (x, y), or None off the map."""
        if not self.contains(x, y):
            return None
        i = min(int((x - self.origin_x_m) / self.resolution_m), self.width - 1)
        j = min(int((y - self.origin_y_m) / self.resolution_m), self.height - 1)
        return i, j

    @classmethod
    def from_rows(
        cls,
        rows_from_bottom: list[list[int]],
        *,
        resolution_m: float,
        origin_x_m: float = 0.0,
        origin_y_m: float = 0.0,
        source: str = "<memory>",
    ) -> OccupancyGrid:
        occ = np.asarray(rows_from_bottom, dtype=np.uint8)
        return cls(
            occ=occ,
            terrain=np.zeros_like(occ),
            resolution_m=float(resolution_m),
            origin_x_m=float(origin_x_m),
            origin_y_m=float(origin_y_m),
            source=source,
        )
