"""Free cells of a map, exactly as the spec's "Free space" section defines them.

A cell is blocked when its closed triangle comes within ``r`` (+1e-9 m) of the
square of a pixel that is not free, or when its triangle dilated by ``r`` leaves
the map. A pivot also needs no non-free pixel square within ``a / sqrt 3 + r``
of the centroid. The whole map is done at once: a Euclidean distance transform
settles the cells far from every obstacle, and exact triangle/square and
point/square distances are computed only for the cells near one.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from lattice_planner.errors import BadInput
from lattice_planner.grid import FREE, OCCUPIED, OccupancyGrid
from lattice_planner.ground import CellGround, cell_ground
from lattice_planner.lattice import (
    SQRT3,
    Cell,
    Crawl,
    Lattice,
    Move,
    Pivot,
    State,
    Tumble,
    crawl_sweep,
    tumble_neighbour,
)
from lattice_planner.maps.ground import height_map

TOLERANCE_M = 1e-9  # the spec's "distance <= r + 1e-9 counts as touching"
_PAIR_CHUNK = 1 << 21  # cell-pixel pairs tested per numpy pass (bounds memory)
# (u, w) offsets of the vertices at slots 0, 1, 2 from v(m, n), for p = 0 and p = 1
_SLOT_UW = (((0, 0), (1, 0), (0, 1)), ((1, 0), (1, 1), (0, 1)))


@dataclass(frozen=True, eq=False)
class FreeSpace:
    """Free cells over a box of cells: ``free[m - m0, n - n0, p]``; outside the box, all blocked."""

    lattice: Lattice
    inflation_m: float
    unknown_free: bool
    m0: int
    n0: int
    free: np.ndarray  # bool [M, N, 2]
    pivot_ok: np.ndarray  # bool [M, N, 2]: free and the turning disc is clear
    terrain: np.ndarray  # uint8 [M, N, 2]: class of the pixel under the centroid (0 = flat;
    #                        set where that pixel is free, the only cells that can be free)
    map_bounds_m: tuple[float, float, float, float]
    seconds: float = 0.0
    #: height, tilt and roughness of every cell of the box (lattice_planner.ground); None: the
    #: map's floor is flat everywhere
    ground: CellGround | None = None

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(self.free.shape)  # type: ignore[return-value]

    @property
    def n_free(self) -> int:
        return int(self.free.sum())

    def _index(self, cell: Cell) -> tuple[int, int, int] | None:
        m, n, p = cell
        i, j = m - self.m0, n - self.n0
        if 0 <= i < self.free.shape[0] and 0 <= j < self.free.shape[1] and p in (0, 1):
            return i, j, p
        return None

    def in_box(self, cell: Cell) -> bool:
        return self._index(cell) is not None

    def is_free(self, cell: Cell) -> bool:
        idx = self._index(cell)
        return idx is not None and bool(self.free[idx])

    def can_pivot(self, cell: Cell) -> bool:
        idx = self._index(cell)
        return idx is not None and bool(self.pivot_ok[idx])

    def terrain_of(self, cell: Cell) -> int:
        idx = self._index(cell)
        return 0 if idx is None else int(self.terrain[idx])

    def can_tumble(self, cell: Cell, edge: int) -> bool:
        return self.is_free(cell) and self.is_free(tumble_neighbour(cell, edge))

    def can_crawl(self, cell: Cell, to: Cell) -> bool:
        return self.is_free(cell) and self.is_free(to) and self.is_free(crawl_sweep(cell, to))

    def allows(self, state: State, move: Move) -> bool:
        """True when ``move`` from ``state`` keeps to free space (cells, sweep, disc)."""
        if isinstance(move, Tumble):
            return self.can_tumble(state.cell, move.edge)
        if isinstance(move, Pivot):
            return self.can_pivot(state.cell)
        if isinstance(move, Crawl):
            return self.can_crawl(state.cell, move.to)
        raise BadInput(f"unknown move {move!r}")

    def free_cells(self) -> np.ndarray:
        """Absolute (m, n, p) of every free cell, int64 [K, 3], in box order."""
        idx = np.argwhere(self.free)
        idx[:, 0] += self.m0
        idx[:, 1] += self.n0
        return idx


# --------------------------------------------------------------------------- geometry kernels


def _tri_square_hits(
    vx: np.ndarray, vy: np.ndarray, sx0: np.ndarray, sy0: np.ndarray, res: float, reach: float
) -> np.ndarray:
    """Pairs (triangle [P, 3] CCW, square of side ``res`` at (sx0, sy0)) within ``reach``."""
    sx1, sy1 = sx0 + res, sy0 + res
    reach2 = reach * reach
    # separating axis test on x, y and the three edge normals: intersecting -> distance 0
    sep = (vx.min(1) > sx1) | (vx.max(1) < sx0) | (vy.min(1) > sy1) | (vy.max(1) < sy0)
    hit = np.zeros(len(sx0), dtype=bool)
    for k in range(3):
        ax, ay = vx[:, k], vy[:, k]
        bx, by = vx[:, (k + 1) % 3], vy[:, (k + 1) % 3]
        nx, ny = by - ay, ax - bx  # outward normal of a CCW edge
        sq_min = nx * sx0 + ny * sy0 + res * (np.minimum(nx, 0.0) + np.minimum(ny, 0.0))
        sep |= sq_min > nx * ax + ny * ay
        # square corners to this edge
        ex, ey = bx - ax, by - ay
        inv = 1.0 / (ex * ex + ey * ey)
        for cx, cy in ((sx0, sy0), (sx1, sy0), (sx0, sy1), (sx1, sy1)):
            t = np.clip(((cx - ax) * ex + (cy - ay) * ey) * inv, 0.0, 1.0)
            dx, dy = cx - (ax + t * ex), cy - (ay + t * ey)
            hit |= dx * dx + dy * dy <= reach2
        # this triangle vertex to the square
        dx = np.maximum(np.maximum(sx0 - ax, ax - sx1), 0.0)
        dy = np.maximum(np.maximum(sy0 - ay, ay - sy1), 0.0)
        hit |= dx * dx + dy * dy <= reach2
    return hit | ~sep


def _point_square_hits(
    px: np.ndarray, py: np.ndarray, sx0: np.ndarray, sy0: np.ndarray, res: float, reach: float
) -> np.ndarray:
    dx = np.maximum(np.maximum(sx0 - px, px - (sx0 + res)), 0.0)
    dy = np.maximum(np.maximum(sy0 - py, py - (sy0 + res)), 0.0)
    return dx * dx + dy * dy <= reach * reach


def _window_pairs(
    grid: OccupancyGrid,
    nonfree: np.ndarray,
    x0: np.ndarray,
    y0: np.ndarray,
    width_m: float,
    height_m: float,
):
    """Yield (item, i, j) for every non-free pixel touching each box [x0, x0+w] x [y0, y0+h]."""
    res = grid.resolution_m
    pad = 1e-7
    wi = int(math.floor((width_m + 2 * pad) / res)) + 2
    wj = int(math.floor((height_m + 2 * pad) / res)) + 2
    per = max(1, _PAIR_CHUNK // (wi * wj))
    di, dj = np.meshgrid(np.arange(wi), np.arange(wj), indexing="ij")
    di, dj = di.ravel(), dj.ravel()
    for start in range(0, len(x0), per):
        sl = slice(start, start + per)
        i_lo = np.ceil((x0[sl] - pad - grid.origin_x_m) / res - 1.0).astype(np.int64)
        j_lo = np.ceil((y0[sl] - pad - grid.origin_y_m) / res - 1.0).astype(np.int64)
        ii = np.clip(i_lo[:, None] + di[None, :], 0, grid.width - 1)
        jj = np.clip(j_lo[:, None] + dj[None, :], 0, grid.height - 1)
        item, k = np.nonzero(nonfree[jj, ii])
        yield item + start, ii[item, k], jj[item, k]


# --------------------------------------------------------------------------- the computation


@dataclass(frozen=True, eq=False)
class _Obstacles:
    """The map's non-free pixels and, per pixel, a lower bound of the distance to one.

    ``clear_m`` covers the pixels ``[j0 : j0 + h, i0 : i0 + w]`` (the whole grid, or the
    window an update recomputes: see :func:`update_free_space`).
    """

    grid: OccupancyGrid
    nonfree: np.ndarray  # bool [H, W]
    clear_m: np.ndarray  # float [h, w]: from any point of the pixel to any non-free square
    clear_i0: int = 0
    clear_j0: int = 0

    @classmethod
    def of(
        cls,
        grid: OccupancyGrid,
        *,
        unknown_free: bool,
        window: tuple[slice, slice] | None = None,
        nonfree: np.ndarray | None = None,
    ) -> _Obstacles:
        """``window`` (rows, cols): compute the clearance bound only there (see
        :func:`_clearance_window` for why that is exact where it is used); ``nonfree``: the
        grid's non-free mask when the caller has it already."""
        if nonfree is None:
            nonfree = (grid.occ == OCCUPIED) if unknown_free else (grid.occ != FREE)
        rows, cols = window if window is not None else (slice(0, grid.height), slice(0, grid.width))
        part = nonfree[rows, cols]
        if part.any():
            # centre-to-centre distance, less half a diagonal at each end
            res = grid.resolution_m
            clear_m = ndimage.distance_transform_edt(~part) * res - res * math.sqrt(2.0)
        else:
            clear_m = np.full(part.shape, np.inf)
        return cls(grid, nonfree, clear_m, cols.start, rows.start)

    def clear_at(self, pj: np.ndarray, pi: np.ndarray) -> np.ndarray:
        return self.clear_m[pj - self.clear_j0, pi - self.clear_i0]

    def near(
        self, x0: np.ndarray, y0: np.ndarray, width_m: float, height_m: float, hits: Callable
    ) -> np.ndarray:
        """Per box [x0, x0 + w] x [y0, y0 + h]: does ``hits`` hold for a non-free pixel in it?

        ``hits(item, sx0, sy0)`` tests items against the pixel squares with lower-left
        corners (sx0, sy0) and returns one bool a pair.
        """
        grid = self.grid
        x_lo, y_lo, _, _ = grid.bounds_m
        res = grid.resolution_m
        hit_any = np.zeros(len(x0), dtype=bool)
        for item, ii, jj in _window_pairs(grid, self.nonfree, x0, y0, width_m, height_m):
            hit = hits(item, x_lo + ii * res, y_lo + jj * res)
            hit_any[item[hit]] = True
        return hit_any


