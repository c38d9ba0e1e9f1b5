"""Real PyBullet (DIRECT): a Table II tumble from the standard pose over each edge lands in the
planned cell with the planned up limb, as executor.run.observe classifies the end report."""

from __future__ import annotations

import numpy as np
import pytest

from executor.motion.config import load_gait
from executor.motion.segments import build_segment
from executor.robot.file import load_robot
from executor.run.config import load_executor_config
from executor.run.observe import observe_state
from executor.run.recovery import LandingCorrection, with_landing
from executor.wire import protocol as P
from executor.world.bridge import planner_config
from lattice_planner.lattice import STANDARD_LIMBS, State, Tumble, tumble
from sim_backend.model import load_sim_config
from sim_backend.pybullet_world import BulletWorld
from sim_backend.service import SimService

ROBOT = load_robot()
SIM = load_sim_config()
GAIT = load_gait()
LATTICE = planner_config().lattice


def play(start: State, move, *, frequency_hz=None, gait=GAIT) -> tuple[list, BulletWorld]:
    w = BulletWorld(robot=ROBOT, sim=SIM)
    w.spawn(limbs=start.limbs, tips_xy=LATTICE.vertices(start.cell))
    out: list = []
    svc = SimService(
        world=w, robot_name=P.DEFAULT_ROBOT, publish=lambda key, msg: out.append((key, msg))
    )
    seg = build_segment(
        run_id="test",
        index=0,
        start=start,
        move=move,
        lattice=LATTICE,
        robot=ROBOT,
        gait=gait,
        frequency_hz=frequency_hz,
    )
    svc.handle("segment", P.encode(seg))
    while svc.player.busy:
        svc.play_step()
    return [m for key, m in out if key.endswith("/event")], w


@pytest.mark.parametrize("edge", [0, 1, 2])
def test_single_tumble_lands_in_the_planned_cell_with_the_planned_up_limb(edge):
    start = State(0, 0, 0, STANDARD_LIMBS)
    events, w = play(start, Tumble(edge))
    try:
        assert [e.kind for e in events] == ["segment_started", "segment_done"]
        done = events[-1]
        assert done.state is not None and not done.state.moving
        obs = observe_state(done.state, lattice=LATTICE, config=load_executor_config())
        planned = tumble(start, edge)
        assert obs.ok, obs.reason
        assert obs.state == planned, (
            f"landed {obs.state.as_tuple()} instead of {planned.as_tuple()}"
        )
        assert obs.state.up == start.limbs[edge]  # the limb at slot k becomes the new up limb
        assert done.state.tracking_err_rad < 0.3
    finally:
        w.close()


def test_less_side_bend_lands_farther_the_landing_controls_second_lever():
    """The side-bend lever of landing control (executor.run.recovery): at 0.85 of Table II's
    side bend (its band's end) the tumble still lands in the planned cell, and farther."""
    start = State(0, 0, 0, STANDARD_LIMBS)
    planned = tumble(start, 0)
    steps = []
    for side in (1.0, 0.85):
        corr = LandingCorrection(stroke_scale=1.0, needed_m=0.0, step_m=0.0, side_scale=side)
        events, w = play(start, Tumble(0), gait=with_landing(GAIT, corr))
        try:
            done = events[-1].state
            obs = observe_state(done, lattice=LATTICE, config=load_executor_config())
            assert obs.ok and obs.state == planned, obs.reason
            tips = np.asarray(done.tips_m, dtype=float).reshape(4, 3)
            c0 = np.mean(LATTICE.vertices(start.cell), axis=0)
            c1 = tips[list(planned.limbs[:3]), :2].mean(axis=0)
            steps.append(float(np.linalg.norm(c1 - c0)))
        finally:
            w.close()
    assert steps[1] > steps[0] + 0.01, steps  # measured 0.236 against 0.219 m


def test_a_fast_tumble_is_judged_once_the_robot_has_come_to_rest():
    """At 1.10 Hz the robot is still rolling when the 0.25 s settle hold ends; the sim holds
    the segment open until the hub stops (service.LANDED_HUB_SPEED_M_S), so the done report
    shows where it landed (judged at the hold's end it was `fallen` in 8 of 10 trials)."""
    from sim_backend.service import LANDED_HUB_SPEED_M_S, MAX_LANDING_WAIT_S

    start = State(0, 0, 0, STANDARD_LIMBS)
    events, w = play(start, Tumble(0), frequency_hz=1.10)
    try:
        started, done = events
        hold_end_s = started.t_s + 1.0 / 1.10 + GAIT.tumble.settle_s
        assert hold_end_s + 0.05 < done.t_s < hold_end_s + MAX_LANDING_WAIT_S + 0.05
        obs = observe_state(done.state, lattice=LATTICE, config=load_executor_config())
        assert obs.ok and obs.state == tumble(start, 0), obs.reason
        hub = np.asarray(done.state.base_pos_m)
        w.run(w.targets, 10)  # 10 physics steps more: the hub stays about where it was
        moved = np.linalg.norm(np.asarray(w.observe().base_pos_m) - hub)
        assert moved < LANDED_HUB_SPEED_M_S * 10 * SIM.dt_s * 2
    finally:
        w.close()
