"""One perturbed segment on a fresh simulated robot: the shared core of the sim experiments.

From the standard pose (0, 0, 0, 1, 2, 3, 0), floor friction x U(0.9, 1.1), joint stiffness
x U(0.95, 1.05), spawn yaw +-3 deg and xy +-5 mm; the segment is played to its end through the
real SimService and the landing is classified by executor.run.observe.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from executor.motion.segments import build_segment  # noqa: E402
from executor.robot.pneumatic import PneumaticConfig, load_pneumatic  # noqa: E402
from executor.run.observe import Observation, observe_state  # noqa: E402
from executor.wire import protocol as P  # noqa: E402
from lattice_planner.lattice import STANDARD_LIMBS, Crawl, State, apply  # noqa: E402
from sim_backend.pybullet_world import BulletWorld  # noqa: E402
from sim_backend.service import SimService, robot_state  # noqa: E402

START = State(0, 0, 0, STANDARD_LIMBS)


@contextmanager
def quiet_stdout() -> Iterator[None]:
    """Silence fd 1 (PyBullet's C code prints "argv[0]=" on connect, into the table)."""
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


def play_to_end(svc: SimService) -> tuple[float, int]:
    """Step ``svc`` until its segment ends: the wall seconds and the physics steps it took."""
    wall, _, steps = play_timed(svc)
    return wall, steps


def play_timed(svc: SimService) -> tuple[float, float, int]:
    """Like :func:`play_to_end`, also the process's CPU seconds (what one core spent: on a
    shared machine wall time also counts the other jobs)."""
    t0, c0 = time.perf_counter(), time.process_time()
    s0 = svc.world.steps
    while svc.player.busy:
        svc.play_step()
    return time.perf_counter() - t0, time.process_time() - c0, svc.world.steps - s0


@dataclass(frozen=True)
class Trial:
    segment: P.Segment
    planned: State
    first: Any  # the world's observation before the move (tips_m as an array)
    before: Observation  # its lattice classification
    last: P.RobotState  # the state of the segment's final event
    after: Observation
    wall_s: float
    sim_s: float  # physics time played
    energy_j: float  # eq. 9 energy of the segment ([pneumatic] convention)

    @property
    def ok(self) -> bool:
        return bool(self.after.ok and self.after.state == self.planned)


def _perturbed_world(rng: np.random.Generator, *, robot, sim, lattice):
    """A world with floor friction x U(0.9, 1.1) and stiffness x U(0.95, 1.05), the robot spawned
    on the standard pose with +-3 deg of yaw and 5 mm of xy jitter: (the world, its sim config)."""
    sim = replace(
        sim,
        floor_friction=sim.floor_friction * float(rng.uniform(0.9, 1.1)),
        stiffness_scale=sim.stiffness_scale * float(rng.uniform(0.95, 1.05)),
    )
    with quiet_stdout():
        w = BulletWorld(robot=robot, sim=sim, seed=int(rng.integers(1 << 30)))
    try:
        w.spawn(
            limbs=START.limbs,
            tips_xy=lattice.vertices(START.cell),
            yaw_jitter_rad=math.radians(3.0) * float(rng.uniform(-1, 1)),
            xy_jitter_m=0.005,
        )
    except BaseException:
        w.close()
        raise
    return w, sim


def play_perturbed(
    move,
    *,
    rng: np.random.Generator,
    robot,
    sim,
    gait,
    lattice,
    exe,
    run_id: str,
    frequency_hz: float | None = None,
    pneumatic: PneumaticConfig | None = None,
) -> Trial:
    """``move`` from the standard pose on a perturbed robot; ``pneumatic`` defaults to the robot
    file's [pneumatic]."""
    w, sim = _perturbed_world(rng, robot=robot, sim=sim, lattice=lattice)
    try:
        events: list = []
        svc = SimService(
            world=w,
            robot_name="r1",
            publish=lambda k, m: events.append(m) if k.endswith("event") else 0,
            pneumatic=pneumatic if pneumatic is not None else load_pneumatic(),
        )
        energy0 = svc.state().energy_j or 0.0
        first = w.observe()
        before = observe_state(
            robot_state(first, seq=0, moving=False, segment_id=None, faults=[]),
            lattice=lattice,
            config=exe,
        )
        seg = build_segment(
            run_id=run_id,
            index=0,
            start=START,
            move=move,
            lattice=lattice,
            robot=robot,
            gait=gait,
            frequency_hz=frequency_hz,
        )
        svc.handle("segment", P.encode(seg))
        wall, steps = play_to_end(svc)
        last = events[-1].state
        after = observe_state(last, lattice=lattice, config=exe)
        return Trial(
            segment=seg,
            planned=apply(START, move),
            first=first,
            before=before,
            last=last,
            after=after,
            wall_s=wall,
            sim_s=steps * sim.dt_s,
            energy_j=(last.energy_j or 0.0) - energy0,
        )
    finally:
        w.close()


@dataclass(frozen=True)
class SteadyCrawl:
    """A continuous crawl measured from the end of its first cycle to the start of its last."""

    speed_m_s: float  # hub displacement along the lattice vector over that time
    lateral_m_s: float  # across it (left +)
    m_per_cycle: float
    yaw_deg_per_cycle: float  # hub yaw rate (CCW +)
    energy_j_per_m: float  # eq. 9 energy over the same span per metre along


def steady_crawl(svc: SimService, *, gait, cycles: float, to, lattice, robot) -> SteadyCrawl:
    """Crawl ``cycles`` cycles of ``gait.crawl`` from the standard pose toward cell ``to`` (one
    lattice vector away: it sets the direction and the roles) and measure the steady part."""
    crawl = replace(gait.crawl, cycles_per_step=cycles)
    move = Crawl(tuple(to))
    seg = build_segment(
        run_id="crawl",
        index=0,
        start=START,
        move=move,
        lattice=lattice,
        robot=robot,
        gait=replace(gait, crawl=crawl),
    )
    d = np.subtract(lattice.centroid(move.to), lattice.centroid(START.cell))
    u = d / np.linalg.norm(d)
    period = 1.0 / crawl.frequency_hz
    w = svc.world
    t0 = w.t_s
    svc.handle("segment", P.encode(seg))
    marks = []
    for t_mark in (period, (cycles - 1.0) * period):
        while w.t_s - t0 < t_mark:
            svc.play_step()
        obs = w.observe()
        yaw = _yaw(obs.base_quat_xyzw)
        marks.append((w.t_s, np.array(obs.base_pos_m[:2]), yaw, svc.state().energy_j or 0.0))
    play_to_end(svc)
    (ta, xa, ya, ea), (tb, xb, yb, eb) = marks
    along = float((xb - xa) @ u)
    side = float((xb - xa) @ np.array([-u[1], u[0]]))
    turn = math.degrees(math.atan2(math.sin(yb - ya), math.cos(yb - ya)))
    n = cycles - 2.0
    return SteadyCrawl(
        speed_m_s=along / (tb - ta),
        lateral_m_s=side / (tb - ta),
        m_per_cycle=along / n,
        yaw_deg_per_cycle=turn / n,
        energy_j_per_m=(eb - ea) / along if along > 0.01 else math.nan,
    )


def _yaw(quat_xyzw) -> float:
    x, y, z, w = quat_xyzw
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