@dataclass(frozen=True, eq=False)
class _CellBox:
    """Every cell that holds a point of the map: ``[m - m0, n - n0]``, and its vertex v(m, n)."""

    m0: int
    n0: int
    vertex_x: np.ndarray  # float [M, N]
    vertex_y: np.ndarray  # float [M, N]

    @classmethod
    def covering(cls, grid: OccupancyGrid, lattice: Lattice) -> _CellBox:
        x_lo, y_lo, x_hi, y_hi = grid.bounds_m
        m_lo, m_hi, n_lo, n_hi = _uw_span(lattice, (x_lo, y_lo, x_hi, y_hi))
        return cls.spanning(lattice, m_lo, m_hi, n_lo, n_hi)

    @classmethod
    def spanning(cls, lattice: Lattice, m_lo: int, m_hi: int, n_lo: int, n_hi: int) -> _CellBox:
        """The cells with m_lo <= m <= m_hi and n_lo <= n <= n_hi."""
        mm = np.arange(m_lo, m_hi + 1)
        nn = np.arange(n_lo, n_hi + 1)
        e1x, e1y = lattice.e1
        e2x, e2y = lattice.e2
        vertex_x = lattice.origin_x_m + mm[:, None] * e1x + nn[None, :] * e2x
        vertex_y = lattice.origin_y_m + mm[:, None] * e1y + nn[None, :] * e2y
        return cls(m_lo, n_lo, vertex_x, vertex_y)

    @property
    def shape(self) -> tuple[int, int, int]:
        return (*self.vertex_x.shape, 2)


