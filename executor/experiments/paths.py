"""``tumble experiment paths``: straight, curvilinear and cluttered runs (the paper's Fig. 6 / 8).

Each trial is a closed-loop goal run (executor.experiments.trial.goal_run: the real Planner,
moves tumble/pivot/crawl, objective energy, the Runner with landing control, trims and
escapes) in the sim at the robot file's tumble frequency (0.75 Hz), perturbed:

- straight: an open 4.5 m x 3 m floor from (0.7, 1.3) to the cell 5 lattice sides along e1;
- curvilinear: a 4 m x 3 m floor with a round drum (r 0.5 m) between (0.7, 1.5) and (3.3, 1.5);
- cluttered: the embedded default room from (0.7, 0.7) to (4.4, 2.6), between its crate, rock
  and table.

Speed along the path = the first plan's centroid polyline over the sim time of the run (its
settle holds included); net speed = start-to-goal centroids over the same time; the track is
the hub after every move, and the speed along it is each move's hub step over its time. The
paper's tumbling speed: 12.5 cm/s.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from executor.experiments.base import Experiment, Trial, failed, fmt, group, mean
from executor.experiments.plots import pyplot, save
from executor.experiments.trial import Setup, floor_grid, goal_run
from lattice_planner.grid import OCCUPIED, OccupancyGrid
from lattice_planner.maps.loader import default_map_path, load_map

NAME = "paths"
SCENARIOS = ("straight", "curvilinear", "cluttered")
TRIALS, QUICK_TRIALS = 3, 1
PAPER_SPEED_CM_S = 12.5


def drum(cx: float = 2.0, cy: float = 1.5, r: float = 0.5, n: int = 16) -> list[list[float]]:
    """A round drum as an n-gon."""
    return [
        [
            round(cx + r * math.cos(2 * math.pi * k / n), 3),
            round(cy + r * math.sin(2 * math.pi * k / n), 3),
        ]
        for k in range(n)
    ]


def scenario(
    name: str, setup: Setup
) -> tuple[OccupancyGrid, tuple[float, float], tuple[float, float]]:
    """The grid, start and goal of a scenario."""
    if name == "straight":
        start = (0.7, 1.3)
        lat = setup.config.lattice
        m, n, p = lat.cell_at(*start)
        return (
            floor_grid(size_m=(4.5, 3.0), start_xy_m=start, name=name),
            start,
            lat.centroid((m + 5, n, p)),
        )
    if name == "curvilinear":
        start = (0.7, 1.5)
        grid = floor_grid(
            size_m=(4.0, 3.0),
            start_xy_m=start,
            obstacles=[{"name": "drum", "polygon": drum()}],
            name=name,
        )
        return grid, start, (3.3, 1.5)
    if name == "cluttered":
        return load_map(default_map_path()), (0.7, 0.7), (4.4, 2.6)
    raise ValueError(f"unknown scenario {name!r}")


def plan(*, trials: int | None = None, quick: bool = False) -> list[Trial]:
    n = trials or (QUICK_TRIALS if quick else TRIALS)
    return [
        Trial(NAME, (("scenario", s), ("f_hz", 0.75), ("pneumatic", True)), i, 0)
        for s in SCENARIOS
        for i in range(n)
    ]


def run_trial(trial: Trial) -> dict:
    setup = Setup.load()
    grid, start, goal = scenario(trial.get("scenario"), setup)
    r = goal_run(
        grid=grid,
        start_xy_m=start,
        goal_xy_m=goal,
        seed=trial.seed,
        frequency_hz=float(trial.get("f_hz")),
        setup=setup,
    )
    lat = setup.config.lattice
    r["line_m"] = math.dist(lat.centroid(lat.cell_at(*start)), lat.centroid(lat.cell_at(*goal)))
    return r


def along(track: list[dict]) -> tuple[list[float], list[float]]:
    """Distance along the hub's track (m) at each move's end, and that move's speed (cm/s)."""
    s, out_s, out_v = 0.0, [], []
    for a, b in zip(track, track[1:], strict=False):
        step = math.dist((a["x_m"], a["y_m"]), (b["x_m"], b["y_m"]))
        dt = b["t_s"] - a["t_s"]
        s += step
        if dt > 0:
            out_s.append(s)
            out_v.append(100 * step / dt)
    return out_s, out_v


