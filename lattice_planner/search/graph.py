"""The search graph: free cells numbered 0..K-1, their legal moves, and orientation classes.

A state of the spec is a cell and one of 12 limb orders. Free space and costs
never depend on the limb order, and a goal asks at most which limb is up, so a
search only has to track what the goal can see (``OrientationClasses``):

* no up limb asked: nothing (1 class per cell);
* an up limb L asked: the slot of L in (A, B, C, U) (4 classes; goal class 3);
* ``full``: the limb order itself (12 classes), the spec's state space as is.

Every move acts on the limb order by a fixed permutation of slots, so each
quotient is exact: optimal costs are the same in all three (tests check it).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from lattice_planner.costs import CRAWL, PIVOT, TUMBLE, MoveCosts
from lattice_planner.freespace import FreeSpace
from lattice_planner.lattice import (
    CRAWL_VECTORS,
    ORIENTATION_INDEX,
    ORIENTATIONS,
    SQRT3,
    Cell,
    Crawl,
    Move,
    Pivot,
    State,
    Tumble,
    crawl,
    crawl_sweep,
    pivot,
    tumble,
    tumble_neighbour,
)

#: Move codes: 0-2 tumble over edge k, 3 pivot +1, 4 pivot -1, 5-10 crawl along CRAWL_VECTORS[j].
N_CODES = 11
PIVOT_CODES = (3, 4)
CRAWL_CODES = tuple(range(5, 11))
KIND_OF_CODE = (TUMBLE,) * 3 + (PIVOT,) * 2 + (CRAWL,) * 6
KIND_CODES = {"tumble": (0, 1, 2), "pivot": PIVOT_CODES, "crawl": CRAWL_CODES}


def move_of_code(code: int, cell: Cell) -> Move:
    """The move with this code, taken from ``cell``."""
    if code < 3:
        return Tumble(code)
    if code < 5:
        return Pivot(1 if code == 3 else -1)
    dm, dn = CRAWL_VECTORS[code - 5]
    return Crawl((cell[0] + dm, cell[1] + dn, cell[2]))


def _apply_code(state: State, code: int) -> State:
    if code < 3:
        return tumble(state, code)
    if code < 5:
        return pivot(state, 1 if code == 3 else -1)
    return crawl(state, move_of_code(code, state.cell).to)  # type: ignore[union-attr]


def _slot_permutations() -> list[tuple[int, ...]]:
    """perm[p * 11 + code][i] = slot that the limb at slot i moves to."""
    perms = []
    for p in (0, 1):
        for code in range(N_CODES):
            before = State(0, 0, p, ORIENTATIONS[0])
            after = _apply_code(before, code)
            perms.append(tuple(after.limbs.index(limb) for limb in before.limbs))
    return perms


@dataclass(frozen=True, eq=False)
class OrientationClasses:
    """How much of the limb order a search tracks; ``table[p * 11 + code][c]`` is the next class."""

    size: int
    table: np.ndarray  # int64 [22, size]
    goal_up: int | None

    @classmethod
    def for_goal(cls, goal_up: int | None, *, full: bool = False) -> OrientationClasses:
        return _classes_for(goal_up, bool(full))

    @classmethod
    def _build(cls, goal_up: int | None, full: bool) -> OrientationClasses:
        perms = _slot_permutations()
        if full:
            rows = []
            for p in (0, 1):
                for code in range(N_CODES):
                    rows.append(
                        [
                            ORIENTATION_INDEX[_apply_code(State(0, 0, p, o), code).limbs]
                            for o in ORIENTATIONS
                        ]
                    )
            return cls(12, np.asarray(rows, dtype=np.int64), goal_up)
        if goal_up is None:
            return cls(1, np.zeros((2 * N_CODES, 1), dtype=np.int64), None)
        return cls(4, np.asarray(perms, dtype=np.int64), goal_up)

    def of(self, state: State) -> int:
        if self.size == 12:
            return ORIENTATION_INDEX[state.limbs]
        if self.size == 4:
            return state.limbs.index(self.goal_up)  # type: ignore[arg-type]
        return 0

    def goal_classes(self) -> tuple[int, ...]:
        if self.goal_up is None:
            return tuple(range(self.size))
        if self.size == 12:
            return tuple(i for i, o in enumerate(ORIENTATIONS) if o[3] == self.goal_up)
        return (3,)


@functools.lru_cache(maxsize=16)
def _classes_for(goal_up: int | None, full: bool) -> OrientationClasses:
    """The classes of a goal, built once (their tables are read, never written)."""
    classes = OrientationClasses._build(goal_up, full)
    classes.table.setflags(write=False)
    return classes


@dataclass(frozen=True, eq=False)
class CellEdges:
    """The moves of one move set between free cells (CSR by source cell) and their costs."""

    indptr: np.ndarray  # int64 [K + 1]
    target: np.ndarray  # int64 [E] target cell id
    code: np.ndarray  # int64 [E] move code
    trans_id: np.ndarray  # int64 [E] p * 11 + code of the source cell
    weight: np.ndarray  # float [E] cost of the move in the objective


@dataclass(frozen=True, eq=False)
class CellGraph:
    """Free cells numbered in box order, and where each move code leads (-1: not allowed)."""

    space: FreeSpace
    cells: np.ndarray  # int64 [K, 3] absolute (m, n, p)
    cell_id: np.ndarray  # int32 [M, N, 2] id of each free cell, -1 elsewhere
    targets: np.ndarray  # int32 [K, 11] target cell id of each move code
    sweeps: np.ndarray  # int32 [K, 6] id of the cell each crawl sweeps (-1: blocked)
    terrain: np.ndarray  # int64 [K]

    @property
    def n_cells(self) -> int:
        return int(len(self.cells))

    @classmethod
    def build(cls, space: FreeSpace) -> CellGraph:
        idx = np.argwhere(space.free)
        cell_id = np.full(space.free.shape, -1, dtype=np.int32)
        cell_id[idx[:, 0], idx[:, 1], idx[:, 2]] = np.arange(len(idx), dtype=np.int32)
        targets, sweeps = move_table(cell_id, space.pivot_ok, 0, space.free.shape[0] - 1)
        return cls(
            space=space,
            cells=_absolute(idx, space),
            cell_id=cell_id,
            targets=targets,
            sweeps=sweeps,
            terrain=space.terrain[idx[:, 0], idx[:, 1], idx[:, 2]].astype(np.int64),
        )

    def id_of(self, cell: Cell) -> int:
        """Id of a free cell, or -1."""
        m, n, p = cell
        i, j = m - self.space.m0, n - self.space.n0
        M, N, _ = self.cell_id.shape
        if 0 <= i < M and 0 <= j < N and p in (0, 1):
            return int(self.cell_id[i, j, p])
        return -1

    def edges(
        self,
        kinds: tuple[str, ...],
        costs: MoveCosts,
        *,
        track_limbs: bool,
        sources: slice | None = None,
    ) -> CellEdges:
        """CSR of the allowed moves and their costs (of the cells ``sources`` only, if given:
        then ``indptr`` starts at 0 for the first of them).

        Without ``track_limbs`` (a search that ignores the limb order) pivots are
        dropped, and so is every crawl that costs at least the two tumbles through
        the cell it sweeps (those tumbles are always allowed with it): lossless.
        """
        rows = sources if sources is not None else slice(0, self.n_cells)
        codes = [c for kind in kinds for c in KIND_CODES[kind] if track_limbs or kind != "pivot"]
        codes.sort()
        sub = self.targets[rows][:, codes]  # a copy (fancy indexing)
        slope = None
        if self.space.ground is not None and costs.slope is not None:
            slope = self._slope_factors(sub, rows, codes, costs)  # refuses too steep moves
        if not track_limbs and "tumble" in kinds and "crawl" in kinds and slope is None:
            col = [codes.index(c) for c in CRAWL_CODES]
            tumble_c = costs.table[:, TUMBLE]
            crawl_c = costs.table[:, CRAWL]
            if not self.terrain.any():  # one terrain class: one decision for all crawls
                if crawl_c[0] >= 2 * tumble_c[0]:
                    sub[:, col] = -1
            else:
                to = sub[:, col]
                ok = to >= 0
                t_to = self.terrain[np.where(ok, to, 0)]
                swept = self.sweeps[rows]
                two_tumbles = tumble_c[self.terrain[np.where(ok, swept, 0)]] + tumble_c[t_to]
                sub[:, col] = np.where(ok & (crawl_c[t_to] < two_tumbles), to, -1)
        mask = sub >= 0
        target = sub[mask].astype(np.int64)  # row-major: grouped by source cell
        code = np.broadcast_to(np.asarray(codes, dtype=np.int64), sub.shape)[mask]
        kind = np.asarray(KIND_OF_CODE, dtype=np.int64)[code]
        if self.terrain.any():
            weight = costs.table[self.terrain[target], kind]
        else:
            weight = costs.table[0, kind]
        if slope is not None:
            weight = weight * slope[mask]
        counts = mask.sum(axis=1)
        indptr = np.zeros(len(sub) + 1, dtype=np.int64)
        np.cumsum(counts, out=indptr[1:])
        trans_id = np.repeat(self.cells[rows, 2] * N_CODES, counts) + code
        return CellEdges(indptr=indptr, target=target, code=code, trans_id=trans_id, weight=weight)

    def _slope_factors(
        self, sub: np.ndarray, rows: slice, codes: list[int], costs: MoveCosts
    ) -> np.ndarray:
        """The slope factor of each move of ``sub`` [R, C] (target ids); moves steeper than
        their kind's limit are set to -1 in ``sub``."""
        assert costs.slope is not None
        src = np.broadcast_to(self.cells[rows][:, None, :], sub.shape + (3,))
        dst = self.cells[np.where(sub >= 0, sub, 0)]
        kind = np.broadcast_to(np.asarray(KIND_OF_CODE, dtype=np.int64)[codes], sub.shape)
        grade, tilt = move_grades(self.space, kind, src, dst)
        ok = costs.slope.allowed(kind, grade, tilt)
        sub[~ok] = -1
        return costs.slope.factor(kind, grade)