@dataclass(frozen=True, eq=False)
class _Candidates:
    """The cells of one parity whose dilated triangle is on the map and centroid on free ground."""

    i: np.ndarray  # index into the box's m
    j: np.ndarray  # index into the box's n
    cx: np.ndarray  # centroid x (m)
    cy: np.ndarray  # centroid y (m)
    pixel_i: np.ndarray  # the pixel under the centroid
    pixel_j: np.ndarray
    clear_m: np.ndarray  # the clearance bound of that pixel


def _slot_offsets(lattice: Lattice, p: int) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) of the vertices at slots 0, 1, 2 of a cell of parity ``p``, from v(m, n)."""
    e1x, e1y = lattice.e1
    e2x, e2y = lattice.e2
    offx = np.array([du * e1x + dw * e2x for du, dw in _SLOT_UW[p]])
    offy = np.array([du * e1y + dw * e2y for du, dw in _SLOT_UW[p]])
    return offx, offy


def _candidates(
    obstacles: _Obstacles, box: _CellBox, offx: np.ndarray, offy: np.ndarray, r: float
) -> _Candidates:
    """Steps 1 and 2: the triangle dilated by r stays on the map (boundary points count as on
    it) and its centroid is on a free pixel; every other cell is blocked."""
    grid = obstacles.grid
    x_lo, y_lo, x_hi, y_hi = grid.bounds_m
    inside = (
        (box.vertex_x + (offx.min() - r) >= x_lo - TOLERANCE_M)
        & (box.vertex_x + (offx.max() + r) <= x_hi + TOLERANCE_M)
        & (box.vertex_y + (offy.min() - r) >= y_lo - TOLERANCE_M)
        & (box.vertex_y + (offy.max() + r) <= y_hi + TOLERANCE_M)
    )
    ci, cj = np.nonzero(inside)
    cx = box.vertex_x[ci, cj] + offx.mean()
    cy = box.vertex_y[ci, cj] + offy.mean()
    pi = np.clip(((cx - x_lo) / grid.resolution_m).astype(np.int64), 0, grid.width - 1)
    pj = np.clip(((cy - y_lo) / grid.resolution_m).astype(np.int64), 0, grid.height - 1)
    keep = ~obstacles.nonfree[pj, pi]
    pi = pi[keep]
    pj = pj[keep]
    return _Candidates(
        i=ci[keep],
        j=cj[keep],
        cx=cx[keep],
        cy=cy[keep],
        pixel_i=pi,
        pixel_j=pj,
        clear_m=obstacles.clear_at(pj, pi),
    )


def _triangles_clear(
    obstacles: _Obstacles,
    cells: _Candidates,
    offx: np.ndarray,
    offy: np.ndarray,
    *,
    reach: float,
    circum_m: float,
) -> np.ndarray:
    """Step 3: far from every non-free pixel a cell is free; near one, exact triangle /
    square distances decide."""
    cell_free = np.ones(len(cells.i), dtype=bool)
    band = np.nonzero(cells.clear_m <= circum_m + reach)[0]
    if not len(band):
        return cell_free
    res = obstacles.grid.resolution_m
    vx = cells.cx[band, None] + (offx - offx.mean())[None, :]
    vy = cells.cy[band, None] + (offy - offy.mean())[None, :]
    width_m = offx.max() - offx.min() + 2 * reach
    height_m = offy.max() - offy.min() + 2 * reach

    def hits(item: np.ndarray, sx0: np.ndarray, sy0: np.ndarray) -> np.ndarray:
        return _tri_square_hits(vx[item], vy[item], sx0, sy0, res, reach)

    hit_any = obstacles.near(vx.min(1) - reach, vy.min(1) - reach, width_m, height_m, hits)
    cell_free[band[hit_any]] = False
    return cell_free


def _discs_clear(
    obstacles: _Obstacles, cells: _Candidates, cell_free: np.ndarray, *, disc_m: float
) -> np.ndarray:
    """Step 4, pivots: a free cell with no non-free square within ``disc_m`` of the centroid."""
    ok = cell_free.copy()
    check = np.nonzero(cell_free & (cells.clear_m <= disc_m))[0]
    if not len(check):
        return ok
    res = obstacles.grid.resolution_m
    px = cells.cx[check]
    py = cells.cy[check]

    def hits(item: np.ndarray, sx0: np.ndarray, sy0: np.ndarray) -> np.ndarray:
        return _point_square_hits(px[item], py[item], sx0, sy0, res, disc_m)

    hit_any = obstacles.near(px - disc_m, py - disc_m, 2 * disc_m, 2 * disc_m, hits)
    ok[check[hit_any]] = False
    return ok


def _uw_span(lattice: Lattice, rect_m: tuple[float, float, float, float]) -> tuple[int, ...]:
    """(m_lo, m_hi, n_lo, n_hi) of the cells that hold a point of the rectangle (x0, y0, x1, y1)."""
    x_lo, y_lo, x_hi, y_hi = rect_m
    u, w = lattice.to_uw(np.array([x_lo, x_hi, x_lo, x_hi]), np.array([y_lo, y_lo, y_hi, y_hi]))
    return (
        int(np.floor(u.min())),
        int(np.floor(u.max())),
        int(np.floor(w.min())),
        int(np.floor(w.max())),
    )


def _check_inflation(inflation_m: object) -> float:
    if not (
        isinstance(inflation_m, (int, float)) and math.isfinite(inflation_m) and inflation_m >= 0
    ):
        raise BadInput(f"inflation must be a finite number >= 0 m, got {inflation_m!r}")
    return float(inflation_m)


def _box_cells(
    obstacles: _Obstacles, box: _CellBox, lattice: Lattice, r: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(free, pivot_ok, terrain) of every cell of ``box``, shaped like the box."""
    reach = r + TOLERANCE_M
    circum_m = lattice.side_m / SQRT3
    free = np.zeros(box.shape, dtype=bool)
    pivot_ok = np.zeros(box.shape, dtype=bool)
    terrain = np.zeros(box.shape, dtype=np.uint8)
    grid = obstacles.grid
    for p in (0, 1):
        offx, offy = _slot_offsets(lattice, p)
        cells = _candidates(obstacles, box, offx, offy, r)
        terrain[cells.i, cells.j, p] = grid.terrain[cells.pixel_j, cells.pixel_i]
        cell_free = _triangles_clear(obstacles, cells, offx, offy, reach=reach, circum_m=circum_m)
        free[cells.i, cells.j, p] = cell_free
        pivot_ok[cells.i, cells.j, p] = _discs_clear(
            obstacles, cells, cell_free, disc_m=circum_m + reach
        )
    return free, pivot_ok, terrain


