"""A map that changes: revisions, map updates and full maps on the wire (docs/protocol.md).

:class:`MapKeeper` holds one map at one revision, counted from a base map (the map file a
process started from, named by its fingerprint). It takes :class:`protocol.MapUpdate`
messages in order; an update further ahead than the next revision means that updates were
missed, and the keeper fetches the full map (:class:`protocol.MapDoc`) from the serves on
the bus first. Both ``tumble serve`` (executor.service.maps) and ``tumble sim``
(sim_backend.cli, with :class:`WorldTracker`) keep their map this way, so they follow the
same revisions.

:class:`WorldTracker` turns each new revision into what a simulator must change: the
obstacle boxes (:func:`executor.world.bridge.merge_rectangles` of the occupied pixels, the
very boxes a fresh ``world_from_grid`` would build) and friction regions to add and remove.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from executor.wire import protocol as P
from executor.world.bridge import (
    BOX_HEIGHT_M,
    FRICTION_NATURAL,
    friction_regions,
    merge_rectangles,
    rect_m,
)
from lattice_planner.errors import Unavailable
from lattice_planner.grid import OCCUPIED, OccupancyGrid
from lattice_planner.maps.patch import (
    PatchShape,
    apply_shapes,
    changed_pixels,
    changed_window,
    grid_digest,
    same_frame,
)


class RevisionGap(Unavailable):
    """Updates were missed and no serve on the bus has the map to catch up from."""

    code = "revision_gap"


def shapes_of(update: P.MapUpdate) -> list[PatchShape]:
    """The patches of an update as the planner's shapes (checked again there)."""
    out = []
    for patch in update.patches:
        polygon = None if patch.polygon is None else tuple((p[0], p[1]) for p in patch.polygon)
        box = (
            None if patch.box is None else (patch.box[0], patch.box[1], patch.box[2], patch.box[3])
        )
        out.append(
            PatchShape(box_m=box, polygon_m=polygon, occupancy=patch.set, terrain=patch.terrain)
        )
    return out


def map_doc(grid: OccupancyGrid, *, robot: str, revision: int, base: str) -> P.MapDoc:
    """The wire form of a whole map."""
    return P.MapDoc(
        robot=robot,
        revision=revision,
        base=base,
        width=grid.width,
        height=grid.height,
        resolution_m=grid.resolution_m,
        origin_x_m=grid.origin_x_m,
        origin_y_m=grid.origin_y_m,
        occ_zlib=P.deflate(np.ascontiguousarray(grid.occ, dtype=np.uint8).tobytes()),
        terrain_zlib=P.deflate(np.ascontiguousarray(grid.terrain, dtype=np.uint8).tobytes()),
        source=str(grid.source),
    )


def fetch_maps(
    query_all: Callable[..., tuple[list[bytes], list[str]]],
    *,
    timeout_s: float,
    remote_only: bool = False,
    log: logging.Logger | None = None,
) -> list[P.MapDoc]:
    """The full maps the serves on the bus hold, asked with ``query_all`` (a Link's, which
    drops replies without a valid code under the bus key); invalid answers are skipped and,
    with ``log``, said."""
    raws, errors = query_all(
        P.ALL_MAPS, P.MapRequest(), timeout_s=timeout_s, remote_only=remote_only
    )
    docs = []
    for raw in raws:
        try:
            docs.append(P.decode(raw, P.MapDoc))
        except P.ProtocolError as exc:
            if log is not None:
                log.warning("a serve answered the map query with an invalid map: %s", exc)
    for err in errors if log is not None else ():
        log.warning("a map query was not answered: %s", err)
    return docs


