"""Planner benchmark: free space, A*, cost-to-go replans, whole `tumble plan`, networkx.

Run: ``python benchmarks/bench_planner.py`` (about a minute on 2 cores; ``--quick``
skips brc202d at 1.0 m per cell). Prints one table. For each MovingAI map at the
given metres per cell: energy objective, all moves, default lattice (a = 0.44 m,
inflation 0.02 m), start and goal far apart in the largest connected region
(a double sweep of breadth-first searches from its first cell: deterministic).

Columns: free cells; states = cells x 12 orientations (the spec's state space);
free-space seconds; first-query search seconds with the default engine (what
`tumble plan` runs, move tables included) and which engine answered; pure heapq A*
seconds and expansions on a fresh planner; plan length; a replan (whole plan) from
the plan's 5th state and the next move alone, both from the goal's cached
cost-to-go table; networkx ``astar_path`` on the graph our search uses (build +
search, same heuristic) and the speed-up over our default search; whether both
optimal costs agree (and with networkx on the spec's 12-orientation state graph,
for the small map); wall time and peak RSS of ``tumble plan`` as a subprocess.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import networkx as nx
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from lattice_planner.lattice import ORIENTATION_INDEX, STANDARD_LIMBS, State, line_distance
from lattice_planner.maps.loader import load_map
from lattice_planner.plan import Goal
from lattice_planner.search.graph import OrientationClasses
from lattice_planner.search.heuristic import cost_per_line
from lattice_planner.search.planner import Planner

MAPS = Path(__file__).resolve().parent / "maps"
FULL_NX_MAX_STATES = 200_000  # networkx on the 12-orientation graph only below this (memory)
CASES = (("arena", 0.5), ("den520d", 0.5), ("brc202d", 0.5), ("brc202d", 1.0))


def far_pair(planner: Planner) -> tuple[int, int]:
    """Two cells far apart (in tumbles) in the largest connected region."""
    g = planner.graph
    edges = g.edges(("tumble",), planner._costs["moves"], track_limbs=False)
    src = np.repeat(np.arange(g.n_cells), np.diff(edges.indptr))
    adj = csr_matrix((np.ones(len(src)), (src, edges.target)), shape=(g.n_cells, g.n_cells))
    _, label = connected_components(adj, directed=False)
    biggest = np.bincount(label).argmax()
    first = int(np.nonzero(label == biggest)[0][0])

    def farthest(cell: int) -> int:
        d = dijkstra(adj, indices=cell, unweighted=True)
        return int(np.argmax(np.where(np.isfinite(d), d, -1.0)))

    a = farthest(first)
    return a, farthest(a)


def networkx_astar(planner: Planner, a: int, b: int) -> tuple[float, float]:
    """(seconds for build + search, cost) of networkx on the graph our search uses."""
    t0 = time.perf_counter()
    edges, _ = planner._edges_for(
        ("tumble", "pivot", "crawl"), "energy", OrientationClasses.for_goal(None)
    )
    src = np.repeat(np.arange(planner.graph.n_cells), np.diff(edges.indptr))
    graph = nx.DiGraph()
    graph.add_weighted_edges_from(
        zip(src.tolist(), edges.target.tolist(), edges.weight.tolist(), strict=True)
    )
    cells = [tuple(c) for c in planner.graph.cells.tolist()]
    unit = cost_per_line(planner._costs["energy"], ("tumble", "pivot", "crawl"))
    path = nx.astar_path(
        graph, a, b, heuristic=lambda u, v: line_distance(cells[u], cells[v]) * unit
    )
    cost = sum(graph[u][v]["weight"] for u, v in zip(path, path[1:], strict=False))
    return time.perf_counter() - t0, cost


def networkx_full(planner: Planner, a: int, b: int) -> tuple[float, float]:
    """The same on the spec's full state graph (cells x 12 limb orders), from our move tables."""
    t0 = time.perf_counter()
    full = OrientationClasses.for_goal(None, full=True)
    edges = planner.graph.edges(
        ("tumble", "pivot", "crawl"), planner._costs["energy"], track_limbs=True
    )
    src = np.repeat(np.arange(planner.graph.n_cells), np.diff(edges.indptr))
    rows = (src[:, None] * 12 + np.arange(12)).ravel()
    cols = (edges.target[:, None] * 12 + full.table[edges.trans_id]).ravel()
    graph = nx.DiGraph()
    graph.add_weighted_edges_from(
        zip(rows.tolist(), cols.tolist(), np.repeat(edges.weight, 12).tolist(), strict=True)
    )
    graph.add_weighted_edges_from((b * 12 + c, "goal", 0.0) for c in range(12))
    cells = [tuple(c) for c in planner.graph.cells.tolist()]
    unit = cost_per_line(planner._costs["energy"], ("tumble", "pivot", "crawl"))
    goal_cell = cells[b]

    def h(u, _v):
        return 0.0 if u == "goal" else line_distance(cells[u // 12], goal_cell) * unit

    start = a * 12 + ORIENTATION_INDEX[STANDARD_LIMBS]
    path = nx.astar_path(graph, start, "goal", heuristic=h)
    cost = sum(graph[u][v]["weight"] for u, v in zip(path, path[1:], strict=False))
    return time.perf_counter() - t0, cost


# Runs the command from a small fresh interpreter, so that the peak RSS it reports is the
# command's own (a child forked from this big process would start with our pages).
_TIMER = (
    "import resource, subprocess, sys, time\n"
    "t0 = time.perf_counter()\n"
    "rc = subprocess.call(sys.argv[1:], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)\n"
    "print(rc, time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n"
)


def run_cli(map_path: Path, res: float, start_xy, goal_xy) -> tuple[float, float, int]:
    """(wall seconds, peak RSS MB, exit code) of the console script ``tumble plan``."""
    exe = str(Path(sys.executable).with_name("tumble"))
    with tempfile.TemporaryDirectory() as tmp:
        argv = [
            exe,
            "plan",
            str(map_path),
            "--resolution",
            str(res),
            f"--start={start_xy[0]!r},{start_xy[1]!r}",
            f"--goal={goal_xy[0]!r},{goal_xy[1]!r}",
            "--out",
            str(Path(tmp) / "plan.json"),
        ]
        out = subprocess.run(
            [sys.executable, "-c", _TIMER, *argv], capture_output=True, text=True, check=True
        )
    code, wall, rss_kb = out.stdout.split()
    return float(wall), int(rss_kb) / 1024.0, int(code)


def bench(name: str, res: float) -> dict:
    path = MAPS / f"{name}.map"
    grid = load_map(path, resolution_m=res)
    planner = Planner(grid)
    a, b = far_pair(planner)
    cells = planner.graph.cells
    start = State(*(int(v) for v in cells[a]), STANDARD_LIMBS)
    goal_xy = planner.lattice.centroid(tuple(int(v) for v in cells[b]))
    goal = Goal(*goal_xy)
    result = planner.search(start, goal)  # what `tumble plan` does
    plan = result.plan
    fresh = Planner(grid)  # pure A* to the end, on a fresh planner
    astar = fresh.search(start, goal, engine="astar").plan
    assert abs(astar.cost - plan.cost) < 1e-6 * max(1.0, plan.cost)
    mid = plan.states[min(5, len(plan.states) - 1)]
    t0 = time.perf_counter()
    replan = planner.search(mid, goal)  # the goal's table is cached now
    replan_ms = (time.perf_counter() - t0) * 1e3
    assert replan.engine == "table"
    t0 = time.perf_counter()
    planner.next_move(mid, goal)
    next_ms = (time.perf_counter() - t0) * 1e3
    nx_s, nx_cost = networkx_astar(planner, a, b)
    full_s, full_cost = (
        networkx_full(planner, a, b)
        if planner.graph.n_cells * 12 <= FULL_NX_MAX_STATES
        else (float("nan"), plan.cost)
    )
    wall, rss_mb, code = run_cli(path, res, planner.lattice.centroid(start.cell), goal_xy)
    return dict(
        map=name,
        res=res,
        cells=planner.graph.n_cells,
        states=planner.graph.n_cells * 12,
        fs_s=planner.space.seconds,
        search_s=plan.stats.seconds,
        engine=result.engine,
        astar_s=astar.stats.seconds,
        exp=astar.stats.expansions,
        moves=len(plan.moves),
        next_ms=next_ms,
        replan_ms=replan_ms,
        nx_s=nx_s,
        speedup=nx_s / plan.stats.seconds,
        full_s=full_s,
        same=max(abs(nx_cost - plan.cost), abs(full_cost - plan.cost)) < 1e-6 * max(1.0, plan.cost),
        wall_s=wall if code == 0 else float("nan"),
        rss_mb=rss_mb,
    )


COLUMNS = (
    "map",
    "m/cell",
    "cells",
    "states",
    "free-space s",
    "search s",
    "engine",
    "A* s",
    "A* expansions",
    "moves",
    "replan ms",
    "next move ms",
    "networkx s",
    "speed-up",
    "nx 12-orient s",
    "same cost",
    "tumble plan s",
    "peak RSS MB",
)


def table_row(r: dict) -> tuple[str, ...]:
    """One map's figures as the table's cells (COLUMNS)."""
    return (
        r["map"],
        f"{r['res']:.1f}",
        f"{r['cells']:,}",
        f"{r['states']:,}",
        f"{r['fs_s']:.3f}",
        f"{r['search_s']:.3f}",
        r["engine"],
        f"{r['astar_s']:.3f}",
        f"{r['exp']:,}",
        f"{r['moves']:,}",
        f"{r['replan_ms']:.1f}",
        f"{r['next_ms']:.2f}",
        f"{r['nx_s']:.2f}",
        f"{r['speedup']:.0f}x",
        "-" if r["full_s"] != r["full_s"] else f"{r['full_s']:.2f}",
        "yes" if r["same"] else "NO",
        f"{r['wall_s']:.2f}",
        f"{r['rss_mb']:.0f}",
    )


def print_table(rows: list[tuple[str, ...]]) -> None:
    widths = [max(len(c), *(len(row[i]) for row in rows)) for i, c in enumerate(COLUMNS)]
    print(" | ".join(c.rjust(w) for c, w in zip(COLUMNS, widths, strict=True)))
    print("-+-".join("-" * w for w in widths))
    for row in rows:
        print(" | ".join(v.rjust(w) for v, w in zip(row, widths, strict=True)))


def print_startup() -> None:
    """The CLI's start-up alone, ``tumble plan --help``: wall time and peak RSS."""
    exe = str(Path(sys.executable).with_name("tumble"))
    out = subprocess.run(
        [sys.executable, "-c", _TIMER, exe, "plan", "--help"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    print(
        f"(start-up alone, `tumble plan --help`: {float(out[1]):.2f} s, "
        f"{int(out[2]) / 1024:.0f} MB)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip brc202d at 1.0 m per cell")
    args = parser.parse_args()
    cases = CASES[:3] if args.quick else CASES
    print_table([table_row(bench(name, res)) for name, res in cases])
    print_startup()


if __name__ == "__main__":
    main()
