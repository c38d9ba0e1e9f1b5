"""The planner on ground that is not flat: the cost model, slope limits, the plan's terrain."""

from __future__ import annotations

import heapq
import json
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lattice_planner.costs import (
    CostRates,
    PlannerConfig,
    load_config,
    with_costs_file,
)
from lattice_planner.errors import ConfigError, NoPlan
from lattice_planner.grid import TERRAIN_CLASSES, OccupancyGrid, Relief, Slope
from lattice_planner.lattice import SQRT3, Lattice, State, tumble_neighbour
from lattice_planner.maps.ground import height_map
from lattice_planner.plan import Goal
from lattice_planner.search.planner import Planner

LAT = Lattice()
STEP_M = LAT.side_m / SQRT3
#: a model with every slope term switched on, limits low enough to bite
RATES = CostRates(
    tumble_up_energy_k=1.8,
    tumble_down_energy_k=0.5,
    tumble_up_max_deg=18.0,
    tumble_down_max_deg=24.0,
    tumble_tilt_max_deg=26.0,
    tumble_energy_cluttered_j_per_m=1000.0,
)


def open_grid(*, slopes=(), relief=(), terrain_box=None, cls=0) -> OccupancyGrid:
    occ = np.zeros((60, 100), dtype=np.uint8)  # 5 m x 3 m at 0.05 m
    terrain = np.zeros_like(occ)
    if terrain_box is not None:
        i0, j0, i1, j1 = terrain_box
        terrain[j0:j1, i0:i1] = cls
    return OccupancyGrid(
        occ=occ,
        terrain=terrain,
        resolution_m=0.05,
        slopes=tuple(slopes),
        relief=tuple(relief),
    )


def reference_cost(grid: OccupancyGrid, rates: CostRates, start, goal_cell) -> float:
    """Dijkstra over cells, tumbles only, priced from the spec's words and the model's,
    written apart from the planner: flat cost x (1 + k sin|grade|), grade from
    the mean vertex heights; |grade| past its direction's limit or a cell's tilt past the
    tilt limit refused."""
    planner = Planner.from_config(grid, PlannerConfig(rates=rates.without_slope_limits()))
    space = planner.space
    heights = height_map(grid)

    def ground(cell):
        vx, vy = zip(*LAT.vertices(cell), strict=True)
        z = heights.at(np.array(vx), np.array(vy)) if heights is not None else np.zeros(3)
        a = np.array([vx[1] - vx[0], vy[1] - vy[0], z[1] - z[0]])
        b = np.array([vx[2] - vx[0], vy[2] - vy[0], z[2] - z[0]])
        n = np.cross(a, b)
        return float(np.mean(z)), math.acos(abs(n[2]) / np.linalg.norm(n))

    def price(a, b):
        (ha, ta), (hb, tb) = ground(a), ground(b)
        grade = math.atan2(hb - ha, STEP_M)
        up = grade >= 0
        limit = rates.tumble_up_max_deg if up else rates.tumble_down_max_deg
        if abs(grade) > math.radians(limit) + 1e-9:
            return math.inf
        if max(ta, tb) > math.radians(rates.tumble_tilt_max_deg) + 1e-9:
            return math.inf
        k = rates.tumble_up_energy_k if up else rates.tumble_down_energy_k
        base = rates.tumble_energy_j_per_m(space.terrain_of(b)) * STEP_M
        return base * (1 + k * math.sin(abs(grade)))

    dist = {start: 0.0}
    heap = [(0.0, start)]
    while heap:
        d, cell = heapq.heappop(heap)
        if cell == goal_cell:
            return d
        if d > dist[cell]:
            continue
        for k in range(3):
            dm, dn, p = tumble_neighbour((0, 0, cell[2]), k)
            nxt = (cell[0] + dm, cell[1] + dn, p)
            if not space.is_free(nxt):
                continue
            nd = d + price(cell, nxt)
            if nd < dist.get(nxt, math.inf):
                dist[nxt] = nd
                heapq.heappush(heap, (nd, nxt))
    return math.inf