def grid_of(doc: P.MapDoc, *, like: OccupancyGrid | None = None) -> OccupancyGrid:
    """The grid of a map document; ``like``'s start, goal and slopes are kept (the document
    carries pixels only)."""
    occ_raw, terrain_raw = doc.pixels()
    shape = (doc.height, doc.width)
    occ = np.frombuffer(occ_raw, dtype=np.uint8).reshape(shape).copy()
    terrain = np.frombuffer(terrain_raw, dtype=np.uint8).reshape(shape).copy()
    fields = dict(
        occ=occ,
        terrain=terrain,
        resolution_m=doc.resolution_m,
        origin_x_m=doc.origin_x_m,
        origin_y_m=doc.origin_y_m,
        source=doc.source or f"map of {doc.robot} at revision {doc.revision}",
    )
    if like is not None:
        return dataclasses.replace(like, **fields)
    return OccupancyGrid(**fields)


@dataclass(frozen=True, eq=False)
class Taken:
    """What an update did to a keeper's map: ``before`` -> ``after`` (the same grid when the
    update was known already), the window of changed pixels, and the serve resynced from."""

    before: OccupancyGrid
    after: OccupancyGrid
    revision: int
    window: tuple[int, int, int, int] | None
    pixels: int
    resynced_from: str | None = None
    already: bool = False
    windows: tuple[tuple[int, int, int, int], ...] = ()  # per patch; () -> (window,)

    @property
    def edited(self) -> tuple[tuple[int, int, int, int], ...]:
        """The pixel windows a planner must recompute (one per patch, or the bounding one)."""
        if self.windows:
            return self.windows
        return () if self.window is None else (self.window,)


