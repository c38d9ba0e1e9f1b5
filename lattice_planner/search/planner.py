"""Optimal planning on the tumble lattice: the reusable :class:`Planner`.

Build a ``Planner`` once per (map, lattice, inflation, unknown policy, costs):
it computes free space and the move graph once and answers many queries.
A single query runs A* (:mod:`~lattice_planner.search.astar`: ``heapq`` over integer
states, precomputed move tables, the line-crossing heuristic of
:mod:`~lattice_planner.search.heuristic`); a far one on a large map hands over to the
goal's cost-to-go table (:mod:`~lattice_planner.search.table`: one compiled reverse
Dijkstra), and so does a query repeated to the same goal, move set and objective (the
executor replans after every move). See docs/planner_engine.md for the measured choice
of engine.
"""

from __future__ import annotations

import heapq
import math
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from lattice_planner.costs import (
    CRAWL,
    PIVOT,
    TUMBLE,
    CostRates,
    MoveCosts,
    PlannerConfig,
    check_escape_inflation,
    move_costs,
)
from lattice_planner.errors import (
    BadInput,
    GoalBlocked,
    OffMap,
    SearchCancelled,
    SearchTimeout,
    StartBlocked,
    Unreachable,
)
from lattice_planner.freespace import FreeSpace, compute_free_space
from lattice_planner.grid import TERRAIN_CLASSES, OccupancyGrid
from lattice_planner.lattice import (
    MOVE_KINDS,
    ORIENTATIONS,
    Crawl,
    Lattice,
    Move,
    State,
    apply,
    successors,
)
from lattice_planner.plan import (
    OBJECTIVES,
    Goal,
    MoveTerrain,
    Plan,
    SearchStats,
    parse_move_kinds,
)
from lattice_planner.search import heuristic
from lattice_planner.search.astar import astar
from lattice_planner.search.edit import Editable
from lattice_planner.search.graph import (
    KIND_OF_CODE,
    N_CODES,
    CellEdges,
    CellGraph,
    OrientationClasses,
    move_grades,
    move_of_code,
)
from lattice_planner.search.repair import ReverseLists
from lattice_planner.search.table import (
    CostToGo,
    EdgeLists,
    GraphKey,
    TableKey,
    build_cost_to_go,
    reverse_graph,
)

#: engine "auto": A* expansions before the compiled table takes over, or one per
#: AUTO_CELLS_PER_EXPANSION cells, whichever is more (see docs/planner_engine.md)
AUTO_MIN_EXPANSIONS = 2048
AUTO_CELLS_PER_EXPANSION = 32
TABLE_CACHE_SIZE = 8  # cost-to-go tables kept per planner (least recently used dropped)
SEEN_LIMIT = 4096  # queries remembered to spot a repeated goal
ENGINES = ("auto", "astar", "table")
#: states an escape from a blocked start may queue (the blocked margin round a robot is small)
ESCAPE_MAX_STATES = 20000
COST_COLUMN = {"tumble": TUMBLE, "pivot": PIVOT, "crawl": CRAWL}


@dataclass(frozen=True, eq=False)
class _Query:
    """One checked request: what the engines, the budget checks and the messages share."""

    start: State
    goal: Goal
    kinds: tuple[str, ...]
    objective: str
    classes: OrientationClasses
    start_cell: int
    goal_cell: int
    timeout_s: float | None
    cancel: Callable[[], bool] | None
    t0: float  # time.perf_counter() when the query came in

    @property
    def key(self) -> TableKey:
        return TableKey.of(self.goal_cell, self.kinds, self.objective, self.classes)

    @property
    def s0(self) -> int:
        """The start state's index: ``cell * C + class``."""
        return self.start_cell * self.classes.size + self.classes.of(self.start)


class _Found(NamedTuple):
    """An engine's answer: the path's move codes and how much it took."""

    codes: list[int]
    expansions: int
    generated: int
    expanded: list[int] | None  # state indices, for the heat map (when asked for)
    engine: str


@dataclass(frozen=True, eq=False)
class SearchResult:
    """A plan and how it was found; ``expansions`` counts expanded states per cell of the box."""

    plan: Plan
    engine: str
    expansions: np.ndarray | None = None  # int32 [M, N, 2] like FreeSpace.free, or None