def plan(grid, rates=RATES, moves=("tumble",), objective="energy"):
    planner = Planner.from_config(grid, PlannerConfig(rates=rates))
    start = State(*LAT.cell_at(0.6, 1.5), (1, 2, 3, 0))
    return planner, planner.plan(start, Goal(4.4, 1.5), moves=moves, objective=objective)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    angle=st.floats(0.0, 30.0),
    heading=st.sampled_from([0.0, 90.0, 180.0, 35.0]),
    x0=st.floats(1.0, 2.5),
    width=st.floats(0.6, 1.5),
    rough=st.sampled_from(["none", "irregular", "cluttered"]),
)
def test_a_slope_or_patch_changes_the_cost_exactly_as_the_model_says(
    angle, heading, x0, width, rough
):
    """Property: the only difference between two maps is a slope (and / or a rough patch); the
    plan on each costs what an independent Dijkstra with the stated model finds, each move
    costs what the model says, and no move is steeper than its limit."""
    slopes = [Slope(x0, 0.0, x0 + width, 3.0, math.radians(angle), math.radians(heading))]
    relief = []
    box = None
    if rough != "none":
        relief = [Relief(rough, 2.6, 0.5, 3.6, 2.5, 0.03, 0.12, seed=5)]
        box = (52, 10, 72, 50)
    cls = TERRAIN_CLASSES.index("natural" if rough == "irregular" else "cluttered")
    flat = open_grid()
    other = open_grid(slopes=slopes, relief=relief, terrain_box=box, cls=cls)
    _, base = plan(flat)
    start = base.states[0].cell
    goal = base.states[-1].cell
    assert base.energy_j == pytest.approx(reference_cost(flat, RATES, start, goal), rel=1e-9)
    try:
        planner, got = plan(other)
    except NoPlan:
        assert reference_cost(other, RATES, start, goal) == math.inf
        return
    assert got.energy_j == pytest.approx(reference_cost(other, RATES, start, goal), rel=1e-9)
    assert got.energy_j >= base.energy_j - 1e-9  # no ground is cheaper than the level floor
    assert sum(g.energy_j for g in got.ground) == pytest.approx(got.energy_j, rel=1e-12)
    for g in got.ground:
        limit = RATES.tumble_up_max_deg if g.grade_deg >= 0 else RATES.tumble_down_max_deg
        assert abs(g.grade_deg) <= limit + 1e-6 and g.tilt_deg <= RATES.tumble_tilt_max_deg + 1e-6
        k = RATES.tumble_up_energy_k if g.grade_deg >= 0 else RATES.tumble_down_energy_k
        flat_j = RATES.tumble_energy_j_per_m(TERRAIN_CLASSES.index(g.terrain)) * STEP_M
        factor = 1 + k * math.sin(math.radians(abs(g.grade_deg)))
        assert g.energy_j == pytest.approx(flat_j * factor, rel=1e-4)


def test_a_ramp_steeper_than_the_limit_is_walked_around():
    """A 25-degree ramp up and down across the middle with a gap: tumbles go round it (up
    limit 18); with the limits at 30 they go over it."""
    up, down = math.radians(25.0), math.radians(25.0)
    ramp = [Slope(2.0, 0.0, 2.6, 2.2, up, 0.0), Slope(2.6, 0.0, 3.2, 2.2, down, math.pi)]
    planner, got = plan(open_grid(slopes=ramp))
    assert max(abs(g.grade_deg) for g in got.ground) <= 18.0 + 1e-6
    assert any(planner.lattice.centroid(s.cell)[1] > 2.2 for s in got.states)  # via the gap
    steep = dict(tumble_up_max_deg=30.0, tumble_down_max_deg=30.0, tumble_tilt_max_deg=30.0)
    _, over = plan(open_grid(slopes=ramp), rates=replace(RATES, **steep))
    assert max(abs(g.grade_deg) for g in over.ground) > 18.0  # allowed: straight over it