class MapKeeper:
    """One map at one revision, moved on by map updates (its reads are thread-safe; one caller
    at a time previews and commits).

    ``fetch()`` returns the full maps the serves on the bus hold (it is called only when
    updates were missed, and must not ask this keeper itself).
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        *,
        robot: str,
        fetch: Callable[[], Sequence[P.MapDoc]] | None = None,
    ) -> None:
        self.robot = robot
        self.base = grid_digest(grid)
        self._grid = grid
        self._revision = 0
        self._fetch = fetch
        self._lock = threading.Lock()

    @property
    def revision(self) -> int:
        with self._lock:
            return self._revision

    @property
    def grid(self) -> OccupancyGrid:
        with self._lock:
            return self._grid

    def doc(self) -> P.MapDoc:
        with self._lock:
            grid, revision = self._grid, self._revision
        return map_doc(grid, robot=self.robot, revision=revision, base=self.base)

    def preview(self, update: P.MapUpdate) -> Taken:
        """What :meth:`commit` would make of ``update`` (nothing is changed yet)."""
        with self._lock:
            grid, revision = self._grid, self._revision
        if update.revision <= revision:
            return Taken(grid, grid, revision, None, 0, already=True)
        source = None
        if update.revision > revision + 1:
            doc, grid_now = self._newest(update.revision - 1)
            revision, source = doc.revision, doc.robot
        else:
            grid_now = grid
        windows: tuple[tuple[int, int, int, int], ...] = ()
        if revision >= update.revision:
            after = grid_now
        else:
            edit = apply_shapes(grid_now, shapes_of(update))
            after, revision = edit.grid, update.revision
            windows = edit.windows if source is None else ()
        return Taken(
            grid,
            after,
            revision,
            changed_window(grid, after),
            changed_pixels(grid, after),
            resynced_from=source,
            windows=windows,
        )

    def commit(self, taken: Taken) -> None:
        """Make a previewed update the current map (the caller has applied it elsewhere too)."""
        with self._lock:
            if taken.before is not self._grid:
                raise RuntimeError("the map changed between preview and commit")
            self._grid = taken.after
            self._revision = taken.revision

    def catch_up(self) -> Taken | None:
        """Fetch the newest full map of the base from the bus if one is ahead (start-up)."""
        with self._lock:
            grid, revision = self._grid, self._revision
        try:
            found = self._newest(revision + 1)
        except RevisionGap:
            return None
        doc, after = found
        return Taken(
            grid,
            after,
            doc.revision,
            changed_window(grid, after),
            changed_pixels(grid, after),
            resynced_from=doc.robot,
        )

    def _newest(self, need: int) -> tuple[P.MapDoc, OccupancyGrid]:
        """The full map with the highest revision >= ``need`` of this base on the bus."""
        docs = list(self._fetch()) if self._fetch is not None else []
        usable = [d for d in docs if d.base == self.base and d.revision >= need]
        if not usable:
            have = ", ".join(f"{d.robot} at {d.revision}" for d in docs) or "none answered"
            raise RevisionGap(
                f"{self.robot} missed map revisions: it needs revision {need} or later of base "
                f"{self.base}, and no serve on the bus has it ({have})"
            )
        best = max(usable, key=lambda d: d.revision)
        grid = grid_of(best, like=self._grid)
        if not same_frame(grid, self._grid):
            raise RevisionGap(f"the map of {best.robot} has another frame than {self.robot}'s")
        return best, grid


# --------------------------------------------------------------------------- the sim's world


def _box(grid: OccupancyGrid, rect: tuple[int, int, int, int], height_m: float) -> P.WorldBox:
    x0, y0, x1, y1 = rect_m(grid, rect)
    return P.WorldBox(x_min_m=x0, y_min_m=y0, x_max_m=x1, y_max_m=y1, height_m=height_m)


@dataclass(frozen=True, eq=False)
class WorldChange:
    """What a simulator must change for a new revision: boxes to remove and to add, and the
    friction regions (all of them) when they changed (None: unchanged)."""

    revision: int
    remove: tuple[P.WorldBox, ...]
    add: tuple[P.WorldBox, ...]
    regions: tuple[P.WorldRegion, ...] | None
    taken: Taken


class WorldTracker:
    """The obstacle boxes and friction regions of a simulated world, following map revisions.

    Built from the grid and the :class:`protocol.WorldSpec` the world was made of; each
    update gives a :class:`WorldChange` (boxes are the merged rectangles of the occupied
    pixels, so an unchanged part of the map keeps its bodies).
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        spec: P.WorldSpec,
        *,
        robot: str,
        fetch: Callable[[], Sequence[P.MapDoc]] | None = None,
    ) -> None:
        self.keeper = MapKeeper(grid, robot=robot, fetch=fetch)
        self.box_height_m = spec.boxes[0].height_m if spec.boxes else BOX_HEIGHT_M
        self.friction_natural = next(
            (r.friction for r in spec.regions if r.terrain == "natural"), FRICTION_NATURAL
        )
        self._rects = self._rectangles(grid)

    @staticmethod
    def _rectangles(grid: OccupancyGrid) -> dict[tuple[int, int, int, int], None]:
        return dict.fromkeys(merge_rectangles(grid.occ == OCCUPIED))

    def change_for(self, update: P.MapUpdate) -> WorldChange:
        """The change ``update`` asks of the world (call :meth:`commit` once it is built)."""
        return self._change(self.keeper.preview(update))

    def catch_up(self) -> WorldChange | None:
        """At start-up: the change to the newest map a serve holds, if it is ahead."""
        taken = self.keeper.catch_up()
        return None if taken is None else self._change(taken)

    def _change(self, taken: Taken) -> WorldChange:
        if taken.window is None:
            return WorldChange(taken.revision, (), (), None, taken)
        rects = self._rectangles(taken.after)
        grid = taken.after
        remove = tuple(_box(grid, r, self.box_height_m) for r in self._rects if r not in rects)
        add = tuple(_box(grid, r, self.box_height_m) for r in rects if r not in self._rects)
        regions = None
        if not np.array_equal(taken.before.terrain, taken.after.terrain):
            regions = self.regions_of(grid)
        return WorldChange(taken.revision, remove, add, regions, taken)

    def commit(self, change: WorldChange) -> None:
        self.keeper.commit(change.taken)
        if change.taken.window is not None:
            self._rects = self._rectangles(change.taken.after)

    def regions_of(self, grid: OccupancyGrid) -> tuple[P.WorldRegion, ...]:
        return friction_regions(grid, self.friction_natural)
