"""Runs that survive their own landing errors (issue 12, item 4), in the real sim.

A straight corridor three footprints wide (3 x 0.44 m between the walls), the robot file's
0.10 m inflation: the robot starts in a cell that the inflation blocks (its footprint is clear
at the spec's bare 0.02 m) and must be planned out of it, then reach the far end with the real
Runner, the real Planner (robot-file config: escape_inflation_m) and the PyBullet sim played
in-process (the tumble.backends entry point "sim", executor.experiments.backends).
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from executor.experiments.backends import open_backend
from executor.motion.config import load_gait
from executor.robot.file import load_robot
from executor.run.config import load_executor_config
from executor.run.log import NullLog
from executor.run.runner import RunConfig, Runner
from executor.world.bridge import planner_config, world_from_map
from lattice_planner.errors import StartBlocked
from lattice_planner.lattice import State
from lattice_planner.maps.loader import load_map
from lattice_planner.plan import Goal
from lattice_planner.search.planner import Planner

INNER_M = 3 * 0.44  # three footprints
#: the south wall's face 0.05 m below a row of lattice triangles (rows every a sqrt3 / 2 =
#: 0.381 m): that row is blocked by the 0.10 m inflation, its footprints clear at 0.02 m
SOUTH_M = 0.381 - 0.05
LENGTH_M = 2.4
CENTRE_Y = SOUTH_M + INNER_M / 2


def corridor(tmp_path):
    north = SOUTH_M + INNER_M
    path = tmp_path / "corridor.yaml"
    path.write_text(
        f"bounds: [0.0, 0.0, {LENGTH_M}, {north + 0.1:.3f}]\nresolution: 0.02\n"
        "obstacles:\n"
        f"  - {{name: south, box: [0.0, 0.0, {LENGTH_M}, {SOUTH_M:.3f}]}}\n"
        f"  - {{name: north, box: [0.0, {north:.3f}, {LENGTH_M}, {north + 0.1:.3f}]}}\n"
    )
    return path


def margin_start(planner: Planner) -> State:
    """A west-end cell that the inflation blocks but the bare inflation leaves free."""
    cells = [
        tuple(int(v) for v in c)
        for c in planner.escape_space().free_cells()
        if not planner.space.is_free(tuple(int(v) for v in c))
    ]
    m, n, p = min(cells, key=lambda c: planner.lattice.centroid(c)[0])
    return State(m, n, p, (1, 2, 3, 0))


def test_a_start_blocked_only_by_the_margin_is_planned_out_of_and_the_corridor_is_passable(
    tmp_path,
):
    path = corridor(tmp_path)
    cfg = planner_config()
    planner = Planner.from_config(load_map(path), cfg)
    start = margin_start(planner)
    goal = Goal(LENGTH_M - 0.45, CENTRE_Y)
    first = planner.plan(start, goal, moves=("tumble", "pivot", "crawl"), objective="energy")
    assert first.stats.escape_moves >= 1  # the plan leaves the blocked cell first
    assert planner.space.is_free(first.states[first.stats.escape_moves].cell)
    bare = Planner.from_config(load_map(path), replace(cfg, escape_inflation_m=None))
    with pytest.raises(StartBlocked):  # the spec's planner: start_blocked
        bare.plan(start, goal, moves=("tumble",), objective="energy")
    x, y = cfg.lattice.centroid(start.cell)
    spec = world_from_map(path, start_xy_m=(x, y), start_limbs=start.limbs)
    with open_backend("sim", world=spec) as backend:
        runner = Runner(
            planner=planner,
            backend=backend,
            robot=load_robot(),
            gait=load_gait(),
            log=NullLog(keep=10_000),
            config=RunConfig(executor=load_executor_config()),
        )
        result = runner.run(start, goal, run_id="corridor")
    assert result.outcome == "reached", (result.reason, result.message, result.moves_done)
    assert result.energy_j > 0
    assert result.energy_source == "backend"  # the sim's eq. 9 energy, not the cost model
