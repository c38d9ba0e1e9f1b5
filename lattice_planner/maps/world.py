"""Our own world YAML: bounds, resolution and vector shapes (see docs/maps.md).

Shapes are ``{box: [x_min, y_min, x_max, y_max]}`` or ``{polygon: [[x, y], ...]}``
in world metres. Layers are applied in order: ``unknown`` regions, then
``obstacles`` (occupied wins); ``terrain`` regions in file order (later wins).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lattice_planner.errors import InvalidOrientation, MapFileError
from lattice_planner.grid import (
    FLAT,
    FREE,
    OCCUPIED,
    TERRAIN_CLASSES,
    UNKNOWN,
    OccupancyGrid,
    Relief,
    Slope,
)
from lattice_planner.lattice import validate_limbs
from lattice_planner.maps.io import check_pixels, check_resolution, describe, number, numbers
from lattice_planner.maps.raster import paint, shape_window

TOP_KEYS = (
    "bounds",
    "resolution",
    "unknown",
    "obstacles",
    "terrain",
    "slopes",
    "start",
    "goal",
    "name",
    "description",
)
MAX_SLOPE_DEG = 30.0
_MAX_VERTICES = 100_000


@dataclass(frozen=True, kw_only=True)
class _Raster:
    """Turns world-metre shapes into pixel windows of one grid (the map file's frame)."""

    path: Path
    bounds: tuple[float, float, float, float]  # x_min, y_min, x_max, y_max (m)
    res: float
    height: int
    width: int

    @property
    def x0(self) -> float:
        return self.bounds[0]

    @property
    def y0(self) -> float:
        return self.bounds[1]

    def layer(self, value: int) -> np.ndarray:
        """A new uint8 layer of the grid's size, ``value`` everywhere."""
        return np.full((self.height, self.width), value, dtype=np.uint8)

    def paint(self, layer: np.ndarray, shape: dict[str, Any], where: str, value: int) -> None:
        """Set ``layer`` to ``value`` on every pixel ``shape`` overlaps."""
        kinds = [k for k in ("box", "polygon") if k in shape]
        if len(kinds) != 1:
            raise MapFileError(
                self.path,
                f"`{where}` needs exactly one of `box` or `polygon`, got keys {sorted(shape)}",
            )
        where_m = {"origin_m": (self.x0, self.y0), "resolution_m": self.res}
        size = {"height": self.height, "width": self.width}
        if kinds[0] == "box":
            box_m = box(self.path, shape["box"], f"{where}.box")
            paint(layer, shape_window(box_m=box_m, **where_m, **size), value)
            return
        pts = polygon(self.path, shape["polygon"], f"{where}.polygon")
        paint(layer, shape_window(polygon_m=pts, **where_m, **size), value)


def box(path: Path, value: Any, where: str) -> tuple[float, float, float, float]:
    """[x_min, y_min, x_max, y_max] with min <= max (a zero width is a line)."""
    x0, y0, x1, y1 = numbers(path, value, where, 4)
    if x0 > x1 or y0 > y1:
        raise MapFileError(
            path,
            f"`{where}` {[x0, y0, x1, y1]} must be [x_min, y_min, x_max, y_max] with min <= max",
        )
    return x0, y0, x1, y1


def polygon(path: Path, value: Any, where: str) -> np.ndarray:
    """At least 3 [x, y] vertices as an (N, 2) array."""
    if not isinstance(value, list) or len(value) < 3:
        raise MapFileError(
            path, f"`{where}` must be a list of at least 3 [x, y] points, got {describe(value)}"
        )
    if len(value) > _MAX_VERTICES:
        raise MapFileError(
            path, f"`{where}` has {len(value)} vertices, over the limit of {_MAX_VERTICES}"
        )
    return np.array(
        [numbers(path, p, f"{where}[{i}]", 2) for i, p in enumerate(value)], dtype=np.float64
    )


def _shape_list(
    path: Path, doc: dict[str, Any], key: str, extra: tuple[str, ...] = ()
) -> list[dict[str, Any]]:
    """The mappings listed under ``key`` (none if absent), refusing unknown keys."""
    items = doc.get(key, [])
    if items is None:
        return []
    if not isinstance(items, list):
        raise MapFileError(
            path, f"`{key}` must be a list, got {type(items).__name__} {describe(items)}"
        )
    allowed = {"box", "polygon", "name", *extra}
    for i, item in enumerate(items):
        if not isinstance(item, dict):
            raise MapFileError(
                path, f"`{key}[{i}]` must be a mapping such as {{box: [...]}}, got {describe(item)}"
            )
        unknown = sorted(str(k) for k in item if k not in allowed)
        if unknown:
            raise MapFileError(
                path, f"`{key}[{i}]` has unknown key(s) {unknown} (allowed: {sorted(allowed)})"
            )
    return items


def _xy(
    path: Path, value: Any, where: str, bounds: tuple[float, float, float, float]
) -> tuple[float, float]:
    x, y = numbers(path, value, where, 2)
    if not (bounds[0] <= x <= bounds[2] and bounds[1] <= y <= bounds[3]):
        raise MapFileError(path, f"`{where}` ({x}, {y}) is outside the bounds {list(bounds)}")
    return x, y


def _start(path: Path, doc: dict[str, Any], bounds: tuple[float, float, float, float]):
    start = doc.get("start")
    if start is None:
        return None, None
    if not isinstance(start, dict) or "xy" not in start:
        raise MapFileError(
            path,
            f"`start` must be a mapping {{xy: [x, y], limbs: [A, B, C, U]}}, got {describe(start)}",
        )
    extra = sorted(str(k) for k in start if k not in ("xy", "limbs"))
    if extra:
        raise MapFileError(path, f"`start` has unknown key(s) {extra} (allowed: xy, limbs)")
    xy = _xy(path, start["xy"], "start.xy", bounds)
    limbs = start.get("limbs")
    if limbs is None:
        return xy, None
    if not isinstance(limbs, list) or any(
        isinstance(v, bool) or not isinstance(v, int) for v in limbs
    ):
        raise MapFileError(
            path, f"`start.limbs` must be a list of 4 integers, got {describe(limbs)}"
        )
    try:
        return xy, validate_limbs(limbs)
    except InvalidOrientation as exc:
        raise MapFileError(path, f"`start.limbs`: {exc}") from None


def _slopes(path: Path, doc: dict[str, Any]) -> tuple[Slope, ...]:
    items = _shape_list(path, doc, "slopes", extra=("angle_deg", "heading_deg"))
    out = []
    for i, item in enumerate(items):
        if "box" not in item or "polygon" in item:
            raise MapFileError(path, f"`slopes[{i}]` needs a `box` (slopes are axis-aligned boxes)")
        if "angle_deg" not in item:
            raise MapFileError(path, f"`slopes[{i}]` is missing `angle_deg`")
        x0, y0, x1, y1 = box(path, item["box"], f"slopes[{i}].box")
        angle = number(path, item["angle_deg"], f"slopes[{i}].angle_deg", lo=0.0, hi=MAX_SLOPE_DEG)
        heading = number(path, item.get("heading_deg", 0.0), f"slopes[{i}].heading_deg")
        out.append(
            Slope(
                x_min_m=x0,
                y_min_m=y0,
                x_max_m=x1,
                y_max_m=y1,
                angle_rad=math.radians(angle),
                heading_rad=math.radians(heading),
            )
        )
    return tuple(out)


def _cells(span_m: float, res: float) -> float:
    """Pixels needed to cover ``span_m`` (a float, possibly huge, for the size check)."""
    q = span_m / res
    return float(math.ceil(q - 1e-9)) if math.isfinite(q) and q < 1e15 else q


def _frame(path: Path, doc: dict[str, Any], resolution_m: float | None) -> _Raster:
    """The grid a world YAML asks for: its top-level keys, bounds, resolution and size checked."""
    unknown_keys = sorted(k for k in doc if k not in TOP_KEYS)
    if unknown_keys:
        raise MapFileError(path, f"unknown key(s) {unknown_keys} (allowed: {', '.join(TOP_KEYS)})")
    if "bounds" not in doc:
        raise MapFileError(path, "missing key `bounds`")
    if "resolution" not in doc and resolution_m is None:
        raise MapFileError(path, "missing key `resolution`")
    x_min, y_min, x_max, y_max = numbers(path, doc["bounds"], "bounds", 4)
    if not (x_min < x_max and y_min < y_max):
        raise MapFileError(
            path,
            f"`bounds` {[x_min, y_min, x_max, y_max]} must be "
            "[x_min, y_min, x_max, y_max] with min < max",
        )
    if resolution_m is not None:
        res = check_resolution(path, resolution_m, "resolution_m")
    else:
        res = check_resolution(path, doc["resolution"])
    width, height = check_pixels(
        path, _cells(x_max - x_min, res), _cells(y_max - y_min, res), "world map"
    )
    bounds = (x_min, y_min, x_max, y_max)
    return _Raster(path=path, bounds=bounds, res=res, height=height, width=width)


#: the relief presets of ``irregular`` regions: (friction, amplitude_m, grain_m). Chosen to
#: span natural ground, not measured: sand (loose, low grip, long gentle dunes), pebbles (high
#: grip, short sharp relief), grass (highest grip, tufts); the keys of a region override them.
IRREGULAR_PRESETS: dict[str, tuple[float, float, float]] = {
    "sand": (0.5, 0.015, 0.20),
    "pebbles": (0.7, 0.02, 0.05),
    "grass": (0.9, 0.015, 0.10),
}
#: a ``cluttered`` region's defaults: fabric over bumps (friction, bump height, spacing)
CLUTTERED_DEFAULTS = (0.6, 0.03, 0.15)
#: the terrain classes a world YAML names, and the planner class each paints
WORLD_TERRAIN = {**{c: c for c in TERRAIN_CLASSES}, "irregular": "natural"}
_RELIEF_KEYS = {
    "irregular": ("preset", "amplitude_m", "grain_m", "seed", "friction"),
    "cluttered": ("bump_height_m", "spacing_m", "seed", "friction"),
}
MAX_RELIEF_M = 0.10
GRAIN_RANGE_M = (0.04, 2.0)


def _relief(raster: _Raster, shape: dict[str, Any], where: str) -> Relief:
    """The relief of an ``irregular`` or ``cluttered`` terrain entry (a box)."""
    path, kind = raster.path, shape["class"]
    if "box" not in shape or "polygon" in shape:
        raise MapFileError(path, f"`{where}` ({kind}) needs a `box` (relief regions are boxes)")
    x0, y0, x1, y1 = box(path, shape["box"], f"{where}.box")
    if kind == "irregular":
        preset = shape.get("preset", "pebbles")
        if preset not in IRREGULAR_PRESETS:
            raise MapFileError(
                path,
                f"`{where}.preset` must be one of {', '.join(IRREGULAR_PRESETS)}, "
                f"got {describe(preset)}",
            )
        friction, amp, grain = IRREGULAR_PRESETS[preset]
        amp_key, grain_key = "amplitude_m", "grain_m"
    else:
        preset = "sheet"
        friction, amp, grain = CLUTTERED_DEFAULTS
        amp_key, grain_key = "bump_height_m", "spacing_m"
    seed = shape.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise MapFileError(
            path, f"`{where}.seed` must be an integer 0..2^32-1, got {describe(seed)}"
        )
    return Relief(
        kind=kind,
        x_min_m=x0,
        y_min_m=y0,
        x_max_m=x1,
        y_max_m=y1,
        amplitude_m=number(
            path, shape.get(amp_key, amp), f"{where}.{amp_key}", lo=0.0, hi=MAX_RELIEF_M
        ),
        grain_m=number(
            path,
            shape.get(grain_key, grain),
            f"{where}.{grain_key}",
            lo=GRAIN_RANGE_M[0],
            hi=GRAIN_RANGE_M[1],
        ),
        seed=seed,
        friction=number(
            path, shape.get("friction", friction), f"{where}.friction", lo=0.05, hi=2.0
        ),
        preset=str(preset),
    )


def _terrain(
    raster: _Raster, regions: list[dict[str, Any]]
) -> tuple[np.ndarray, tuple[Relief, ...]]:
    """The terrain layer (flat, then each region's class in file order: later wins) and the
    relief of the ``irregular`` / ``cluttered`` regions."""
    terrain = raster.layer(FLAT)
    relief = []
    for i, shape in enumerate(regions):
        cls = shape.get("class")
        where = f"terrain[{i}]"
        if cls not in WORLD_TERRAIN:
            raise MapFileError(
                raster.path,
                f"`{where}.class` must be one of {', '.join(WORLD_TERRAIN)}, got {describe(cls)}",
            )
        allowed = _RELIEF_KEYS.get(cls, ())
        extra = sorted(
            str(k) for k in shape if k not in ("box", "polygon", "name", "class", *allowed)
        )
        if extra:
            raise MapFileError(
                raster.path,
                f"`{where}` ({cls}) has unknown key(s) {extra}"
                + (f" (a {cls} region takes: {', '.join(allowed)})" if allowed else ""),
            )
        if cls in _RELIEF_KEYS:
            relief.append(_relief(raster, shape, where))
        raster.paint(terrain, shape, where, TERRAIN_CLASSES.index(WORLD_TERRAIN[cls]))
    return terrain, tuple(relief)


def load_world(
    path: Path, doc: dict[str, Any], *, resolution_m: float | None = None
) -> OccupancyGrid:
    """The grid of a parsed world YAML ``doc`` (``resolution_m`` overrides its `resolution`)."""
    raster = _frame(path, doc, resolution_m)
    unknown = _shape_list(path, doc, "unknown")
    obstacles = _shape_list(path, doc, "obstacles")
    regions = _shape_list(
        path, doc, "terrain", extra=("class", *{k for keys in _RELIEF_KEYS.values() for k in keys})
    )
    slopes = _slopes(path, doc)
    start_xy, start_limbs = _start(path, doc, raster.bounds)
    goal = None if doc.get("goal") is None else _xy(path, doc["goal"], "goal", raster.bounds)
    occ = raster.layer(FREE)
    for i, shape in enumerate(unknown):
        raster.paint(occ, shape, f"unknown[{i}]", UNKNOWN)
    for i, shape in enumerate(obstacles):
        raster.paint(occ, shape, f"obstacles[{i}]", OCCUPIED)
    terrain, relief = _terrain(raster, regions)
    return OccupancyGrid(
        occ=occ,
        terrain=terrain,
        relief=relief,
        resolution_m=raster.res,
        origin_x_m=raster.x0,
        origin_y_m=raster.y0,
        source=str(path),
        start_xy_m=start_xy,
        start_limbs=start_limbs,
        slopes=slopes,
        goal_xy_m=goal,
    )
