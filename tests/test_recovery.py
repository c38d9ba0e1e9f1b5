"""Landing control (stroke from the observed offset) and the escape from a blocked cell."""

from __future__ import annotations

import dataclasses
import math

import pytest
from test_runner import FAST, GOAL, LAT, ROBOT, START, BfsPlanner, events, make_runner

from executor.motion.config import GaitConfig
from executor.run.log import RunLog, read_run_log
from executor.run.observe import Observation
from executor.run.recovery import (
    MAX_STROKE_SCALE,
    SideLever,
    SteerLever,
    escape_plan,
    landing_stroke,
    shifted_plan,
    shifted_states,
    with_landing,
)
from executor.run.runner import RunConfig, Runner
from lattice_planner.errors import StartBlocked
from lattice_planner.lattice import Lattice, State, tumble
from lattice_planner.plan import Goal, MoveTerrain
from support.fake_backend import FakeBackend, FakeBehaviour, FakeFault

GAIT = GaitConfig()
S0 = GAIT.tumble.stroke_scale


def _obs_at(xy):
    return Observation("ok", state=START, centroid_xy_m=xy, snap_error_m=0.0, yaw_error_rad=0.0)


def _toward(state, other, fraction):
    """A point ``fraction`` of the way from ``state``'s centroid to ``other``'s."""
    (x0, y0), (x1, y1) = LAT.centroid(state.cell), LAT.centroid(other.cell)
    return (x0 + fraction * (x1 - x0), y0 + fraction * (y1 - y0))


def _along(edge, fraction):
    """A point ``fraction`` of the way from START's centroid toward its neighbour over ``edge``."""
    return _toward(START, tumble(START, edge), fraction)


@pytest.mark.parametrize("edge", [0, 1, 2])
def test_a_robot_on_its_cell_keeps_the_gait_stroke(edge):
    corr = landing_stroke(
        gait=GAIT,
        obs=_obs_at(LAT.centroid(START.cell)),
        start=START,
        edge=edge,
        lattice=LAT,
        gain=0.45,
        band=0.15,
    )
    assert corr.stroke_scale == pytest.approx(S0)
    assert corr.needed_m == pytest.approx(LAT.step_m) and corr.step_m == pytest.approx(LAT.step_m)


def test_a_robot_left_behind_gets_a_longer_stroke_and_one_ahead_a_shorter_one():
    behind = landing_stroke(
        gait=GAIT,
        obs=_obs_at(_along(0, -0.2)),
        start=START,
        edge=0,
        lattice=LAT,
        gain=0.45,
        band=0.15,
    )
    ahead = landing_stroke(
        gait=GAIT,
        obs=_obs_at(_along(0, 0.2)),
        start=START,
        edge=0,
        lattice=LAT,
        gain=0.45,
        band=0.15,
    )
    assert behind.stroke_scale == pytest.approx(S0 * (1 + 0.45 * 0.2))
    assert ahead.stroke_scale == pytest.approx(S0 * (1 - 0.45 * 0.2))
    # far behind: clipped to the band and to what still tumbles
    far = landing_stroke(
        gait=GAIT,
        obs=_obs_at(_along(0, -1.0)),
        start=START,
        edge=0,
        lattice=LAT,
        gain=0.45,
        band=0.15,
    )
    assert far.stroke_scale == pytest.approx(min(S0 * 1.15, MAX_STROKE_SCALE))


def test_lateral_offset_does_not_change_the_stroke():
    c0, c1 = LAT.centroid(START.cell), LAT.centroid(tumble(START, 0).cell)
    ux, uy = (c1[0] - c0[0]) / LAT.step_m, (c1[1] - c0[1]) / LAT.step_m
    side = (c0[0] - 0.05 * uy, c0[1] + 0.05 * ux)
    corr = landing_stroke(
        gait=GAIT, obs=_obs_at(side), start=START, edge=0, lattice=LAT, gain=0.45, band=0.15
    )
    assert corr.stroke_scale == pytest.approx(S0)


def test_no_correction_without_an_observation_or_with_gain_zero():
    assert (
        landing_stroke(gait=GAIT, obs=None, start=START, edge=0, lattice=LAT, gain=0.45, band=0.15)
        is None
    )
    assert (
        landing_stroke(
            gait=GAIT,
            obs=_obs_at((0.0, 0.0)),
            start=START,
            edge=0,
            lattice=LAT,
            gain=0.0,
            band=0.15,
        )
        is None
    )
    off = Observation("off_lattice", state=START, centroid_xy_m=(0.0, 0.0))
    assert (
        landing_stroke(gait=GAIT, obs=off, start=START, edge=0, lattice=LAT, gain=0.45, band=0.15)
        is None
    )


