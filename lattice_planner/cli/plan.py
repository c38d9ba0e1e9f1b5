"""``tumble plan``: plan on a map file and write the spec's plan document.

Exit 0 with a plan, 2 for bad input (flags, map, config, orientation), 3 when
there is no plan. On failure the spec's error document goes to stdout and one
line to stderr (printed by the dispatcher, lattice_planner.cli.dispatch).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

from lattice_planner.costs import (
    PlannerConfig,
    check_inflation,
    load_config,
    with_costs_file,
    with_overrides,
)
from lattice_planner.errors import BadInput, OffMap, TumbleError
from lattice_planner.grid import OccupancyGrid
from lattice_planner.lattice import STANDARD_LIMBS, State
from lattice_planner.plan import Goal, Plan

if TYPE_CHECKING:
    from lattice_planner.freespace import FreeSpace

DEFAULT_START_XY_M = (0.7, 0.7)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plan",
        help="plan a path of tumbles, pivots and crawls on a map",
        description="Plan an optimal path on the tumble lattice and print the plan JSON "
        "(docs/lattice_spec.md); a one-line summary goes to stderr.",
        exit_codes={
            0: "a plan (the plan JSON on stdout, or in --out)",
            2: "bad input (flags, map, robot file, orientation)",
            3: "no plan: start_blocked, goal_blocked, off_map, unreachable or timeout (the "
            "error JSON on stdout)",
        },
        json_errors=True,
    )
    p.add_map(positional=True)
    p.add_start(default_text="the map's start, else 0.7,0.7 on the default map")
    p.add_xy("--goal", default=None, help="goal position in metres (default: the map's goal)")
    p.add_planning(timeout_default=None)
    p.add_lattice()
    p.add_robot_file("--config", default_text="none: the spec's lattice and costs")
    p.add_argument(
        "--costs",
        default=None,
        metavar="FILE",
        help="a TOML file with a [costs] table: any number of the cost model (terrain classes, "
        "slope factors, slope limits; docs/terrain.md), on top of the robot file's "
        "(default: none)",
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="FILE",
        help="write the JSON here instead of stdout (default: stdout)",
    )
    p.add_argument(
        "--png",
        default=None,
        metavar="FILE",
        help="draw the map with metre axes, scale bar and legend, and the plan (default: none)",
    )
    p.add_recording_flags()
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        return _run(args)
    except TumbleError as exc:
        print(json.dumps(exc.to_json()))
        raise


# --------------------------------------------------------------------------- flag parsing


def planner_config_of(args: argparse.Namespace, *, command: str = "plan") -> PlannerConfig:
    """The lattice, inflation and costs of --robot-file with the lattice flags on top (the flags
    of ``TumbleParser.add_lattice``), shared by ``tumble plan`` and ``tumble map info``."""
    config = load_config(args.robot_file) if args.robot_file else PlannerConfig()
    if getattr(args, "costs", None):
        config = with_costs_file(config, args.costs)
    inflation = (
        None if args.inflation is None else check_inflation(args.inflation, where="--inflation")
    )
    psi_rad = args.psi_rad
    if args.psi_deg is not None:
        psi_rad = math.radians(args.psi_deg)
        if 0 < abs(args.psi_deg) <= 2 * math.pi:
            print(
                f"tumble {command}: note: --psi is in degrees ({args.psi_deg:g} deg); "
                f"use --psi-rad for radians",
                file=sys.stderr,
            )
    return with_overrides(
        config, side_m=args.side, origin_m=args.origin, psi_rad=psi_rad, inflation_m=inflation
    )


def _endpoints(
    args: argparse.Namespace, grid: OccupancyGrid, *, is_default: bool
) -> tuple[tuple[float, float], tuple[float, float]]:
    """(start, goal) in metres: the flags, else the map's own, else (start only) the default."""
    if args.start is not None:
        start_xy = tuple(args.start)
    elif grid.start_xy_m is not None:
        start_xy = tuple(grid.start_xy_m)
    elif is_default:
        start_xy = DEFAULT_START_XY_M
    else:
        raise BadInput(f"--start X,Y is needed: map {args.map} gives no start")
    if args.goal is not None:
        goal_xy = tuple(args.goal)
    elif grid.goal_xy_m is not None:
        goal_xy = tuple(grid.goal_xy_m)
    else:
        raise BadInput(f"--goal X,Y is needed: map {args.map} gives no goal")
    return start_xy, goal_xy  # type: ignore[return-value]