class Planner(Editable):
    """Free space, move graph and cost tables of one map; answers :meth:`plan` queries.

    Not safe to share between threads (it caches tables); make one per thread.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        *,
        lattice: Lattice | None = None,
        inflation_m: float = 0.02,
        unknown_free: bool = False,
        rates: CostRates | None = None,
        full_state_space: bool = False,
        escape_inflation_m: float | None = None,
    ) -> None:
        """``escape_inflation_m``: a start cell that ``inflation_m`` blocks but this smaller
        inflation leaves free (the footprint itself is clear: the robot stands there) is
        planned out of, through such cells, by the cheapest moves (:meth:`search`); None keeps
        the spec's ``start_blocked``."""
        self.grid = grid
        self.lattice = lattice or Lattice()
        self.rates = rates or CostRates()
        self.full_state_space = bool(full_state_space)
        self.unknown_free = bool(unknown_free)
        self.escape_inflation_m = check_escape_inflation(
            escape_inflation_m, inflation_m, where="escape_inflation_m"
        )
        self._escape_space: FreeSpace | None = None
        self.space: FreeSpace = compute_free_space(
            grid, self.lattice, inflation_m=inflation_m, unknown_free=unknown_free
        )
        self.graph = CellGraph.build(self.space)
        self._costs = {
            obj: move_costs(self.rates, side_m=self.lattice.side_m, objective=obj)
            for obj in OBJECTIVES
        }
        self._edges: dict[GraphKey, tuple[CellEdges, EdgeLists]] = {}
        self._reverse: dict[GraphKey, object] = {}  # the reversed state graphs (csr_matrix)
        self._tables: OrderedDict[TableKey, CostToGo] = OrderedDict()
        self._seen: set[TableKey] = set()
        self._reverse_lists: dict[GraphKey, ReverseLists] = {}
        self._edge_shift: dict[GraphKey, int] = {}  # of the last edit: tail edges moved by this
        #: the revision of the map the planner holds (its plans carry it; see :meth:`edit`)
        self.map_revision = 0

    @classmethod
    def from_config(
        cls,
        grid: OccupancyGrid,
        config: PlannerConfig,
        *,
        unknown_free: bool = False,
        full_state_space: bool = False,
    ) -> Planner:
        return cls(
            grid,
            lattice=config.lattice,
            inflation_m=config.inflation_m,
            unknown_free=unknown_free,
            rates=config.rates,
            full_state_space=full_state_space,
            escape_inflation_m=config.escape_inflation_m,
        )

    def move_costs(self, objective: str) -> MoveCosts:
        """The cost table of one objective (energy J, time s, moves) on this planner's lattice."""
        return self._costs[self._objective(objective)]

    # ------------------------------------------------------------------ public queries

    def plan(
        self,
        start: State,
        goal: Goal,
        *,
        moves: tuple[str, ...] | str = MOVE_KINDS,
        objective: str = "energy",
        timeout_s: float | None = None,
        cancel: Callable[[], bool] | None = None,
    ) -> Plan:
        """An optimal plan from ``start`` to the cell holding ``goal``; raises a NoPlan error."""
        return self.search(
            start, goal, moves=moves, objective=objective, timeout_s=timeout_s, cancel=cancel
        ).plan

    def search(
        self,
        start: State,
        goal: Goal,
        *,
        moves: tuple[str, ...] | str = MOVE_KINDS,
        objective: str = "energy",
        timeout_s: float | None = None,
        cancel: Callable[[], bool] | None = None,
        record_expansions: bool = False,
        engine: str = "auto",
    ) -> SearchResult:
        """Like :meth:`plan`, with the engine used and, on request, per-cell expansion counts.

        ``engine``: ``astar`` (heapq A* to the end); ``table`` (build or reuse the goal's
        cost-to-go table, one compiled Dijkstra); ``auto``: the table when this goal, move
        set and objective were asked before, else A*, which hands over to the table when a
        query ignoring limbs runs past ``max(2048, cells / 32)`` expansions (a far query on
        a large map). ``record_expansions`` runs A* to the end and returns its heat map.
        The time budget and ``cancel`` are checked every 4096 A* expansions and before
        the compiled step, which itself is not interrupted.
        """
        if self._escapes(start):
            return self._search_escape(
                start, goal, moves, objective, timeout_s, cancel=cancel, engine=engine
            )
        q = self._request(
            start, goal, moves, objective, timeout_s, engine, cancel=cancel, t0=time.perf_counter()
        )
        asked_before = self._remember(q.key)
        edges, lists = self._edges_for(q.kinds, q.objective, q.classes)
        found = None
        if engine == "astar" or (engine == "auto" and not asked_before):
            found = self._search_astar(q, lists, auto=engine == "auto", record=record_expansions)
        if found is None:
            found = self._search_table(q, edges, lists, record=record_expansions)
        stats = self._stats(q, found.expansions, found.generated)
        plan = self._make_plan(start, found.codes, objective, stats)
        heat = None
        if record_expansions and found.expanded is not None:
            heat = self._heat_map(found.expanded, q.classes.size)
        return SearchResult(plan=plan, engine=found.engine, expansions=heat)

    def cost_to_go(
        self, goal: Goal, *, moves: tuple[str, ...] | str = MOVE_KINDS, objective: str = "energy"
    ) -> CostToGo:
        """Build (or reuse) the goal's table; later :meth:`plan` calls to that goal use it."""
        kinds = parse_move_kinds(moves)
        classes = OrientationClasses.for_goal(goal.up_limb, full=self.full_state_space)
        goal_cell = self._goal_cell(goal)
        edges, _ = self._edges_for(kinds, self._objective(objective), classes)
        return self._table(TableKey.of(goal_cell, kinds, objective, classes), edges, classes)

    def next_move(
        self,
        state: State,
        goal: Goal,
        *,
        moves: tuple[str, ...] | str = MOVE_KINDS,
        objective: str = "energy",
    ) -> Move | None:
        """The first move of an optimal plan from ``state`` (None: already at the goal).

        One lookup in the goal's cached cost-to-go table (built on first use): the
        closed-loop executor's replan after every observed move.
        """
        q = self._request(state, goal, moves, objective, None, "table")
        table = self.cost_to_go(goal, moves=q.kinds, objective=objective)
        _, lists = self._edges_for(q.kinds, objective, q.classes)
        s = q.s0
        if not math.isfinite(table.cost(s)):
            raise Unreachable(self._unreachable_message(q))
        if table.is_goal(s):
            return None
        code, _ = table.step(s, lists)
        return move_of_code(code, state.cell)

    def validate(self, plan: Plan) -> None:
        """Raise BadInput naming the first move of ``plan`` that is illegal or leaves free space."""
        for i, (state, move) in enumerate(zip(plan.states, plan.moves, strict=False)):
            if not self.space.is_free(state.cell):
                raise BadInput(f"plan state {i} is in blocked cell {state.cell}")
            if apply(state, move) != plan.states[i + 1]:
                raise BadInput(f"plan move {i} ({move.to_json()}) does not lead to state {i + 1}")
            if not self.space.allows(state, move):
                raise BadInput(
                    f"plan move {i} ({move.to_json()}) from {state.cell} leaves free space"
                )

    def _reverse_graph(self, key: GraphKey, edges: CellEdges, classes: OrientationClasses):
        if key not in self._reverse:
            self._reverse[key] = reverse_graph(edges, classes, n_cells=self.graph.n_cells)
        return self._reverse[key]

    def _reverse_lists_of(self, key: GraphKey, reverse) -> ReverseLists:
        if key not in self._reverse_lists:
            self._reverse_lists[key] = ReverseLists.of(reverse)
        return self._reverse_lists[key]

    # ------------------------------------------------------------------ escape from the margin

    def _escapes(self, start: State) -> bool:
        """Whether ``start`` stands in a blocked cell that :meth:`_search_escape` plans out of."""
        if self.escape_inflation_m is None or not isinstance(start, State):
            return False
        return self.graph.id_of(start.cell) < 0 and self.grid.contains(
            *self.lattice.centroid(start.cell)
        )

    def escape_space(self) -> FreeSpace:
        """Free space at the escape inflation (computed on first use)."""
        if self._escape_space is None:
            assert self.escape_inflation_m is not None
            self._escape_space = compute_free_space(
                self.grid,
                self.lattice,
                inflation_m=self.escape_inflation_m,
                unknown_free=self.unknown_free,
            )
        return self._escape_space

    def _search_escape(
        self, start: State, goal: Goal, moves, objective: str, timeout_s, *, cancel, engine: str
    ) -> SearchResult:
        """The cheapest plan that leaves the blocked start cell through cells free at the
        escape inflation, then goes on in free space (an optimal plan from where it enters)."""
        t0 = time.perf_counter()
        kinds = parse_move_kinds(moves)
        self._objective(objective)
        margin = self.escape_space()
        cx, cy = self.lattice.centroid(start.cell)
        if not margin.is_free(start.cell):
            raise StartBlocked(
                f"start cell {list(start.cell)} (centroid {cx:.3f}, {cy:.3f}) is blocked: the "
                f"footprint itself comes within {margin.inflation_m:g} m of an obstacle, unknown "
                f"space or the map edge"
            )
        self._goal_cell(goal)
        prefix, entry = self._leave_margin(start, goal, kinds, objective, margin)
        left = None if timeout_s is None else max(0.01, timeout_s - (time.perf_counter() - t0))
        rest = self.search(
            entry,
            goal,
            moves=kinds,
            objective=objective,
            timeout_s=left,
            cancel=cancel,
            engine=engine,
        )
        return SearchResult(plan=self._prepend(start, prefix, rest.plan), engine=rest.engine)

    def _leave_margin(
        self, start: State, goal: Goal, kinds: tuple[str, ...], objective: str, margin: FreeSpace
    ) -> tuple[tuple[Move, ...], State]:
        """Dijkstra over the blocked cells that ``margin`` leaves free, from ``start``, to the
        entry into free space with the least escape cost + cost to go (the goal's table)."""
        costs = self._costs[objective]
        table = self.cost_to_go(goal, moves=kinds, objective=objective)
        classes = OrientationClasses.for_goal(goal.up_limb, full=self.full_state_space)
        heap: list[tuple[float, int, State, tuple[Move, ...]]] = [(0.0, 0, start, ())]
        seen = {start: 0.0}
        best: tuple[float, tuple[Move, ...], State] | None = None
        pushed = 0
        while heap and pushed < ESCAPE_MAX_STATES:
            g, _, state, path = heapq.heappop(heap)
            if best is not None and g >= best[0]:
                break
            for move, nxt in successors(state, kinds):
                if not margin.allows(state, move):
                    continue
                cost = g + costs.cost(COST_COLUMN[move.type], margin.terrain_of(nxt.cell))
                cid = self.graph.id_of(nxt.cell)
                if cid >= 0:
                    total = cost + table.cost(cid * classes.size + classes.of(nxt))
                    if math.isfinite(total) and (best is None or total < best[0]):
                        best = (total, (*path, move), nxt)
                elif cost < seen.get(nxt, math.inf):
                    seen[nxt] = cost
                    pushed += 1
                    heapq.heappush(heap, (cost, pushed, nxt, (*path, move)))
        if best is None:
            raise Unreachable(
                f"no way out of the blocked start cell {list(start.cell)} into free space that "
                f"leads to the goal (moves {','.join(kinds)})"
            )
        return best[1], best[2]

    def _prepend(self, start: State, prefix: tuple[Move, ...], rest: Plan) -> Plan:
        """The escape moves from ``start`` followed by ``rest`` (costs by the cost model)."""
        states = [start]
        for move in prefix:
            states.append(apply(states[-1], move))
        kinds = np.asarray([COST_COLUMN[m.type] for m in prefix], dtype=np.int64)
        after = np.asarray([s.cell for s in states[1:]], dtype=np.int64).reshape(-1, 3)
        energy, times, ground = self._move_costs([s.cell for s in states], kinds, after)
        return Plan(
            lattice=rest.lattice,
            objective=rest.objective,
            states=(*states, *rest.states[1:]),
            moves=(*prefix, *rest.moves),
            energy_j=float(energy.sum()) + rest.energy_j,
            time_s=float(times.sum()) + rest.time_s,
            stats=replace(rest.stats, escape_moves=len(prefix)),
            map_revision=rest.map_revision,
            ground=(ground + rest.ground) if rest.ground else (),
        )

    # ------------------------------------------------------------------ request checks

    @staticmethod
    def _objective(objective: str) -> str:
        if objective not in OBJECTIVES:
            raise BadInput(f"objective must be one of {', '.join(OBJECTIVES)}, got {objective!r}")
        return objective

    def _goal_cell(self, goal: Goal) -> int:
        if not isinstance(goal, Goal):
            raise BadInput(f"goal must be a Goal, got {goal!r}")
        if not self.grid.contains(goal.x_m, goal.y_m):
            raise OffMap(f"goal ({goal.x_m:g}, {goal.y_m:g}) is off the map {self._bounds_text()}")
        cell = self.lattice.cell_at(goal.x_m, goal.y_m)
        cid = self.graph.id_of(cell)
        if cid < 0:
            raise GoalBlocked(
                f"goal cell {list(cell)} at ({goal.x_m:g}, {goal.y_m:g}) is blocked "
                f"{self._blocked_why()}"
            )
        return cid

    def _request(
        self,
        start: State,
        goal: Goal,
        moves,
        objective: str,
        timeout_s,
        engine: str,
        *,
        cancel: Callable[[], bool] | None = None,
        t0: float | None = None,
    ) -> _Query:
        """The checked query; the first thing wrong with it raises (BadInput or NoPlan)."""
        kinds = parse_move_kinds(moves)
        self._objective(objective)
        if engine not in ENGINES:
            raise BadInput(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
        if timeout_s is not None and (
            isinstance(timeout_s, bool)
            or not isinstance(timeout_s, (int, float))
            or not timeout_s > 0
            or not math.isfinite(timeout_s)
        ):
            raise BadInput(f"timeout must be a finite number of seconds > 0, got {timeout_s!r}")
        if not isinstance(start, State):
            raise BadInput(f"start must be a State, got {start!r}")
        cx, cy = self.lattice.centroid(start.cell)
        start_text = f"start cell {list(start.cell)} (centroid {cx:.3f}, {cy:.3f})"
        if not self.grid.contains(cx, cy):
            raise OffMap(f"{start_text} is off the map {self._bounds_text()}")
        goal_cell = self._goal_cell(goal)
        start_cell = self.graph.id_of(start.cell)
        if start_cell < 0:
            raise StartBlocked(f"{start_text} is blocked {self._blocked_why()}")
        return _Query(
            start=start,
            goal=goal,
            kinds=kinds,
            objective=objective,
            classes=OrientationClasses.for_goal(goal.up_limb, full=self.full_state_space),
            start_cell=start_cell,
            goal_cell=goal_cell,
            timeout_s=timeout_s,
            cancel=cancel,
            t0=time.perf_counter() if t0 is None else t0,
        )

    def _bounds_text(self) -> str:
        x0, y0, x1, y1 = self.grid.bounds_m
        return f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] m"

    def _blocked_why(self) -> str:
        return (
            f"(an obstacle, unknown space or the map edge within the inflation "
            f"{self.space.inflation_m:g} m)"
        )

    def _unreachable_message(self, q: _Query) -> str:
        up = "" if q.goal.up_limb is None else f" with limb {q.goal.up_limb} up"
        return (
            f"no path from {list(q.start.as_tuple())} to the cell of "
            f"({q.goal.x_m:g}, {q.goal.y_m:g}){up} with moves {','.join(q.kinds)}"
        )

    # ------------------------------------------------------------------ engines

    def _remember(self, key: TableKey) -> bool:
        """Whether this goal, move set and objective were asked before (then remember it)."""
        asked = key in self._tables or key in self._seen
        if len(self._seen) >= SEEN_LIMIT:
            self._seen.clear()
        self._seen.add(key)
        return asked

    def _search_astar(
        self, q: _Query, lists: EdgeLists, *, auto: bool, record: bool
    ) -> _Found | None:
        """A*'s answer, or None when ``auto`` hands a far query over to the table."""
        C = q.classes.size
        hcell = self._heuristic(q)
        if not math.isfinite(hcell[q.start_cell]):
            raise Unreachable(
                self._unreachable_message(q) + " (not even ignoring limbs)",
                stats=self._stats(q, 0, 0),
            )
        # auto: a far query on a large map is cheaper as one compiled Dijkstra (the table)
        cap = None
        if auto and C == 1 and not record:
            cap = max(AUTO_MIN_EXPANSIONS, self.graph.n_cells // AUTO_CELLS_PER_EXPANSION)
        run = astar(
            lists,
            C,
            q.s0,
            [q.goal_cell * C + c for c in q.classes.goal_classes()],
            hcell,
            n_states=self.graph.n_cells * C,
            cap=cap,
            record=record,
            check=lambda n_exp, n_gen: self._check_budget(q, n_exp, n_gen),
        )
        if run.status == "exhausted":
            self._check_budget(q, run.expansions, run.generated, timeout=False)
            raise Unreachable(
                self._unreachable_message(q) + f" ({run.expansions} states explored)",
                stats=self._stats(q, run.expansions, run.generated),
            )
        if run.status == "capped":
            self._check_budget(q, run.expansions, run.generated)
            return None
        return _Found(run.codes, run.expansions, run.generated, run.expanded, "astar")

    def _search_table(
        self, q: _Query, edges: CellEdges, lists: EdgeLists, *, record: bool
    ) -> _Found:
        """The answer of the goal's cost-to-go table (built first if need be)."""
        table = self._table(q.key, edges, q.classes)
        if not math.isfinite(table.cost(q.s0)):
            raise Unreachable(self._unreachable_message(q), stats=self._stats(q, 0, 0))
        codes = table.descend(q.s0, lists)
        expanded = lists.states_along(q.s0, codes, q.classes.size) if record else None
        return _Found(codes, int(np.isfinite(table.dist).sum()), 0, expanded, "table")

    def _edges_for(self, kinds, objective, classes) -> tuple[CellEdges, EdgeLists]:
        key = GraphKey(kinds, objective, classes.size)
        if key not in self._edges:
            edges = self.graph.edges(kinds, self._costs[objective], track_limbs=classes.size > 1)
            self._edges[key] = (edges, EdgeLists.of(edges, classes))
        return self._edges[key]

    def _table(self, key: TableKey, edges: CellEdges, classes: OrientationClasses) -> CostToGo:
        if key in self._tables:
            self._tables.move_to_end(key)
        else:
            reverse = self._reverse_graph(key.graph, edges, classes)
            self._tables[key] = build_cost_to_go(reverse, classes, goal_cell=key.goal_cell)
            while len(self._tables) > TABLE_CACHE_SIZE:
                self._tables.popitem(last=False)
        return self._tables[key]

    def _heuristic(self, q: _Query) -> Sequence[float]:
        """Per-cell lower bound of the cost to go (:mod:`~lattice_planner.search.heuristic`).

        Without orientation classes: the line-crossing distance times the cheapest cost
        per line. With them: the exact cost to go of the cell graph that ignores limbs
        (one compiled Dijkstra, cached), which is admissible and consistent for every class.
        """
        if q.classes.size > 1:
            cell_classes = OrientationClasses.for_goal(None)
            edges, _ = self._edges_for(q.kinds, q.objective, cell_classes)
            key = TableKey.of(q.goal_cell, q.kinds, q.objective, cell_classes)
            return heuristic.from_table(self._table(key, edges, cell_classes))
        unit = heuristic.cost_per_line(self._costs[q.objective], q.kinds)
        return heuristic.line_crossing(self.graph.cells, q.goal_cell, unit)

    def _check_budget(self, q: _Query, n_exp: int, n_gen: int, *, timeout: bool = True) -> None:
        """Raise when the query was cancelled or (``timeout``) its time budget is spent."""
        if q.cancel is not None and q.cancel():
            raise SearchCancelled(
                f"search cancelled after {n_exp} expansions", stats=self._stats(q, n_exp, n_gen)
            )
        if timeout and q.timeout_s is not None and time.perf_counter() > q.t0 + q.timeout_s:
            raise SearchTimeout(
                f"no plan within the time budget of {q.timeout_s:g} s ({n_exp} expansions)",
                stats=self._stats(q, n_exp, n_gen),
            )

    # ------------------------------------------------------------------ results

    def _stats(self, q: _Query, n_exp: int, n_gen: int) -> SearchStats:
        return SearchStats(
            expansions=n_exp,
            generated=n_gen,
            seconds=time.perf_counter() - q.t0,
            free_space_seconds=self.space.seconds,
            states=self.graph.n_cells * q.classes.size,
        )

    def _heat_map(self, expanded: list[int], C: int) -> np.ndarray:
        """Expanded states per free cell, int32 [M, N, 2] like ``FreeSpace.free``."""
        per_cell = np.bincount(
            np.asarray(expanded, dtype=np.int64) // C, minlength=self.graph.n_cells
        )
        heat = np.zeros(self.space.free.shape, dtype=np.int32)
        heat[self.space.free] = per_cell
        return heat

    def _make_plan(
        self, start: State, codes: list[int], objective: str, stats: SearchStats
    ) -> Plan:
        """The plan of a path of move codes from ``start``: states, moves and costs (the cost
        of a move is that of the terrain of the cell it ends in, summed in path order)."""
        states = [start]
        moves: list[Move] = []
        m, n, p = start.cell
        limbs = start.limbs
        along: list[int] = []  # m, n, p of each state after the start
        for cd in codes:
            dm, dn, dp, order, move = _STEPS[p][cd]
            if move is None:
                move = Crawl((m + dm, n + dn, p))
            m, n, p = m + dm, n + dn, p ^ dp
            limbs = (limbs[order[0]], limbs[order[1]], limbs[order[2]], limbs[order[3]])
            states.append(State.trusted(m, n, p, limbs))  # a move of a valid state: valid
            moves.append(move)
            along += (m, n, p)
        kinds = np.asarray(KIND_OF_CODE, dtype=np.int64)[np.asarray(codes, dtype=np.int64)]
        energy, times, ground = self._move_costs(
            [s.cell for s in states], kinds, np.asarray(along, dtype=np.int64).reshape(-1, 3)
        )
        energy_j = 0.0
        time_s = 0.0
        for e, t in zip(energy.tolist(), times.tolist(), strict=True):
            energy_j += e
            time_s += t
        return Plan(
            lattice=self.lattice,
            objective=objective,
            states=tuple(states),
            moves=tuple(moves),
            energy_j=energy_j,
            time_s=time_s,
            stats=stats,
            map_revision=self.map_revision,
            ground=ground,
        )

    def _move_costs(
        self, cells: list, kinds: np.ndarray, after: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, tuple[MoveTerrain, ...]]:
        """Energy and time of each move of a path (``cells``: the cells of its states, ``kinds``
        its move kinds, ``after`` [K, 3] the cells the moves end in) by the cost model: the
        terrain of the end cell and, where the floor is not flat, the slope factor; and the
        ground of each move for the plan document."""
        terrain = self._terrain_along(after)
        energy = self._costs["energy"].table[terrain, kinds]
        times = self._costs["time"].table[terrain, kinds]
        space = self.space
        if space.ground is None or not len(kinds):
            names = [TERRAIN_CLASSES[t] for t in terrain.tolist()]
            ground = tuple(
                MoveTerrain(n, 0.0, 0.0, 0.0, float(e), float(t))
                for n, e, t in zip(names, energy.tolist(), times.tolist(), strict=True)
            )
            return energy, times, ground
        src = np.asarray(cells[:-1], dtype=np.int64).reshape(-1, 3)
        grade, tilt = move_grades(space, kinds, src, after)
        energy = energy * self._costs["energy"].slope.factor(kinds, grade)
        times = times * self._costs["time"].slope.factor(kinds, grade)
        _, _, rough = space.ground.at(after[:, 0] - space.m0, after[:, 1] - space.n0, after[:, 2])
        ground = tuple(
            MoveTerrain(
                TERRAIN_CLASSES[int(terrain[i])],
                math.degrees(float(grade[i])),
                math.degrees(float(tilt[i])),
                float(rough[i]),
                float(energy[i]),
                float(times[i]),
            )
            for i in range(len(kinds))
        )
        return energy, times, ground

    def _terrain_along(self, cells: np.ndarray) -> np.ndarray:
        """Terrain class of each cell (m, n, p) of [K, 3] (flat outside the free space's box)."""
        space = self.space
        i = cells[:, 0] - space.m0
        j = cells[:, 1] - space.n0
        M, N, _ = space.terrain.shape
        inside = (i >= 0) & (i < M) & (j >= 0) & (j < N)
        out = np.zeros(len(cells), dtype=np.int64)
        out[inside] = space.terrain[i[inside], j[inside], cells[inside, 2]]
        return out


def _step_table() -> tuple[tuple[tuple, ...], ...]:
    """Per parity and move code: (dm, dn, parity flip, new limb order as indices into (A, B,
    C, U), the move or None for a crawl), read off the lattice's own moves."""
    table = []
    for p in (0, 1):
        row = []
        for code in range(N_CODES):
            before = State(0, 0, p, ORIENTATIONS[0])
            move = move_of_code(code, before.cell)
            after = apply(before, move)
            order = tuple(before.limbs.index(limb) for limb in after.limbs)
            fixed = None if isinstance(move, Crawl) else move
            row.append((after.m, after.n, after.p ^ p, order, fixed))
        table.append(tuple(row))
    return tuple(table)


_STEPS = _step_table()