def compute_free_space(
    grid: OccupancyGrid, lattice: Lattice, *, inflation_m: float = 0.02, unknown_free: bool = False
) -> FreeSpace:
    """Free cells, pivot clearance and terrain for every cell of ``grid`` (vectorised)."""
    r = _check_inflation(inflation_m)
    t0 = time.perf_counter()
    obstacles = _Obstacles.of(grid, unknown_free=unknown_free)
    box = _CellBox.covering(grid, lattice)
    free, pivot_ok, terrain = _box_cells(obstacles, box, lattice, r)
    heights = height_map(grid)
    ground = (
        None
        if heights is None
        else cell_ground(heights, lattice, m0=box.m0, n0=box.n0, shape=free.shape)
    )
    return FreeSpace(
        ground=ground,
        lattice=lattice,
        inflation_m=r,
        unknown_free=bool(unknown_free),
        m0=box.m0,
        n0=box.n0,
        free=free,
        pivot_ok=pivot_ok,
        terrain=terrain,
        map_bounds_m=grid.bounds_m,
        seconds=time.perf_counter() - t0,
    )


# --------------------------------------------------------------------------- windowed update


@dataclass(frozen=True, eq=False)
class FreeSpaceChange:
    """What a map edit did to free space: the new free space and the cells that changed.

    ``blocked`` / ``freed``: absolute (m, n, p) of the cells whose free status flipped, int64
    [K, 3]; ``pivot_changed`` / ``terrain_changed``: how many cells changed only there.
    """

    space: FreeSpace
    blocked: np.ndarray
    freed: np.ndarray
    pivot_changed: int
    terrain_changed: int
    seconds: float
    changed_rows: tuple[int, int] | None  # first and last box row with any change

    @property
    def changed(self) -> bool:
        """Whether anything the search depends on changed (free cells, pivots, terrain)."""
        return self.changed_rows is not None