class BlockedStartPlanner(BfsPlanner):
    """BFS on an open map, but some cells count as blocked for starting (the spec's rule)."""

    def __init__(self, lattice: Lattice, blocked_starts: set) -> None:
        super().__init__(lattice)
        self.blocked_starts = blocked_starts

    def plan(self, start: State, goal: Goal, *, moves, objective, timeout_s):
        if start.cell in self.blocked_starts:
            self.starts.append(start)
            raise StartBlocked(f"start cell {list(start.cell)} is blocked")
        return super().plan(start, goal, moves=moves, objective=objective, timeout_s=timeout_s)


def test_escape_plan_tumbles_into_the_neighbour_with_the_cheapest_rest():
    planner = BlockedStartPlanner(LAT, blocked_starts={START.cell})
    plan = escape_plan(planner, START, GOAL, moves=("tumble",), objective="energy", timeout_s=1.0)
    assert plan.states[0] == START and plan.states[1] == tumble(START, plan.moves[0].edge)
    rests = {}
    for k in range(3):
        rests[k] = len(
            BfsPlanner(LAT)
            .plan(tumble(START, k), GOAL, moves=("tumble",), objective="energy", timeout_s=1.0)
            .moves
        )
    assert len(plan.moves) - 1 == min(rests.values())
    assert (
        escape_plan(
            planner, START, GOAL, moves=("pivot", "crawl"), objective="energy", timeout_s=1.0
        )
        is None
    )


def test_a_run_that_lands_in_a_blocked_cell_escapes_and_reaches_the_goal(tmp_path):
    wrong = State.of(-1, 0, 1, 1, 3, 0, 2)
    planner = BlockedStartPlanner(LAT, blocked_starts={wrong.cell})
    fake = FakeBackend(lattice=LAT, start=START, faults={0: FakeFault("wrong_cell", state=wrong)})
    log = RunLog(tmp_path / "run.jsonl", run_id="esc")
    result = make_runner(fake, planner=planner, log=log).run(START, GOAL, run_id="esc")
    log.close()
    assert result.outcome == "reached", result
    escapes = [e for e in read_run_log(tmp_path / "run.jsonl") if e["event"] == "escape"]
    assert len(escapes) == 1 and escapes[0]["move"]["type"] == "tumble"


def test_shifted_states_are_the_translations_the_footprint_fits_nearest_first():
    east = State(START.m + 1, START.n, START.p, START.limbs)
    tol = 0.75 * LAT.side_m
    got = shifted_states(LAT, START, _toward(START, east, 0.45), within_m=tol)
    assert got[0] == east  # 0.24 m away; the snapped START itself is never offered
    assert all(s.p == START.p and s.limbs == START.limbs and s != START for s in got)
    dists = [math.dist(LAT.centroid(s.cell), _toward(START, east, 0.45)) for s in got]
    assert dists == sorted(dists) and max(dists) <= tol
    assert shifted_states(LAT, START, LAT.centroid(START.cell), within_m=tol) == []


def test_shifted_plan_starts_from_the_free_cell_the_footprint_also_fits():
    east = State(START.m + 1, START.n, START.p, START.limbs)
    planner = BlockedStartPlanner(LAT, blocked_starts={START.cell})
    kw = {"lattice": LAT, "moves": ("tumble",), "objective": "energy", "timeout_s": 1.0}
    plan = shifted_plan(
        planner, START, GOAL, centroid_xy_m=_toward(START, east, 0.45), within_m=0.33, **kw
    )
    assert plan is not None and plan.states[0] == east
    on_cell = LAT.centroid(START.cell)
    assert shifted_plan(planner, START, GOAL, centroid_xy_m=on_cell, within_m=0.33, **kw) is None


def test_a_run_snapped_into_a_blocked_cell_it_half_clears_shifts_and_reaches_the_goal(tmp_path):
    """The paths experiment's failure: a footprint 0.21 m from a cell on the map edge and 0.23 m
    from a free one was snapped to the blocked one, whose three tumbles all leave the map."""
    wrong = State.of(-1, 0, 1, 1, 3, 0, 2)
    free = State(wrong.m, wrong.n + 1, wrong.p, wrong.limbs)
    (x0, y0), (x1, y1) = LAT.centroid(wrong.cell), _toward(wrong, free, 0.45)
    planner = BlockedStartPlanner(LAT, blocked_starts={wrong.cell})
    fault = FakeFault("wrong_cell", state=wrong, offset_xy_m=(x1 - x0, y1 - y0))
    fake = FakeBackend(lattice=LAT, start=START, faults={0: fault})
    log = RunLog(tmp_path / "run.jsonl", run_id="shift")
    result = make_runner(fake, planner=planner, log=log).run(START, GOAL, run_id="shift")
    log.close()
    assert result.outcome == "reached", result
    events = read_run_log(tmp_path / "run.jsonl")
    shifts = [e for e in events if e["event"] == "shift"]
    assert len(shifts) == 1 and shifts[0]["to"] == list(free.as_tuple())
    assert not [e for e in events if e["event"] == "escape"]  # no tumble was spent on it


