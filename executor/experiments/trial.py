"""The shared trial helper: one goal run in the in-process sim, measured.

:func:`goal_run` builds the world of a map file or an in-memory grid (executor.world.bridge),
a Planner with the robot file's [lattice] / [costs], the executor's real Runner with the robot
file's [executor] and gaits, and the simulator through the ``tumble.backends`` entry point; it
runs one goal and returns the measurements as one JSON-able dict: success, distance along the
lattice (the first plan's centroid polyline), the hub's net displacement, time on the sim's
clock, the backend's eq. 9 energy, the landing error and the track (one point a move).

Perturbations of a trial (``perturb=True``; the same seed gives the same ones in every cell):
floor friction x U(0.9, 1.1), joint stiffness x U(0.95, 1.05), spawn yaw +-3 deg, spawn xy
sigma 5 mm.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from executor.experiments.backends import InProcessBackend, open_backend
from executor.motion.config import GaitConfig, load_gait
from executor.motion.segments import build_segment
from executor.robot.file import load_robot
from executor.robot.pneumatic import PneumaticConfig, load_pneumatic
from executor.run.config import ExecutorConfig, load_executor_config
from executor.run.log import NullLog
from executor.run.observe import observe_state
from executor.run.ports import SegmentOutcome
from executor.run.runner import RunConfig, Runner
from executor.wire import protocol as P
from executor.world.bridge import FRICTION_FLAT, FRICTION_NATURAL, planner_config, world_from_grid
from lattice_planner.costs import PlannerConfig
from lattice_planner.grid import OccupancyGrid
from lattice_planner.lattice import Lattice, Move, State, apply
from lattice_planner.maps.loader import load_map
from lattice_planner.maps.world import load_world
from lattice_planner.plan import Goal, Plan
from lattice_planner.search.planner import Planner

MOVES = ("tumble", "pivot", "crawl")


@dataclass(frozen=True)
class Perturbation:
    friction_scale: float = 1.0
    stiffness_scale: float = 1.0
    spawn_xy_jitter_m: float = 0.0
    spawn_yaw_jitter_rad: float = 0.0

    @classmethod
    def draw(cls, seed: int) -> Perturbation:
        rng = np.random.default_rng(seed)
        return cls(
            friction_scale=float(rng.uniform(0.9, 1.1)),
            stiffness_scale=float(rng.uniform(0.95, 1.05)),
            spawn_xy_jitter_m=0.005,
            spawn_yaw_jitter_rad=math.radians(3.0),
        )


@dataclass(frozen=True)
class Setup:
    """The robot file's models (loaded once per trial)."""

    config: PlannerConfig
    gait: GaitConfig
    executor: ExecutorConfig
    pneumatic: PneumaticConfig
    robot_file: str | None = None

    @classmethod
    def load(cls, robot_file: str | None = None) -> Setup:
        return cls(
            config=planner_config(robot_file),
            gait=load_gait(robot_file),
            executor=load_executor_config(robot_file),
            pneumatic=load_pneumatic(robot_file),
            robot_file=robot_file,
        )


def open_sim(
    grid: OccupancyGrid,
    setup: Setup,
    *,
    start_xy_m: tuple[float, float],
    start_limbs: tuple[int, int, int, int] | None = None,
    seed: int,
    perturb: Perturbation = Perturbation(),
    pneumatic: PneumaticConfig | None = None,
) -> InProcessBackend:
    """The in-process sim of ``grid`` with the robot at rest in the cell of ``start_xy_m``."""
    spec = world_from_grid(
        grid,
        setup.config,
        start_xy_m=start_xy_m,
        start_limbs=start_limbs,
        friction_flat=FRICTION_FLAT * perturb.friction_scale,
        friction_natural=FRICTION_NATURAL * perturb.friction_scale,
    )
    return open_backend(
        "sim",
        world=spec,
        robot_file=setup.robot_file,
        seed=seed,
        sim_scale={"stiffness_scale": perturb.stiffness_scale},
        sim_set={
            "spawn_xy_jitter_m": perturb.spawn_xy_jitter_m,
            "spawn_yaw_jitter_rad": perturb.spawn_yaw_jitter_rad,
        },
        pneumatic=pneumatic if pneumatic is not None else setup.pneumatic,
    )


