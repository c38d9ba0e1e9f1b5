"""THE bridge from a map file to a :class:`protocol.WorldSpec` (what a simulator builds).

- Occupied pixels become static boxes: runs of occupied pixels in each row are
  merged with the identical runs of the rows above into rectangles, so a wall
  is one box, not hundreds. Unknown pixels get no box (the planner keeps out of
  them; nothing is known to stand there).
- Terrain ``natural`` pixels become friction regions (merged the same way) with
  ``friction_natural`` (default 0.8: gravel and grass grip more than the lab
  floor); the rest of the floor has ``friction_flat`` (default 0.6, the paper's
  floor). These are the combined coefficients a contact should see.
- World-YAML slopes are passed through; a map whose floor is not flat (slopes, ``irregular``
  or ``cluttered`` relief) also gets ``ground``: its heights every 2 cm
  (``lattice_planner.maps.ground``, the samples the planner costs), which the simulator builds
  as one heightfield. Each relief region is a friction region too (its preset's friction,
  after the ``natural`` ones, so it wins). ROS and MovingAI maps have a flat floor.
- Spawn: the cell holding ``start_xy_m`` (default: the map's start, else
  (0.7, 0.7)) with limbs ``start_limbs`` (default: the map's, else the standard
  (1, 2, 3, 0)); a start cell that the planner's free-space rule blocks, or
  that is off the map, is an error naming the cell.

The lattice (side, origin, psi, inflation) comes from the robot file's
[lattice] section, read by ``lattice_planner.costs``, so planner and simulator
use the same one.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from executor.robot.file import default_robot_path
from executor.wire import protocol as P
from lattice_planner.costs import PlannerConfig, load_config
from lattice_planner.errors import BadInput, OffMap, StartBlocked
from lattice_planner.freespace import compute_free_space
from lattice_planner.grid import NATURAL, OCCUPIED, OccupancyGrid, Slope
from lattice_planner.lattice import STANDARD_LIMBS, Lattice, State, validate_limbs
from lattice_planner.maps.ground import height_map
from lattice_planner.maps.loader import default_map_path, load_map, resolve_map_path
from lattice_planner.pose import Pose

DEFAULT_START_XY_M = (0.7, 0.7)
FRICTION_FLAT = 0.6
FRICTION_NATURAL = 0.8
BOX_HEIGHT_M = 0.3


def merge_rectangles(mask: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover the True pixels of ``mask[j, i]`` by disjoint rectangles (i0, j0, i1, j1), ends
    exclusive.

    Row runs are merged with identical runs of the following rows: exact, and
    few rectangles for axis-aligned walls and boxes.
    """
    mask = np.asarray(mask, dtype=bool)
    out: list[tuple[int, int, int, int]] = []
    open_runs: dict[tuple[int, int], int] = {}
    height = mask.shape[0]
    for j in range(height + 1):
        runs: set[tuple[int, int]] = set()
        if j < height:
            row = np.concatenate([[False], mask[j], [False]])
            edges = np.flatnonzero(row[1:] != row[:-1])
            runs = {(int(a), int(b)) for a, b in zip(edges[0::2], edges[1::2], strict=True)}
        for key in [k for k in open_runs if k not in runs]:
            out.append((key[0], open_runs.pop(key), key[1], j))
        for key in runs:
            open_runs.setdefault(key, j)
    return sorted(out, key=lambda r: (r[1], r[0]))


def rect_m(
    grid: OccupancyGrid, rect: tuple[int, int, int, int]
) -> tuple[float, float, float, float]:
    i0, j0, i1, j1 = rect
    res = grid.resolution_m
    return (
        grid.origin_x_m + i0 * res,
        grid.origin_y_m + j0 * res,
        grid.origin_x_m + i1 * res,
        grid.origin_y_m + j1 * res,
    )