def test_escapes_are_bounded(tmp_path):
    """A planner that calls every cell blocked: the run ends no_plan:start_blocked, it does not
    loop."""

    class AllBlocked(BfsPlanner):
        def plan(self, start, goal, *, moves, objective, timeout_s):
            raise StartBlocked("everything is blocked")

    wrong = State.of(-1, 0, 1, 1, 3, 0, 2)
    fake = FakeBackend(lattice=LAT, start=START, faults={0: FakeFault("wrong_cell", state=wrong)})
    first = BfsPlanner(LAT).plan(START, GOAL, moves=("tumble",), objective="energy", timeout_s=1.0)

    class FirstThenBlocked(AllBlocked):
        calls = 0

        def plan(self, start, goal, *, moves, objective, timeout_s):
            FirstThenBlocked.calls += 1
            if FirstThenBlocked.calls == 1:
                return first
            return super().plan(start, goal, moves=moves, objective=objective, timeout_s=timeout_s)

    result = make_runner(fake, planner=FirstThenBlocked(LAT)).run(START, GOAL, run_id="blocked")
    assert result.outcome == "failed" and result.reason == "no_plan:start_blocked"
    assert math.isfinite(result.energy_j)


SIDE = SideLever(gain=1.9, band=0.15, max_hz=0.9)


def _side(fraction, *, side=SIDE, frequency_hz=None):
    return landing_stroke(
        gait=GAIT,
        obs=_obs_at(_along(0, fraction)),
        start=START,
        edge=0,
        lattice=LAT,
        gain=3.8,
        band=0.15,
        side=side,
        frequency_hz=frequency_hz,
    )


def test_the_side_bend_takes_what_the_stroke_leaves():
    on_cell = _side(0.0)
    assert on_cell.side_scale == pytest.approx(1.0)
    small = _side(-0.02)  # 2 % behind: the stroke (2 x 3.8 = 7.6 % < 15 %) corrects it alone
    assert small.stroke_scale > S0 and small.side_scale == pytest.approx(1.0)
    behind = _side(-0.1)  # 10 %: the stroke saturates, the side bend takes the rest
    assert behind.stroke_scale == pytest.approx(S0 * 1.15)
    left = 0.1 - 0.15 / 3.8
    assert behind.side_scale == pytest.approx(1.0 - 1.9 * left)
    assert _side(-0.5).side_scale == pytest.approx(0.85)  # clipped to the band
    assert _side(0.5).side_scale == pytest.approx(1.0)  # ahead: never more than Table II's
    g = with_landing(GAIT, behind)
    assert g.tumble.side_phi_rad == pytest.approx(GAIT.tumble.side_phi_rad * behind.side_scale)
    assert g.tumble.stroke_scale == pytest.approx(behind.stroke_scale)


def test_the_side_lever_is_off_above_its_frequency_and_when_its_gain_is_zero():
    assert _side(-0.5, frequency_hz=1.0).side_scale == pytest.approx(1.0)
    assert _side(-0.5, frequency_hz=0.9).side_scale == pytest.approx(0.85)
    assert _side(-0.5, side=SideLever()).side_scale == pytest.approx(1.0)
    assert _side(-0.5, side=None).side_scale == pytest.approx(1.0)


def _correct(obs, **levers):
    """Landing control for a tumble over START's edge 0 with the robot file's gains."""
    return landing_stroke(
        gait=GAIT, obs=obs, start=START, edge=0, lattice=LAT, gain=3.8, band=0.15, **levers
    )


def test_the_reference_step_is_where_the_levers_are_taken_about():
    """With the gait's measured step as the reference, a robot exactly on its cell already
    needs a longer tumble than the gait's own when the lattice step is longer than that."""
    ref = 0.9 * LAT.step_m
    on_cell = _obs_at(LAT.centroid(START.cell))
    corr = _correct(on_cell, side=SIDE, reference_step_m=ref)
    wanted = LAT.step_m / ref - 1.0  # 11 %: the stroke saturates, the side bend takes the rest
    assert corr.stroke_scale == pytest.approx(S0 * 1.15)
    assert corr.side_scale == pytest.approx(1.0 - 1.9 * (wanted - 0.15 / 3.8))
    # at another frequency than the gait's own the measured reference does not hold
    other = _correct(on_cell, frequency_hz=0.5, reference_step_m=ref)
    assert other.stroke_scale == pytest.approx(S0)


STEER = SteerLever(band=0.2, yaw_per_bias_rad=1.0, max_hz=0.9)