@dataclass
class Tracked:
    """A BackendPort that notes the backend's report after every segment (the track)."""

    inner: InProcessBackend
    points: list[dict[str, float]] = field(default_factory=list)

    def execute(
        self, segment: P.Segment, *, timeout_s: float, cancel: threading.Event
    ) -> SegmentOutcome:
        out = self.inner.execute(segment, timeout_s=timeout_s, cancel=cancel)
        self.note(out.state)
        return out

    def note(self, state: P.RobotState | None) -> None:
        if state is not None and state.base_pos_m is not None:
            x, y = state.base_pos_m[0], state.base_pos_m[1]
            self.points.append(
                {"t_s": state.t_s, "x_m": x, "y_m": y, "energy_j": state.energy_j or 0.0}
            )

    def stop(self, reason: str) -> None:
        self.inner.stop(reason)

    def latest_state(self) -> P.RobotState | None:
        return self.inner.latest_state()


def grid_of(map_path: str | Path | None, grid: OccupancyGrid | None) -> OccupancyGrid:
    if (map_path is None) == (grid is None):
        raise ValueError("give exactly one of map_path and grid")
    return grid if grid is not None else load_map(map_path)


def plan_length_m(plan: Plan, lattice: Lattice) -> float:
    """Length of a plan's centroid polyline (m): the distance along the lattice."""
    c = [lattice.centroid(s.cell) for s in plan.states]
    return float(sum(math.dist(a, b) for a, b in zip(c, c[1:], strict=False)))


def goal_run(
    *,
    start_xy_m: tuple[float, float],
    goal_xy_m: tuple[float, float],
    seed: int,
    map_path: str | Path | None = None,
    grid: OccupancyGrid | None = None,
    start_limbs: tuple[int, int, int, int] | None = None,
    frequency_hz: float | None = None,
    perturb: bool = True,
    pneumatic: PneumaticConfig | None = None,
    moves: tuple[str, ...] = MOVES,
    objective: str = "energy",
    closed_loop: bool = True,
    setup: Setup | None = None,
) -> dict[str, Any]:
    """One goal run (the goal is the centroid of the cell holding ``goal_xy_m``), measured."""
    setup = setup if setup is not None else Setup.load()
    grid = grid_of(map_path, grid)
    lattice = setup.config.lattice
    planner = Planner.from_config(grid, setup.config)
    wobble = Perturbation.draw(seed) if perturb else Perturbation()
    backend = open_sim(
        grid,
        setup,
        start_xy_m=start_xy_m,
        start_limbs=start_limbs,
        seed=seed,
        perturb=wobble,
        pneumatic=pneumatic,
    )
    with backend:
        start = start_state(backend, lattice, setup.executor, start_limbs)
        gx, gy = lattice.centroid(lattice.cell_at(*goal_xy_m))
        goal = Goal(gx, gy)
        first = planner.plan(
            start, goal, moves=moves, objective=objective, timeout_s=setup.executor.plan_timeout_s
        )
        port = Tracked(backend)
        port.note(backend.latest_state())
        log = NullLog(keep=100_000)
        runner = Runner(
            planner=planner,
            backend=port,
            robot=load_robot(setup.robot_file),
            gait=setup.gait,
            log=log,
            config=RunConfig(
                objective=objective,
                moves=moves,
                frequency_hz=frequency_hz,
                closed_loop=closed_loop,
                executor=setup.executor,
            ),
        )
        t0 = time.perf_counter()
        result = runner.run(start, goal, run_id=f"trial-{seed}")
        wall = time.perf_counter() - t0
        final = observe_state(backend.latest_state(), lattice=lattice, config=setup.executor)
    return _measured(result, first, port, final, log, lattice=lattice, goal_xy=(gx, gy), wall=wall)


def start_state(
    backend: InProcessBackend,
    lattice: Lattice,
    config: ExecutorConfig,
    limbs: tuple[int, int, int, int] | None = None,
) -> State:
    """The state the robot is observed in (at rest: its spawn cell); ``limbs`` replaces the
    observed limb order."""
    obs = observe_state(backend.latest_state(), lattice=lattice, config=config)
    if obs.state is None:
        raise RuntimeError(f"the spawned robot is not on the lattice: {obs.reason}")
    return obs.state if limbs is None else replace(obs.state, limbs=limbs)


def _measured(result, first, port, final, log, *, lattice, goal_xy, wall) -> dict[str, Any]:
    track = port.points
    c = final.centroid_xy_m or (math.nan, math.nan)
    net = math.dist((track[0]["x_m"], track[0]["y_m"]), (track[-1]["x_m"], track[-1]["y_m"]))
    kinds = [e["event"] for e in log.events]
    distance = plan_length_m(first, lattice)
    time_s = result.time_s
    return {
        "success": result.outcome == "reached",
        "outcome": result.outcome,
        "reason": result.reason,
        "moves_done": result.moves_done,
        "moves_planned": len(first.moves),
        "replans": result.replans,
        "trims": kinds.count("trim"),
        "escapes": kinds.count("escape"),
        "distance_m": distance,
        "net_m": net,
        "time_s": time_s,
        "time_base": result.time_base,
        "speed_cm_s": 100.0 * distance / time_s if time_s > 0 else None,
        "energy_j": result.energy_j,
        "energy_source": result.energy_source,
        "landing_error_m": float(math.hypot(c[0] - goal_xy[0], c[1] - goal_xy[1])),
        "track": track,
        "run_wall_s": wall,
    }