def _start_state(
    grid: OccupancyGrid, args: argparse.Namespace, config: PlannerConfig, start_xy: tuple
) -> State:
    """The start cell on the lattice, with the flag's limbs, else the map's, else 1,2,3,0."""
    limbs = args.start_limbs
    if limbs is None:
        limbs = tuple(grid.start_limbs) if grid.start_limbs is not None else STANDARD_LIMBS
    if not grid.contains(*start_xy):
        x0, y0, x1, y1 = grid.bounds_m
        raise OffMap(
            f"start ({start_xy[0]:g}, {start_xy[1]:g}) is off the map "
            f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] m"
        )
    return State(*config.lattice.cell_at(*start_xy), limbs)  # type: ignore[arg-type]


# --------------------------------------------------------------------------- the command


def _run(args: argparse.Namespace) -> int:
    # the loaders and the search live beside, imported on use
    from lattice_planner.maps.loader import default_map_path, load_map, resolve_map_path
    from lattice_planner.search.planner import Planner

    config = planner_config_of(args)
    map_path = resolve_map_path(args.map)
    grid = load_map(map_path, resolution_m=args.resolution)
    start_xy, goal_xy = _endpoints(args, grid, is_default=map_path == default_map_path())
    start = _start_state(grid, args, config, start_xy)
    goal = Goal(goal_xy[0], goal_xy[1], args.goal_up)
    planner = Planner.from_config(grid, config, unknown_free=args.unknown == "free")
    want_record = bool(args.rrd or args.spawn)
    draw = partial(_draw, args.png, grid, planner.space, start_xy_m=start_xy, goal_xy_m=goal_xy)
    try:
        result = planner.search(
            start,
            goal,
            moves=args.moves,
            objective=args.objective,
            timeout_s=args.timeout,
            record_expansions=want_record,
        )
    except TumbleError:
        draw(None)
        raise
    _write(args.out, result.plan)
    draw(result.plan)
    if want_record:
        _record(
            args,
            grid=grid,
            lattice=config.lattice,
            space=planner.space,
            plan=result.plan,
            expansions=result.expansions,
        )
    return 0


def _write(out: str | None, plan: Plan) -> None:
    """The plan document to ``out`` (a line on stderr says so), else to stdout."""
    text = json.dumps(plan.to_json())
    if not out:
        print(text)
        return
    try:
        Path(out).write_text(text + "\n")
    except OSError as exc:
        raise BadInput(f"--out {out}: cannot write the plan: {exc.strerror or exc}") from None
    print(
        f"tumble plan: {len(plan.moves)} moves, {plan.energy_j:.1f} J, {plan.time_s:.1f} s "
        f"-> {out}",
        file=sys.stderr,
    )


def _draw(
    png: str | None, grid: OccupancyGrid, space: FreeSpace, plan: Plan | None, **marks: object
) -> None:
    """The --png picture (map, blocked cells, the plan if there is one), when asked for."""
    if png:
        from lattice_planner.render import render_png

        render_png(png, grid, space, plan, **marks)


def _record(args: argparse.Namespace, **what: object) -> None:
    """Hand the result to the Rerun recorder plugin (entry point ``tumble.recorders``)."""
    from importlib.metadata import entry_points

    found = [ep for ep in entry_points(group="tumble.recorders") if ep.name == "rerun"]
    if not found:
        raise BadInput(
            "--rrd/--spawn: no Rerun recorder is installed (entry point tumble.recorders:rerun)"
        )
    plugin = found[0].load()
    try:
        plugin.record_plan_file(
            args.rrd,
            spawn=args.spawn,
            grid=what["grid"],
            lattice=what["lattice"],
            freespace=what["space"],
            plan=what["plan"],
            expansions=what["expansions"],
        )
    except (OSError, RuntimeError) as exc:  # the recorder's RecordingError is a RuntimeError
        raise BadInput(f"--rrd {args.rrd}: {exc}") from None
    if args.rrd:
        print(f"tumble plan: recording -> {args.rrd}", file=sys.stderr)