def summarise(trials: list[Trial], results: list[dict]) -> list[dict]:
    rows = []
    for cell, rs in group(trials, results).items():
        ok = [r for r in rs if r.get("success")]
        shown = next((r for r in rs if not failed(r)), None)
        rows.append(
            {
                **dict(cell),
                "trials": len(rs),
                "success_rate": len(ok) / len(rs),
                "moves_done": mean([r["moves_done"] for r in rs if not failed(r)]),
                "moves_planned": mean([r["moves_planned"] for r in rs if not failed(r)]),
                "trims": mean([r["trims"] for r in rs if not failed(r)]),
                "distance_m": mean([r["distance_m"] for r in rs if not failed(r)]),
                "line_m": mean([r["line_m"] for r in rs if not failed(r)]),
                "time_s": mean([r["time_s"] for r in ok]),
                "speed_cm_s": mean([100 * r["distance_m"] / r["time_s"] for r in ok]),
                "net_speed_cm_s": mean([100 * r["line_m"] / r["time_s"] for r in ok]),
                "paper_speed_cm_s": PAPER_SPEED_CM_S,
                "energy_kj_per_m": mean([r["energy_j"] / 1000 / r["distance_m"] for r in ok]),
                "landing_error_m": mean([r["landing_error_m"] for r in rs if not failed(r)]),
                "failures": sorted(
                    {r.get("reason") or r.get("error", "") for r in rs if not r.get("success")}
                ),
                "track": shown["track"] if shown else [],
            }
        )
    return rows


def report(rows: list[dict], out: Path) -> str:
    _plot(rows, out / "paths.png")
    lines = [
        "![tracks and speed along the path](paths.png)",
        "",
        "| scenario | trials | reached | moves used / planned | trims | plan path (m) | "
        "straight line (m) | sim time (s) | speed along path (cm/s) | paper (cm/s) | ratio | "
        "net speed (cm/s) | energy (kJ/m) | final error (m) | failures |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        speed = r["speed_cm_s"]
        lines.append(
            f"| {r['scenario']} | {r['trials']} | {fmt(r['success_rate'])} | "
            f"{fmt(r['moves_done'], '.1f')} / {fmt(r['moves_planned'], '.0f')} | "
            f"{fmt(r['trims'], '.1f')} | {fmt(r['distance_m'])} | {fmt(r['line_m'])} | "
            f"{fmt(r['time_s'], '.1f')} | {fmt(speed, '.1f')} | {PAPER_SPEED_CM_S} | "
            f"{fmt(speed / PAPER_SPEED_CM_S if speed else None)} | "
            f"{fmt(r['net_speed_cm_s'], '.1f')} | {fmt(r['energy_kj_per_m'])} | "
            f"{fmt(r['landing_error_m'], '.3f')} | {'; '.join(r['failures'])} |"
        )
    return "\n".join(lines)


def _plot(rows: list[dict], path: Path) -> None:
    plt = pyplot()
    setup = Setup.load()
    fig, axes = plt.subplots(2, len(rows), figsize=(4.2 * len(rows), 7), squeeze=False)
    for k, r in enumerate(rows):
        grid, start, goal = scenario(r["scenario"], setup)
        ax, bx = axes[0][k], axes[1][k]
        _map(ax, grid)
        xs = [p["x_m"] for p in r["track"]]
        ys = [p["y_m"] for p in r["track"]]
        ax.plot(xs, ys, "o-", ms=3, color="tab:blue", label="hub after each move")
        ax.plot(*start, "g^", ms=9, label="start")
        ax.plot(*goal, "r*", ms=12, label="goal")
        ax.set_title(f"{r['scenario']}: reached {fmt(r['success_rate'])}")
        ax.set_aspect("equal")
        ax.legend(fontsize=7, loc="upper left")
        s, v = along(r["track"])
        bx.step(s, v, where="pre", color="tab:blue", label="ours, each move")
        bx.axhline(PAPER_SPEED_CM_S, color="k", ls="--", lw=1, label="paper 12.5 cm/s")
        if r["speed_cm_s"]:
            bx.axhline(
                r["speed_cm_s"], color="tab:blue", ls=":", label="ours, run mean (plan path / time)"
            )
        bx.set_xlabel("distance along the track (m)")
        bx.set_ylabel("speed (cm/s)")
        bx.set_ylim(0, max([20.0, *v]) * 1.1)
        bx.legend(fontsize=7)
    save(fig, path, dpi=100)


def _map(ax: Any, grid: OccupancyGrid) -> None:
    x0, y0, x1, y1 = grid.bounds_m
    ax.imshow(
        np.where(grid.occ == OCCUPIED, 0.25, 1.0),
        origin="lower",
        extent=(x0, x1, y0, y1),
        cmap="gray",
        vmin=0,
        vmax=1,
    )


EXPERIMENT = Experiment(
    name=NAME,
    title="Paths: straight, curvilinear and cluttered runs",
    plan=plan,
    run_trial=run_trial,
    summarise=summarise,
    report=report,
)