def test_the_plan_json_names_the_terrain_of_every_move(tmp_path):
    relief = [Relief("irregular", 2.0, 0.5, 3.5, 2.5, 0.02, 0.05, seed=1)]
    grid = open_grid(relief=relief, terrain_box=(40, 10, 70, 50), cls=1)
    _, got = plan(grid)
    doc = got.to_json()
    for move in doc["moves"]:
        assert {"type", "terrain", "grade_deg", "tilt_deg", "roughness_m"} <= set(move)
    assert "natural" in {m["terrain"] for m in doc["moves"]}
    assert max(m["roughness_m"] for m in doc["moves"]) > 0.001
    assert set(doc["cost"]) == {"energy_j", "time_s", "moves"}


def test_costs_file_sets_the_model_and_refuses_bad_entries(tmp_path):
    path = tmp_path / "costs.toml"
    path.write_text("[costs]\ntumble_up_max_deg = 12.5\ntumble_up_energy_k = 0.4\n")
    cfg = with_costs_file(PlannerConfig(), path)
    assert cfg.rates.tumble_up_max_deg == 12.5 and cfg.rates.tumble_up_energy_k == 0.4
    assert cfg.rates.tumble_energy_flat_j_per_m == 680.0  # the spec's default stays
    for text, match in [
        ("[costs]\ntumble_up_max_deg = 120\n", r"\[0, 90\]"),
        ("[costs]\nno_such_rate = 1\n", "unknown key"),
        ("[lattice]\nside_m = 0.4\n", "one \\[costs\\] table"),
        ("[costs]\ncrawl_slope_time_k = -1\n", r"\[0, 100\]"),
    ]:
        path.write_text(text)
        with pytest.raises(ConfigError, match=match):
            with_costs_file(PlannerConfig(), path)


def test_tumble_plan_costs_flag(tmp_path):
    world = tmp_path / "ramp.yaml"
    world.write_text(
        "bounds: [0, 0, 5, 3]\nresolution: 0.05\n"
        "slopes:\n  - {box: [2.0, 0.0, 2.8, 3.0], angle_deg: 20}\n"
        "  - {box: [2.8, 0.0, 3.6, 3.0], angle_deg: 20, heading_deg: 180}\n"
    )
    costs = tmp_path / "costs.toml"
    costs.write_text(
        "[costs]\ntumble_up_max_deg = 30\ntumble_down_max_deg = 30\ntumble_tilt_max_deg = 30\n"
    )
    base = [sys.executable, "-m", "lattice_planner.cli.dispatch", "plan", str(world)]
    base += ["--start", "0.6,1.5", "--goal", "4.4,1.5", "--moves", "tumble"]
    refused = subprocess.run(base, capture_output=True, text=True, check=False)
    assert refused.returncode == 3 and "unreachable" in refused.stdout  # 20 deg: past 2.5 up
    ok = subprocess.run(base + ["--costs", str(costs)], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    doc = json.loads(ok.stdout)
    assert max(abs(m["grade_deg"]) for m in doc["moves"]) > 15
    up = [m for m in doc["moves"] if m["grade_deg"] > 1]
    k = CostRates().tumble_up_energy_k  # the model's default, printed in the plan's moves
    for m in up:
        want = 680.0 * STEP_M * (1 + k * math.sin(math.radians(m["grade_deg"])))
        assert m["energy_j"] == pytest.approx(want, rel=1e-4)


def test_robot_file_model_loads():
    rates = load_config_default()
    assert rates.tumble_energy_flat_j_per_m == 680.0 and rates.tumble_energy_natural_j_per_m == 728


def load_config_default() -> CostRates:
    from executor.robot.file import default_robot_path

    return load_config(default_robot_path()).rates