def _steer(*, yaw_rad=0.0, lateral_m=0.0, steer=STEER, frequency_hz=None):
    """The bias for a robot on START's centroid shifted ``lateral_m`` to the left of edge 0's
    travel direction, its footprint turned ``yaw_rad``."""
    c0, c1 = LAT.centroid(START.cell), LAT.centroid(tumble(START, 0).cell)
    ux, uy = (c1[0] - c0[0]) / LAT.step_m, (c1[1] - c0[1]) / LAT.step_m
    here = (c0[0] - lateral_m * uy, c0[1] + lateral_m * ux)
    obs = Observation(
        "ok", state=START, centroid_xy_m=here, snap_error_m=0.0, yaw_error_rad=yaw_rad
    )
    return _correct(obs, steer=steer, frequency_hz=frequency_hz).side_bias


def test_steering_turns_a_yawed_robot_back_and_one_off_its_line_toward_it():
    s = LAT.step_m
    assert _steer() == pytest.approx(0.0)
    # turned 0.1 rad CCW on its line: it would land s sin(0.1) to the left; the best turn is
    # -(lateral / s + yaw) / 2, made by a positive bias (the right side bends more)
    lateral = s * math.sin(0.1)
    assert _steer(yaw_rad=0.1) == pytest.approx((lateral / s + 0.1) / 2.0)
    assert _steer(yaw_rad=-0.1) == pytest.approx(-_steer(yaw_rad=0.1))
    # 3 cm left of its line, square: a turn to the right, half of what the offset alone asks
    assert _steer(lateral_m=0.03) == pytest.approx(0.03 / s / 2.0)
    # a robot turned just so that it lands on its line: only its yaw is left, half taken back
    assert _steer(yaw_rad=-0.05, lateral_m=s * math.sin(0.05)) == pytest.approx(-0.025, abs=2e-3)
    assert _steer(yaw_rad=1.0) == pytest.approx(0.2)  # the band


def test_steering_is_off_with_no_band_above_its_frequency_and_with_a_yaw_unknown():
    assert _steer(yaw_rad=0.1, steer=SteerLever()) == 0.0
    assert _steer(yaw_rad=0.1, steer=None) == 0.0
    assert _steer(yaw_rad=0.1, frequency_hz=1.0) == 0.0
    assert _steer(yaw_rad=0.1, frequency_hz=0.9) != 0.0
    assert _steer(yaw_rad=math.nan) == 0.0


def test_with_landing_carries_the_bias_into_the_gait():
    yawed = Observation(
        "ok",
        state=START,
        centroid_xy_m=LAT.centroid(START.cell),
        snap_error_m=0.0,
        yaw_error_rad=0.1,
    )
    corr = _correct(yawed, steer=STEER)
    assert with_landing(GAIT, corr).tumble.side_bias == pytest.approx(corr.side_bias) != 0.0


class GroundPlanner(BfsPlanner):
    """BFS plans whose every move is on the given terrain class (the plan's ground)."""

    def __init__(self, lattice: Lattice, terrain: str) -> None:
        super().__init__(lattice)
        self.terrain = terrain

    def plan(self, start: State, goal: Goal, *, moves, objective, timeout_s):
        plan = super().plan(start, goal, moves=moves, objective=objective, timeout_s=timeout_s)
        ground = MoveTerrain(self.terrain, 0.0, 0.0, 0.0, 1.0, 1.0)
        return dataclasses.replace(plan, ground=tuple(ground for _ in plan.moves))


@pytest.mark.parametrize("terrain, levers", [("flat", True), ("cluttered", False)])
def test_the_side_and_steering_levers_act_on_level_flat_ground_only(tmp_path, terrain, levers):
    executor = dataclasses.replace(FAST, landing_side_gain=1.9, landing_steer_band=0.2)
    fake = FakeBackend(
        lattice=LAT,
        start=START,
        behaviour=FakeBehaviour(short_fraction=0.15, yaw_per_move_rad=0.06, accumulate=True),
    )
    runner = Runner(
        planner=GroundPlanner(LAT, terrain),
        backend=fake,
        robot=ROBOT,
        gait=GAIT,
        config=RunConfig(moves=("tumble",), executor=executor, closed_loop=True),
        log=RunLog(tmp_path / "run.jsonl", run_id="level"),
    )
    runner.run(START, GOAL, run_id="level")
    corrections = events(tmp_path / "run.jsonl", "landing_control")
    assert corrections
    if levers:
        assert any(e["side_scale"] < 1.0 for e in corrections)
        assert any(e["side_bias"] != 0.0 for e in corrections)
    else:  # the stroke alone: the other two were measured on the flat only
        assert all(e["side_scale"] == 1.0 and e["side_bias"] == 0.0 for e in corrections)
        assert any(e["stroke_scale"] != S0 for e in corrections)