def spawn_state(
    grid: OccupancyGrid,
    config: PlannerConfig,
    *,
    start_xy_m: Sequence[float] | None = None,
    start_limbs: Sequence[int] | None = None,
    unknown_free: bool = False,
) -> State:
    """The start state of a map: its cell must be free under the planner's rule (or, when the
    config has an escape inflation, at least under that: the planner plans out of it)."""
    lattice = config.lattice
    if start_xy_m is None:
        start_xy_m = grid.start_xy_m if grid.start_xy_m is not None else DEFAULT_START_XY_M
    x, y = (float(v) for v in start_xy_m)
    limbs = start_limbs if start_limbs is not None else (grid.start_limbs or STANDARD_LIMBS)
    limbs = validate_limbs(limbs)
    if not grid.contains(x, y):
        x0, y0, x1, y1 = grid.bounds_m
        raise OffMap(
            f"start ({x:g}, {y:g}) is off the map {grid.source} [{x0:g}, {x1:g}] x [{y0:g}, {y1:g}]"
        )
    cell = lattice.cell_at(x, y)
    inflation = (
        config.inflation_m if config.escape_inflation_m is None else config.escape_inflation_m
    )
    free = compute_free_space(grid, lattice, inflation_m=inflation, unknown_free=unknown_free)
    if not free.is_free(cell):
        raise StartBlocked(
            f"the start ({x:g}, {y:g}) m of {grid.source} lies in a blocked lattice cell: "
            f"its triangle comes within {inflation:g} m of a non-free pixel or leaves "
            f"the map; choose another --start X,Y (`tumble map info MAP --png FILE` shows the "
            f"free cells)"
        )
    return State(cell[0], cell[1], cell[2], limbs)


def world_from_grid(
    grid: OccupancyGrid,
    config: PlannerConfig,
    *,
    start_xy_m: Sequence[float] | None = None,
    start_limbs: Sequence[int] | None = None,
    friction_flat: float = FRICTION_FLAT,
    friction_natural: float = FRICTION_NATURAL,
    box_height_m: float = BOX_HEIGHT_M,
    unknown_free: bool = False,
) -> P.WorldSpec:
    """The :class:`protocol.WorldSpec` of an occupancy grid and a lattice."""
    for name, value in (
        ("friction_flat", friction_flat),
        ("friction_natural", friction_natural),
        ("box_height_m", box_height_m),
    ):
        if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
            raise BadInput(f"{name} must be a finite number > 0, got {value!r}")
    state = spawn_state(
        grid, config, start_xy_m=start_xy_m, start_limbs=start_limbs, unknown_free=unknown_free
    )
    lattice: Lattice = config.lattice
    return P.WorldSpec(
        bounds_m=list(grid.bounds_m),
        boxes=[
            P.WorldBox(x_min_m=x0, y_min_m=y0, x_max_m=x1, y_max_m=y1, height_m=float(box_height_m))
            for x0, y0, x1, y1 in _rects_m(grid, grid.occ == OCCUPIED)
        ],
        regions=list(friction_regions(grid, friction_natural)),
        slopes=[_slope(s) for s in grid.slopes],
        lattice=P.LatticeMsg(**lattice.to_json()),
        spawn_state=list(state.as_tuple()),
        spawn_tips_xy_m=[list(v) for v in lattice.vertices(state.cell)],
        floor_friction=float(friction_flat),
        source=str(grid.source),
        ground=ground_of(grid),
    )


def friction_regions(grid: OccupancyGrid, friction_natural: float) -> tuple[P.WorldRegion, ...]:
    """The floor's friction regions: ``natural`` pixels, then each relief region's own."""
    natural = [
        P.WorldRegion(
            x_min_m=x0,
            y_min_m=y0,
            x_max_m=x1,
            y_max_m=y1,
            friction=float(friction_natural),
            terrain="natural",
        )
        for x0, y0, x1, y1 in _rects_m(grid, grid.terrain == NATURAL)
    ]
    relief = [
        P.WorldRegion(
            x_min_m=r.x_min_m,
            y_min_m=r.y_min_m,
            x_max_m=r.x_max_m,
            y_max_m=r.y_max_m,
            friction=float(r.friction),
            terrain=f"{r.kind}:{r.preset}",
        )
        for r in grid.relief
    ]
    return tuple(natural + relief)