def _cell_window(
    space: FreeSpace, grid: OccupancyGrid, pixels: tuple[int, int, int, int]
) -> tuple[slice, slice]:
    """Box slices of every cell whose free status, pivot disc or terrain can depend on a pixel
    of ``pixels`` (i0, j0, i1, j1, inclusive): its centroid lies within a / sqrt 3 + r of it."""
    i0, j0, i1, j1 = pixels
    res = grid.resolution_m
    reach = space.lattice.side_m / SQRT3 + space.inflation_m + 1e-6
    rect = (
        grid.origin_x_m + i0 * res - reach,
        grid.origin_y_m + j0 * res - reach,
        grid.origin_x_m + (i1 + 1) * res + reach,
        grid.origin_y_m + (j1 + 1) * res + reach,
    )
    m_lo, m_hi, n_lo, n_hi = _uw_span(space.lattice, rect)
    M, N, _ = space.free.shape
    rows = slice(max(m_lo - 1 - space.m0, 0), min(m_hi + 2 - space.m0, M))
    cols = slice(max(n_lo - 1 - space.n0, 0), min(n_hi + 2 - space.n0, N))
    return rows, cols


#: an edit recomputes at most this many separate windows of cells; more are merged into their
#: bounding box (each window costs a fixed ~1-2 ms of numpy calls on top of its cells)
MAX_WINDOWS = 16


