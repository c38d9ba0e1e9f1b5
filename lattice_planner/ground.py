"""Per-cell ground of a map whose floor is not flat: height, tilt and roughness of each cell.

From the map's height samples (:func:`lattice_planner.maps.ground.height_map`, the ones the
simulator builds), for every cell of a free-space box:

- ``height_m``: the mean height of the cell's three vertices (where the ground tips stand);
- ``tilt_rad``: the slope of the plane through those three points;
- ``roughness_m``: the RMS distance of the ground from that plane over the triangle (15 points
  on a barycentric grid: vertices, edge thirds and the centre).

A move's grade and steepness (``lattice_planner.costs.SlopeModel``) are read from these.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lattice_planner.lattice import Lattice
from lattice_planner.maps.ground import HeightMap

#: barycentric weights of the roughness sample points (i + j + k = 4 over 4)
_BARY = np.array(
    [(i / 4, j / 4, (4 - i - j) / 4) for i in range(5) for j in range(5 - i)], dtype=float
)


@dataclass(frozen=True, eq=False)
class CellGround:
    """``height_m``, ``tilt_rad``, ``roughness_m``: float [M, N, 2] over a free-space box."""

    height_m: np.ndarray
    tilt_rad: np.ndarray
    roughness_m: np.ndarray

    def at(self, i: np.ndarray, j: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, ...]:
        """(height, tilt, roughness) of box cells (clamped into the box: off it, the edge's)."""
        M, N, _ = self.height_m.shape
        i = np.clip(i, 0, M - 1)
        j = np.clip(j, 0, N - 1)
        return self.height_m[i, j, p], self.tilt_rad[i, j, p], self.roughness_m[i, j, p]


def cell_ground(heights: HeightMap, lattice: Lattice, *, m0: int, n0: int, shape) -> CellGround:
    """The ground of every cell (m0 + i, n0 + j, p) of a box of ``shape`` (M, N, 2)."""
    M, N, _ = shape
    ii, jj, pp = np.meshgrid(np.arange(M), np.arange(N), np.arange(2), indexing="ij")
    vx, vy = lattice.vertices_of((ii + m0).ravel(), (jj + n0).ravel(), pp.ravel())
    vz = heights.at(vx, vy)  # [K, 3]
    # plane z = a x + b y + c through the three vertices
    x1, y1, z1 = vx[:, 1] - vx[:, 0], vy[:, 1] - vy[:, 0], vz[:, 1] - vz[:, 0]
    x2, y2, z2 = vx[:, 2] - vx[:, 0], vy[:, 2] - vy[:, 0], vz[:, 2] - vz[:, 0]
    det = x1 * y2 - x2 * y1
    a = (z1 * y2 - z2 * y1) / det
    b = (x1 * z2 - x2 * z1) / det
    tilt = np.arctan(np.hypot(a, b))
    px = vx @ _BARY.T  # [K, 15]
    py = vy @ _BARY.T
    plane = vz @ _BARY.T  # the plane is linear: its values are the vertices' blend
    dev = heights.at(px, py) - plane
    rough = np.sqrt(np.mean(dev**2, axis=1))
    return CellGround(
        height_m=vz.mean(axis=1).reshape(shape),
        tilt_rad=tilt.reshape(shape),
        roughness_m=rough.reshape(shape),
    )


def grade_rad(dh_m: np.ndarray, run_m: float) -> np.ndarray:
    """The grade of a rise ``dh_m`` over a horizontal ``run_m`` (0 for a move that stays)."""
    if run_m <= 0:
        return np.zeros_like(np.asarray(dh_m, dtype=float))
    return np.arctan2(np.asarray(dh_m, dtype=float), run_m)


def degrees(x: float) -> float:
    return round(math.degrees(float(x)), 3)