def ground_of(grid: OccupancyGrid) -> P.WorldGround | None:
    """The heights of a floor that is not flat (None: flat), rounded to 0.01 mm."""
    try:
        heights = height_map(grid)
    except ValueError as exc:
        raise BadInput(f"{grid.source}: {exc}") from None
    if heights is None:
        return None
    ny, nx = heights.shape
    return P.WorldGround(
        origin_x_m=heights.origin_x_m,
        origin_y_m=heights.origin_y_m,
        cell_m=heights.cell_m,
        n_x=nx,
        n_y=ny,
        heights_m=np.round(heights.heights_m, 5).ravel().tolist(),
    )


def _rects_m(grid: OccupancyGrid, mask: np.ndarray) -> list[tuple[float, float, float, float]]:
    """The rectangles covering ``mask``'s pixels, in metres."""
    return [rect_m(grid, r) for r in merge_rectangles(mask)]


def _slope(s: Slope) -> P.WorldSlope:
    """A world-YAML slope as the protocol's WorldSlope."""
    return P.WorldSlope(
        x_min_m=s.x_min_m,
        y_min_m=s.y_min_m,
        x_max_m=s.x_max_m,
        y_max_m=s.y_max_m,
        angle_rad=s.angle_rad,
        heading_rad=s.heading_rad,
    )


def spawn_pose(spec: P.WorldSpec) -> Pose:
    """Where a world's robot starts, as a pose (x, y, heading, up limb)."""
    lattice = Lattice.from_json(
        {"side": spec.lattice.side, "origin": spec.lattice.origin, "psi": spec.lattice.psi}
    )
    return Pose.of_tuple(spec.spawn_state, lattice)


def planner_config(robot_file: str | Path | None = None) -> PlannerConfig:
    """[lattice] and [costs] of the robot file (default: the packaged one)."""
    return load_config(robot_file if robot_file is not None else default_robot_path())


def load_grid(
    map_path: str | Path,
    *,
    robot_file: str | Path | None = None,
    resolution_m: float | None = None,
    config: PlannerConfig | None = None,
) -> tuple[OccupancyGrid, PlannerConfig]:
    """The grid of ``map_path`` (any format of docs/maps.md) and the robot file's lattice."""
    grid = load_map(resolve_map_path(map_path), resolution_m=resolution_m)
    return grid, (config if config is not None else planner_config(robot_file))


def world_from_map(
    map_path: str | Path,
    *,
    robot_file: str | Path | None = None,
    resolution_m: float | None = None,
    start_xy_m: Sequence[float] | None = None,
    start_limbs: Sequence[int] | None = None,
    friction_flat: float = FRICTION_FLAT,
    friction_natural: float = FRICTION_NATURAL,
    box_height_m: float = BOX_HEIGHT_M,
    config: PlannerConfig | None = None,
) -> P.WorldSpec:
    """Load ``map_path`` (any format of docs/maps.md) and build its WorldSpec."""
    grid, cfg = load_grid(map_path, robot_file=robot_file, resolution_m=resolution_m, config=config)
    return world_from_grid(
        grid,
        cfg,
        start_xy_m=start_xy_m,
        start_limbs=start_limbs,
        friction_flat=friction_flat,
        friction_natural=friction_natural,
        box_height_m=box_height_m,
    )


__all__ = [
    "default_map_path",
    "merge_rectangles",
    "spawn_state",
    "world_from_grid",
    "world_from_map",
    "planner_config",
    "DEFAULT_START_XY_M",
    "FRICTION_FLAT",
    "FRICTION_NATURAL",
]