# --------------------------------------------------------------------------- one segment


def floor_grid(
    *,
    size_m: tuple[float, float],
    start_xy_m: tuple[float, float],
    ground: dict[str, Any] | None = None,
    obstacles: list[dict[str, Any]] | None = None,
    name: str = "floor",
) -> OccupancyGrid:
    """An open floor of ``size_m``, in memory: flat, or the whole floor the world-YAML terrain
    entry ``ground`` without its box (``{"class": "irregular", "preset": "sand", "seed": 3}``;
    docs/maps.md)."""
    w, h = size_m
    doc: dict[str, Any] = {
        "bounds": [0.0, 0.0, w, h],
        "resolution": 0.05,
        "start": {"xy": list(start_xy_m), "limbs": [1, 2, 3, 0]},
    }
    if ground is not None:
        doc["terrain"] = [{**ground, "box": [0.0, 0.0, w, h]}]
    if obstacles:
        doc["obstacles"] = obstacles
    return load_world(Path(f"<{name}>"), doc)


@dataclass(frozen=True)
class SegmentRun:
    """One segment from rest, measured."""

    planned: State  # where the move should end
    observed: Any  # executor.run.observe.Observation after the move
    outcome: SegmentOutcome
    start_xy_m: tuple[float, float]  # the hub before and after
    end_xy_m: tuple[float, float]
    time_s: float  # sim time of the segment (its settle hold included)
    energy_j: float  # the sim's eq. 9 energy of the segment

    @property
    def landed(self) -> bool:
        """The robot ended in the planned cell with the planned up limb."""
        return bool(self.observed.ok and self.observed.state == self.planned)


def play_move(
    backend: InProcessBackend,
    move: Move,
    *,
    start: State,
    setup: Setup,
    index: int = 0,
    frequency_hz: float | None = None,
    gait: GaitConfig | None = None,
    until: Any = None,
) -> tuple[SegmentOutcome, P.RobotState]:
    """Play ``move`` from ``start`` (the robot's state) to its end, or until ``until(state)``
    holds; the outcome and the state the robot ended in."""
    seg = build_segment(
        run_id="trial",
        index=index,
        start=start,
        move=move,
        lattice=setup.config.lattice,
        robot=load_robot(setup.robot_file),
        gait=gait if gait is not None else setup.gait,
        frequency_hz=frequency_hz,
    )
    out = backend.play(seg, until=until)
    return out, out.state if out.state is not None else backend.latest_state()


def segment_run(
    move: Move,
    *,
    seed: int,
    grid: OccupancyGrid,
    start_xy_m: tuple[float, float],
    frequency_hz: float | None = None,
    perturb: bool | Perturbation = True,
    pneumatic: PneumaticConfig | None = None,
    gait: GaitConfig | None = None,
    watch: Any = None,
    setup: Setup | None = None,
) -> SegmentRun:
    """``move`` from the robot's observed spawn state on ``grid``, played to its end;
    ``watch(state)`` sees every state report on the way. ``perturb``: the seed's draw (True),
    none (False) or the one given."""
    setup = setup if setup is not None else Setup.load()
    lattice = setup.config.lattice
    if isinstance(perturb, Perturbation):
        wobble = perturb
    else:
        wobble = Perturbation.draw(seed) if perturb else Perturbation()
    backend = open_sim(
        grid, setup, start_xy_m=start_xy_m, seed=seed, perturb=wobble, pneumatic=pneumatic
    )
    with backend:
        before = backend.latest_state()
        start = start_state(backend, lattice, setup.executor)
        out, after = play_move(
            backend,
            move,
            start=start,
            setup=setup,
            frequency_hz=frequency_hz,
            gait=gait,
            until=None if watch is None else lambda state: bool(watch(state)) and False,
        )
        observed = observe_state(after, lattice=lattice, config=setup.executor)
    return SegmentRun(
        planned=apply(start, move),
        observed=observed,
        outcome=out,
        start_xy_m=(before.base_pos_m[0], before.base_pos_m[1]),
        end_xy_m=(after.base_pos_m[0], after.base_pos_m[1]),
        time_s=after.t_s - before.t_s,
        energy_j=out.energy_j,
    )