def _cell_windows(
    space: FreeSpace, grid: OccupancyGrid, windows: Sequence[tuple[int, int, int, int]]
) -> list[tuple[slice, slice]]:
    """The cell windows of pixel windows: overlapping ones merged, and all of them merged into
    one when there are more than MAX_WINDOWS or they cover most of their bounding box."""
    boxes = [_cell_window(space, grid, w) for w in windows]
    merged: list[list[int]] = []
    for rows, cols in boxes:
        cur = [rows.start, rows.stop, cols.start, cols.stop]
        changed = True
        while changed:
            changed = False
            for other in merged:
                if (
                    cur[0] <= other[1]
                    and other[0] <= cur[1]
                    and cur[2] <= other[3]
                    and other[2] <= cur[3]
                ):
                    merged.remove(other)
                    cur = [
                        min(cur[0], other[0]),
                        max(cur[1], other[1]),
                        min(cur[2], other[2]),
                        max(cur[3], other[3]),
                    ]
                    changed = True
                    break
        merged.append(cur)
    if len(merged) > MAX_WINDOWS:
        merged = [
            [
                min(m[0] for m in merged),
                max(m[1] for m in merged),
                min(m[2] for m in merged),
                max(m[3] for m in merged),
            ]
        ]
    return [(slice(a, b), slice(c, d)) for a, b, c, d in merged]


def _clearance_window(
    grid: OccupancyGrid, lattice: Lattice, box: _CellBox, r: float
) -> tuple[slice, slice]:
    """Pixels whose clearance bound the cells of ``box`` need, with a margin that makes it exact.

    The bound is only compared with ``a / sqrt 3 + r`` (+ tolerance) at the pixel under a
    centroid. Computed on a crop, it is the full map's value whenever a non-free pixel lies
    within that reach plus two pixel diagonals, and larger than the reach otherwise, so
    every comparison comes out as on the whole map when the crop reaches that far beyond
    the centroids.
    """
    res = grid.resolution_m
    margin_m = lattice.side_m / SQRT3 + r + TOLERANCE_M + 3.0 * res * math.sqrt(2.0)
    xs = box.vertex_x
    ys = box.vertex_y
    pad = 2.0 * lattice.side_m + margin_m  # a centroid lies within 1.16 a of v(m, n)
    i_lo = int(math.floor((xs.min() - pad - grid.origin_x_m) / res)) - 1
    i_hi = int(math.ceil((xs.max() + pad - grid.origin_x_m) / res)) + 1
    j_lo = int(math.floor((ys.min() - pad - grid.origin_y_m) / res)) - 1
    j_hi = int(math.ceil((ys.max() + pad - grid.origin_y_m) / res)) + 1
    rows = slice(max(j_lo, 0), min(max(j_hi, 0), grid.height))
    cols = slice(max(i_lo, 0), min(max(i_hi, 0), grid.width))
    return rows, cols