def move_grades(
    space: FreeSpace, kind: np.ndarray, src: np.ndarray, dst: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(grade, tilt) in radians of moves of ``kind`` from cells ``src`` to ``dst`` (absolute
    (m, n, p) in the last axis): see lattice_planner.costs.SlopeModel."""
    ground = space.ground
    assert ground is not None
    hs, ts, _ = ground.at(src[..., 0] - space.m0, src[..., 1] - space.n0, src[..., 2])
    ht, tt, _ = ground.at(dst[..., 0] - space.m0, dst[..., 1] - space.n0, dst[..., 2])
    side = space.lattice.side_m
    run = np.where(kind == TUMBLE, side / SQRT3, side)
    grade = np.where(kind == PIVOT, ts, np.arctan2(ht - hs, run))
    return grade, np.maximum(ts, tt)


def _absolute(idx: np.ndarray, space: FreeSpace) -> np.ndarray:
    """Box indices [K, 3] (i, j, p) as absolute cells (m, n, p), int64."""
    cells = idx.astype(np.int64)
    cells[:, 0] += space.m0
    cells[:, 1] += space.n0
    return cells


def move_table(
    cell_id: np.ndarray, pivot_ok: np.ndarray, i_lo: int, i_hi: int
) -> tuple[np.ndarray, np.ndarray]:
    """(targets [K, 11], sweeps [K, 6]) of the free cells in box rows ``i_lo..i_hi``, in id order.

    ``cell_id`` numbers the free cells of the whole box (-1 elsewhere); a move's cells are
    at most one row away, so only rows ``i_lo - 1 .. i_hi + 1`` are read.
    """
    M, N, _ = cell_id.shape
    a, b = max(i_lo - 1, 0), min(i_hi + 2, M)
    # ids padded by 2 cells all round (-1), flattened: a neighbour is a constant offset away
    padded = np.full((b - a + 4, N + 4, 2), -1, dtype=np.int32)
    padded[2:-2, 2:-2] = cell_id[a:b]
    flat = padded.ravel()
    idx = np.argwhere(cell_id[i_lo : i_hi + 1] >= 0)
    i, j, p = idx.T
    ids = cell_id[i + i_lo, j, p]
    base = ((i + (i_lo - a) + 2) * (N + 4) + (j + 2)) * 2

    def offset(dm: int, dn: int, dp: int) -> int:
        return (dm * (N + 4) + dn) * 2 + dp

    targets = np.full((len(idx), N_CODES), -1, dtype=np.int32)
    sweeps = np.full((len(idx), len(CRAWL_VECTORS)), -1, dtype=np.int32)
    for par in (0, 1):
        sel = np.nonzero(p == par)[0]
        bb = base[sel]  # flat index of (m, n, 0) of each cell
        for k in range(3):
            tm, tn, tp = tumble_neighbour((0, 0, par), k)
            targets[sel, k] = flat[bb + offset(tm, tn, tp)]
        ok = pivot_ok[i[sel] + i_lo, j[sel], par]
        for code in PIVOT_CODES:
            targets[sel[ok], code] = ids[sel[ok]]
        for jj, (dm, dn) in enumerate(CRAWL_VECTORS):
            wm, wn, wp = crawl_sweep((0, 0, par), (dm, dn, par))
            to = flat[bb + offset(dm, dn, par)]
            swept = flat[bb + offset(wm, wn, wp)]
            sweeps[sel, jj] = swept
            targets[sel, 5 + jj] = np.where(swept >= 0, to, -1)
    return targets, sweeps
