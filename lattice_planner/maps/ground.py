"""The height of the floor of a map: its slopes and its relief, on one regular grid of samples.

One function, :func:`height_map`, gives what the simulator builds (a PyBullet heightfield,
through the WorldSpec) and what the planner costs (per-cell slope and roughness): both read
the same samples, so they cannot disagree.

- A slope box rises along its heading at its angle from its lowest corner (0 m) and ends in a
  step down at its far edges (as a ramp put on the floor); overlapping slopes: the highest.
- ``irregular`` relief: white noise on the sample grid (seeded per region), smoothed by a
  Gaussian of sigma ``grain_m / 4`` so that features are about ``grain_m`` across, then
  scaled to 0..``amplitude_m``.
- ``cluttered``: bumps on a square grid of pitch ``grain_m`` (each jittered by a quarter pitch,
  seeded), each a raised cosine of height ``amplitude_m`` and diameter 0.6 pitch, then the sheet:
  a Gaussian of sigma ``grain_m / 8`` (fabric laid over obstacles bridges their edges).
- Relief fades to 0 over ``min(grain_m, a quarter of the box)`` at the edges of its box (a
  raised-cosine taper), so the robot walks onto it without a step; relief adds to a slope.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from lattice_planner.grid import OccupancyGrid, Relief, Slope

#: spacing of the height samples (m): a tenth of the smallest grain the world YAML allows
SAMPLE_M = 0.02
#: the most samples a height map may have (a 10 m x 10 m map at SAMPLE_M is 251 001)
MAX_SAMPLES = 1_000_000


@dataclass(frozen=True, eq=False)
class HeightMap:
    """Floor heights ``heights_m[j, i]`` at (origin_x_m + i cell_m, origin_y_m + j cell_m)."""

    origin_x_m: float
    origin_y_m: float
    cell_m: float
    heights_m: np.ndarray  # float64 [ny, nx]

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.heights_m.shape[0]), int(self.heights_m.shape[1])

    def at(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> np.ndarray:
        """Bilinear height at points (clamped onto the grid's edge outside it)."""
        ny, nx = self.shape
        u = np.clip((np.asarray(x_m, dtype=float) - self.origin_x_m) / self.cell_m, 0, nx - 1)
        v = np.clip((np.asarray(y_m, dtype=float) - self.origin_y_m) / self.cell_m, 0, ny - 1)
        i0 = np.minimum(np.floor(u).astype(np.int64), max(nx - 2, 0))
        j0 = np.minimum(np.floor(v).astype(np.int64), max(ny - 2, 0))
        i1 = np.minimum(i0 + 1, nx - 1)
        j1 = np.minimum(j0 + 1, ny - 1)
        fu, fv = u - i0, v - j0
        h = self.heights_m
        return (
            h[j0, i0] * (1 - fu) * (1 - fv)
            + h[j0, i1] * fu * (1 - fv)
            + h[j1, i0] * (1 - fu) * fv
            + h[j1, i1] * fu * fv
        )


def height_map(grid: OccupancyGrid, *, cell_m: float = SAMPLE_M) -> HeightMap | None:
    """The floor of ``grid`` sampled every ``cell_m``; None when it is flat everywhere."""
    if not grid.has_ground:
        return None
    x0, y0, x1, y1 = grid.bounds_m
    nx = int(math.ceil((x1 - x0) / cell_m - 1e-9)) + 1
    ny = int(math.ceil((y1 - y0) / cell_m - 1e-9)) + 1
    if nx * ny > MAX_SAMPLES:
        raise ValueError(
            f"the map's floor needs {nx * ny} height samples at {cell_m} m, over {MAX_SAMPLES}"
        )
    xs = x0 + cell_m * np.arange(nx)
    ys = y0 + cell_m * np.arange(ny)
    X, Y = np.meshgrid(xs, ys)
    heights = np.zeros((ny, nx))
    for s in grid.slopes:
        heights = np.maximum(heights, _slope_heights(s, X, Y))
    for r in grid.relief:
        heights += _relief_heights(r, X, Y, cell_m)
    return HeightMap(origin_x_m=x0, origin_y_m=y0, cell_m=cell_m, heights_m=heights)


def _inside(r: Slope | Relief, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    return (X >= r.x_min_m) & (X <= r.x_max_m) & (Y >= r.y_min_m) & (Y <= r.y_max_m)


def _slope_heights(s: Slope, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    hx, hy = math.cos(s.heading_rad), math.sin(s.heading_rad)
    corners = [(s.x_min_m, s.y_min_m), (s.x_max_m, s.y_min_m)]
    corners += [(s.x_max_m, s.y_max_m), (s.x_min_m, s.y_max_m)]
    s_min = min(x * hx + y * hy for x, y in corners)
    h = np.maximum(math.tan(s.angle_rad) * (X * hx + Y * hy - s_min), 0.0)
    return np.where(_inside(s, X, Y), h, 0.0)


def _relief_heights(r: Relief, X: np.ndarray, Y: np.ndarray, cell_m: float) -> np.ndarray:
    inside = _inside(r, X, Y)
    if not inside.any():
        return np.zeros_like(X)
    jj, ii = np.nonzero(inside)
    win = (slice(jj.min(), jj.max() + 1), slice(ii.min(), ii.max() + 1))
    xw, yw = X[win], Y[win]
    rng = np.random.default_rng(r.seed)
    if r.kind == "cluttered":
        raw = _bumps(r, xw, yw, rng, cell_m)
    else:
        raw = ndimage.gaussian_filter(rng.standard_normal(xw.shape), r.grain_m / 4 / cell_m)
        raw = raw - raw.min()
        top = float(raw.max())
        raw = raw / top if top > 0 else raw
    out = np.zeros_like(X)
    out[win] = r.amplitude_m * raw * _taper(r, xw, yw)
    return out


def _bumps(
    r: Relief, xw: np.ndarray, yw: np.ndarray, rng: np.random.Generator, cell_m: float
) -> np.ndarray:
    """Raised-cosine bumps of unit height on a jittered square grid, under a sheet (0..1)."""
    pitch = r.grain_m
    radius = 0.3 * pitch
    raw = np.zeros_like(xw)
    for cy in np.arange(r.y_min_m + pitch / 2, r.y_max_m, pitch):
        for cx in np.arange(r.x_min_m + pitch / 2, r.x_max_m, pitch):
            bx, by = (cx, cy) + rng.uniform(-0.25, 0.25, size=2) * pitch
            d = np.hypot(xw - bx, yw - by)
            raw = np.maximum(raw, np.where(d < radius, 0.5 + 0.5 * np.cos(np.pi * d / radius), 0))
    sheet = ndimage.gaussian_filter(raw, pitch / 8 / cell_m)
    top = float(sheet.max())
    return sheet / top if top > 0 else sheet


def _taper(r: Relief, xw: np.ndarray, yw: np.ndarray) -> np.ndarray:
    """1 inside the box, falling to 0 at its edges over the taper width (raised cosine)."""
    w = min(r.grain_m, (r.x_max_m - r.x_min_m) / 4, (r.y_max_m - r.y_min_m) / 4)
    if w <= 0:
        return np.zeros_like(xw)
    edge = np.minimum.reduce([xw - r.x_min_m, r.x_max_m - xw, yw - r.y_min_m, r.y_max_m - yw])
    t = np.clip(edge / w, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * t)