def update_free_space(
    space: FreeSpace,
    grid: OccupancyGrid,
    windows: tuple[int, int, int, int] | Sequence[tuple[int, int, int, int]],
) -> FreeSpaceChange:
    """Free space of ``grid`` (``space``'s map with the pixels in ``windows`` edited: one or
    more (i0, j0, i1, j1) windows, inclusive), recomputed only for the cells they can reach.

    Exactly :func:`compute_free_space` of the edited grid (the same kernels on the same cell
    coordinates; only the clearance prefilter is computed on a crop, see
    :func:`_clearance_window`).
    """
    t0 = time.perf_counter()
    if grid.bounds_m != space.map_bounds_m:
        raise BadInput(
            f"an edited map must keep its bounds {space.map_bounds_m}, got {grid.bounds_m}"
        )
    if windows and isinstance(windows[0], (int, np.integer)):
        windows = [windows]  # type: ignore[list-item]
    nonfree = (grid.occ == OCCUPIED) if space.unknown_free else (grid.occ != FREE)
    acc = _Splice(space)
    for rows, cols in _cell_windows(space, grid, windows):  # type: ignore[arg-type]
        box = _CellBox.spanning(
            space.lattice,
            space.m0 + rows.start,
            space.m0 + rows.stop - 1,
            space.n0 + cols.start,
            space.n0 + cols.stop - 1,
        )
        crop = _clearance_window(grid, space.lattice, box, space.inflation_m)
        obstacles = _Obstacles.of(
            grid, unknown_free=space.unknown_free, window=crop, nonfree=nonfree
        )
        acc.put(rows, cols, *_box_cells(obstacles, box, space.lattice, space.inflation_m))
    return acc.change(t0)


class _Splice:
    """Free-space arrays being edited window by window, and what changed."""

    def __init__(self, space: FreeSpace) -> None:
        self.space = space
        self.free = space.free.copy()
        self.pivot_ok = space.pivot_ok.copy()
        self.terrain = space.terrain.copy()
        self.blocked: list[np.ndarray] = []
        self.freed: list[np.ndarray] = []
        self.pivot_changed = 0
        self.terrain_changed = 0
        self.rows_changed: list[int] = []

    def put(
        self,
        rows: slice,
        cols: slice,
        free_w: np.ndarray,
        pivot_w: np.ndarray,
        terrain_w: np.ndarray,
    ) -> None:
        old_free = self.free[rows, cols]
        differs = (
            (old_free != free_w)
            | (self.pivot_ok[rows, cols] != pivot_w)
            | (self.terrain[rows, cols] != terrain_w)
        )
        changed_i = np.flatnonzero(differs.any(axis=(1, 2)))
        if len(changed_i):
            self.rows_changed += [rows.start + int(changed_i[0]), rows.start + int(changed_i[-1])]
        flips = np.argwhere(old_free != free_w)
        flips[:, 0] += self.space.m0 + rows.start
        flips[:, 1] += self.space.n0 + cols.start
        now_free = free_w[old_free != free_w]
        self.blocked.append(flips[~now_free])
        self.freed.append(flips[now_free])
        both = free_w & old_free
        self.pivot_changed += int(np.count_nonzero((self.pivot_ok[rows, cols] != pivot_w) & both))
        self.terrain_changed += int(
            np.count_nonzero((self.terrain[rows, cols] != terrain_w) & free_w)
        )
        self.free[rows, cols] = free_w
        self.pivot_ok[rows, cols] = pivot_w
        self.terrain[rows, cols] = terrain_w

    def change(self, t0: float) -> FreeSpaceChange:
        new = dataclasses.replace(
            self.space,
            free=self.free,
            pivot_ok=self.pivot_ok,
            terrain=self.terrain,
            seconds=time.perf_counter() - t0,
        )
        rows = self.rows_changed
        return FreeSpaceChange(
            space=new,
            blocked=_stack(self.blocked),
            freed=_stack(self.freed),
            pivot_changed=self.pivot_changed,
            terrain_changed=self.terrain_changed,
            seconds=new.seconds,
            changed_rows=(min(rows), max(rows)) if rows else None,
        )


def _stack(parts: list[np.ndarray]) -> np.ndarray:
    return np.concatenate(parts) if parts else np.zeros((0, 3), dtype=np.int64)
