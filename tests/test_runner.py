"""The closed-loop run against the fake backend: clean, slip, wrong cell, silence, cancel, drift."""

from __future__ import annotations

import functools
import math
import threading
import time
from collections import deque
from dataclasses import replace

import numpy as np
import pytest

from executor.motion.config import GaitConfig
from executor.robot.model import RobotModel
from executor.run.config import ExecutorConfig
from executor.run.log import NullLog, RunLog, read_run_log
from executor.run.ports import SegmentOutcome
from executor.run.runner import RunConfig, Runner, default_move_energy_j
from executor.wire import protocol
from lattice_planner.errors import BadInput, GoalBlocked, Unreachable
from lattice_planner.grid import OccupancyGrid
from lattice_planner.lattice import Lattice, State, apply, move_from_json, successors
from lattice_planner.plan import Goal, Plan
from support.fake_backend import FakeBackend, FakeBehaviour, FakeFault, rest_tips

LAT = Lattice()
START = State.of(0, 0, 0, 1, 2, 3, 0)
GOAL = Goal(1.3, 0.6)  # 6 tumbles away
ROBOT, GAIT = RobotModel(), GaitConfig()
FAST = ExecutorConfig(execute_margin_s=0.1, execute_grace_s=0.3)


class BfsPlanner:
    """Fewest-move plans by breadth-first search over lattice.py moves on an open map."""

    def __init__(
        self, lattice: Lattice, *, blocked: frozenset = frozenset(), radius: int = 12
    ) -> None:
        self.lattice, self.blocked, self.radius = lattice, blocked, radius
        self.starts: list[State] = []

    def plan(self, start: State, goal: Goal, *, moves, objective, timeout_s) -> Plan:
        self.starts.append(start)
        target = self.lattice.cell_at(goal.x_m, goal.y_m)
        if target in self.blocked:
            raise GoalBlocked(f"goal cell {target} is blocked")
        parent: dict[State, tuple | None] = {start: None}
        queue = deque([start])
        while queue:
            s = queue.popleft()
            if s.cell == target and (goal.up_limb is None or s.up == goal.up_limb):
                return self._plan(s, parent, objective)
            for move, nxt in successors(s, tuple(moves)):
                if (
                    nxt not in parent
                    and nxt.cell not in self.blocked
                    and max(map(abs, nxt.cell[:2])) <= self.radius
                ):
                    parent[nxt] = (s, move)
                    queue.append(nxt)
        raise Unreachable(f"no path from {start.cell} to {target}")

    def _plan(self, end: State, parent, objective) -> Plan:
        states, moves = [end], []
        while parent[states[-1]] is not None:
            s, m = parent[states[-1]]
            states.append(s)
            moves.append(m)
        states.reverse()
        moves.reverse()
        energy = sum(default_move_energy_j(m.type, self.lattice) for m in moves)
        return Plan(
            lattice=self.lattice,
            objective=objective,
            states=tuple(states),
            moves=tuple(moves),
            energy_j=energy,
            time_s=1.8 * len(moves),
        )


@functools.lru_cache(maxsize=1)
def real_planner():
    """lattice_planner.search.planner.Planner on an open 8 m x 8 m map (shared: it caches per
    goal)."""
    from lattice_planner.search.planner import Planner

    grid = OccupancyGrid(
        occ=np.zeros((80, 80), dtype=np.int8),
        terrain=np.zeros((80, 80), dtype=np.int8),
        resolution_m=0.1,
        origin_x_m=-4.0,
        origin_y_m=-4.0,
    )
    return Planner(grid, lattice=LAT)


PLANNERS = {"bfs": lambda: BfsPlanner(LAT), "search": real_planner}


def _move(fake, i):
    return move_from_json(fake.segments[i].move)


def make_runner(
    backend,
    *,
    planner=None,
    moves=("tumble",),
    executor=FAST,
    closed_loop=True,
    log=None,
    on_status=None,
    clock=time.monotonic,
):
    return Runner(
        planner=planner or real_planner(),
        backend=backend,
        robot=ROBOT,
        gait=GAIT,
        config=RunConfig(moves=moves, executor=executor, closed_loop=closed_loop, frequency_hz=5.0),
        log=log,
        on_status=on_status,
        clock=clock,
    )


def events(log_path, name):
    return [e for e in read_run_log(log_path) if e["event"] == name]


@pytest.mark.parametrize("planner_name", sorted(PLANNERS))
def test_clean_run_reaches_the_goal_and_logs_every_step(tmp_path, planner_name):
    planner = PLANNERS[planner_name]()
    fake = FakeBackend(lattice=LAT, start=START)
    statuses: list[protocol.Status] = []
    log = RunLog(tmp_path / "run.jsonl", run_id="clean")
    result = make_runner(fake, planner=planner, log=log, on_status=statuses.append).run(
        START, GOAL, run_id="clean"
    )
    first = planner.plan(START, GOAL, moves=("tumble",), objective="energy", timeout_s=5.0)
    assert result.outcome == "reached" and result.reason == ""
    assert result.final_state.cell == LAT.cell_at(GOAL.x_m, GOAL.y_m)
    assert result.moves_done == result.moves_planned == len(first.moves) == 6
    # planned again from each observed state (6 plans), none changed the path: no replan
    assert result.replans == 0 and len(events(tmp_path / "run.jsonl", "plan")) == 6
    assert result.energy_j == pytest.approx(first.energy_j)
    assert [s.move_index for s in statuses] == [1, 2, 3, 4, 5, 6]
    assert all(s.moves_total == 6 and s.run_id == "clean" for s in statuses)
    assert [s.state for s in statuses] == [list(x.as_tuple()) for x in first.states[1:]]
    # flushed as it goes: complete on disk before the log is closed
    names = [e["event"] for e in read_run_log(tmp_path / "run.jsonl")]
    assert names[0] == "run_start" and names[-1] == "end"
    assert names.count("segment") == names.count("outcome") == names.count("observed") == 6
    times = [e["t_s"] for e in read_run_log(tmp_path / "run.jsonl")]
    assert times == sorted(times)
    log.close()
    assert [s.segment_id for s in fake.segments] == [f"clean-{i:04d}" for i in range(6)]
    wire = protocol.decode(protocol.encode(result.to_protocol()), protocol.Result)
    assert wire.outcome == "reached" and wire.final_state == list(result.final_state.as_tuple())


def test_every_move_short_by_a_third_is_replanned_and_reached(tmp_path):
    fake = FakeBackend(lattice=LAT, start=START, behaviour=FakeBehaviour(short_fraction=1 / 3))
    planner = BfsPlanner(LAT)
    result = make_runner(fake, planner=planner, log=RunLog(tmp_path / "r.jsonl")).run(
        START, GOAL, run_id="s"
    )
    assert result.outcome == "reached" and result.moves_done == 6
    assert result.replans == 0 and len(planner.starts) == 6  # landed short, in the planned cells
    snaps = [e["observation"]["snap_error_m"] for e in events(tmp_path / "r.jsonl", "observed")]
    np.testing.assert_allclose(snaps, LAT.step_m / 3)
    assert planner.starts[1:] == [State.from_tuple(s.end_state) for s in fake.segments[:-1]]


@pytest.mark.parametrize("planner_name", sorted(PLANNERS))
def test_slip_that_adds_up_is_absorbed_by_replanning(tmp_path, planner_name):
    fake = FakeBackend(
        lattice=LAT, start=START, behaviour=FakeBehaviour(short_fraction=1 / 3, accumulate=True)
    )
    result = make_runner(
        fake, planner=PLANNERS[planner_name](), log=RunLog(tmp_path / "r.jsonl")
    ).run(START, GOAL, run_id="acc")
    assert result.outcome == "reached"
    assert result.moves_planned < result.moves_done <= 3 * result.moves_planned + 6
    off_plan = [
        e
        for e in events(tmp_path / "r.jsonl", "observed")
        if e["planned"] != e["observation"]["state"]
    ]
    assert off_plan  # the robot fell behind its plan at least once and the run replanned from there


def test_landing_in_a_wrong_cell_is_replanned(tmp_path):
    wrong = State.of(-1, 0, 1, 1, 3, 0, 2)  # the neighbour over edge 1 instead of edge 0
    fake = FakeBackend(lattice=LAT, start=START, faults={0: FakeFault("wrong_cell", state=wrong)})
    planner = BfsPlanner(LAT)
    result = make_runner(fake, planner=planner, log=RunLog(tmp_path / "r.jsonl")).run(
        START, GOAL, run_id="w"
    )
    assert result.outcome == "reached"
    assert planner.starts[1] == wrong
    first = events(tmp_path / "r.jsonl", "observed")[0]
    assert first["observation"]["state"] == list(wrong.as_tuple()) != first["planned"]
    assert result.moves_done > result.moves_planned


def test_a_backend_that_never_answers_times_out():
    fake = FakeBackend(lattice=LAT, start=START, faults={1: FakeFault("silent")})
    t0 = time.monotonic()
    result = make_runner(fake).run(START, GOAL, run_id="quiet")
    elapsed = time.monotonic() - t0
    seg = fake.segments[1]
    assert result.outcome == "failed" and result.reason == "backend_timeout"
    assert result.moves_done == 1 and result.final_state == apply(START, _move(fake, 0))
    assert elapsed < seg.duration_s + seg.settle_s + FAST.execute_margin_s + 1.0
    assert fake.stops == ["backend_timeout"]


def test_a_backend_that_ignores_its_timeout_cannot_hang_the_run():
    fake = FakeBackend(lattice=LAT, start=START, faults={0: FakeFault("hang")})
    try:
        t0 = time.monotonic()
        result = make_runner(fake).run(START, GOAL, run_id="hang")
        elapsed = time.monotonic() - t0
    finally:
        fake.release()
    seg = fake.segments[0]
    assert result.outcome == "failed" and result.reason == "backend_timeout"
    bound = seg.duration_s + seg.settle_s + FAST.execute_margin_s + FAST.execute_grace_s
    assert bound - 0.05 < elapsed < bound + 1.0


def test_the_backends_deadline_runs_on_the_injected_clock():
    fake = FakeBackend(lattice=LAT, start=START, faults={0: FakeFault("hang")})
    runner = make_runner(fake, clock=lambda: 100.0 * time.monotonic())  # 100 x the wall clock
    try:
        t0 = time.monotonic()
        result = runner.run(START, GOAL, run_id="fast-clock")
        elapsed = time.monotonic() - t0
    finally:
        fake.release()
    seg = fake.segments[0]
    assert result.outcome == "failed" and result.reason == "backend_timeout"
    bound = seg.duration_s + seg.settle_s + FAST.execute_margin_s + FAST.execute_grace_s
    assert elapsed < bound / 4
    assert result.time_s > bound  # the run is timed on the same clock


def test_cancel_between_moves_stops_the_backend():
    cancel = threading.Event()
    fake = FakeBackend(lattice=LAT, start=START)

    def on_status(status):
        if status.move_index == 2:
            cancel.set()

    result = make_runner(fake, on_status=on_status).run(START, GOAL, run_id="c", cancel=cancel)
    assert result.outcome == "cancelled" and result.moves_done == 2 and len(fake.segments) == 2
    assert fake.stops == ["cancelled"]


def test_cancel_during_a_segment():
    cancel = threading.Event()
    fake = FakeBackend(lattice=LAT, start=START, behaviour=FakeBehaviour(delay_s=5.0))
    threading.Timer(0.2, cancel.set).start()
    t0 = time.monotonic()
    result = make_runner(fake).run(START, GOAL, run_id="c2", cancel=cancel)
    assert result.outcome == "cancelled" and result.moves_done == 0
    assert time.monotonic() - t0 < 1.5 and fake.stops == ["cancelled"]


@pytest.mark.parametrize(
    "fault, reason",
    [
        (FakeFault("refuse", reason="estop latched"), "refused:estop latched"),
        (FakeFault("lost"), "backend_lost"),
        (FakeFault("fault", reason="supply loss"), "fault:supply loss"),
    ],
)
def test_backend_failures_end_the_run_with_their_reason(fault, reason):
    fake = FakeBackend(lattice=LAT, start=START, faults={2: fault})
    result = make_runner(fake).run(START, GOAL, run_id="f")
    assert result.outcome == "failed" and result.reason == reason and result.moves_done == 2


def test_no_plan_reports_the_planner_code():
    blocked = frozenset({LAT.cell_at(GOAL.x_m, GOAL.y_m)})
    result = make_runner(
        FakeBackend(lattice=LAT, start=START), planner=BfsPlanner(LAT, blocked=blocked)
    ).run(START, GOAL, run_id="np")
    assert (
        result.outcome == "failed"
        and result.reason == "no_plan:goal_blocked"
        and result.moves_done == 0
    )
    far = make_runner(FakeBackend(lattice=LAT, start=START), planner=BfsPlanner(LAT, radius=1)).run(
        START, GOAL, run_id="np2"
    )
    assert far.reason == "no_plan:unreachable"


def test_the_move_budget_bounds_a_run_that_never_progresses():
    fake = FakeBackend(
        lattice=LAT,
        start=START,
        faults={i: FakeFault("wrong_cell", state=START) for i in range(99)},
    )
    result = make_runner(fake).run(START, GOAL, run_id="b")
    assert result.outcome == "failed" and result.reason == "move_budget"
    assert result.moves_done == 3 * 6 + 6 == len(fake.segments)


def test_yaw_drift_is_trimmed_when_pivots_are_allowed(tmp_path):
    behaviour = FakeBehaviour(accumulate=True, yaw_per_move_rad=math.radians(4.0))
    fake = FakeBackend(lattice=LAT, start=START, behaviour=behaviour)
    far = Goal(3.0, 1.5)
    result = make_runner(fake, moves=("tumble", "pivot"), log=RunLog(tmp_path / "y.jsonl")).run(
        START, far, run_id="y"
    )
    assert result.outcome == "reached"
    trims = events(tmp_path / "y.jsonl", "trim")
    assert trims and all(abs(e["yaw_error_rad"]) > FAST.yaw_correct_rad for e in trims)
    assert all(
        abs(e["observation"]["yaw_error_rad"]) < FAST.yaw_stop_rad
        for e in events(tmp_path / "y.jsonl", "observed")
    )


def test_yaw_drift_stops_the_run_before_30_degrees_without_pivots(tmp_path):
    behaviour = FakeBehaviour(accumulate=True, yaw_per_move_rad=math.radians(4.0))
    fake = FakeBackend(lattice=LAT, start=START, behaviour=behaviour)
    result = make_runner(fake, log=RunLog(tmp_path / "y.jsonl")).run(
        START, Goal(3.0, 1.5), run_id="y2"
    )
    assert result.outcome == "failed" and result.reason == "yaw_drift"
    last = events(tmp_path / "y.jsonl", "observed")[-1]["observation"]["yaw_error_rad"]
    assert FAST.yaw_stop_rad <= abs(last) < math.radians(30.0)
    assert fake.stops == ["yaw_drift"]


def test_open_loop_follows_the_first_plan_blindly():
    slip = FakeBehaviour(short_fraction=1 / 3, accumulate=True)
    far = Goal(2.6, 1.2)
    planner = BfsPlanner(LAT)
    blind = make_runner(
        FakeBackend(lattice=LAT, start=START, behaviour=slip), planner=planner, closed_loop=False
    ).run(START, far, run_id="open")
    assert len(planner.starts) == 1 and blind.replans == 0
    assert blind.outcome == "failed" and blind.reason == "not_reached"
    assert blind.moves_done == blind.moves_planned
    closed = make_runner(FakeBackend(lattice=LAT, start=START, behaviour=slip)).run(
        START, far, run_id="closed"
    )
    assert closed.outcome == "reached"


def test_unverified_landings_assume_the_planned_state():
    faults = {i: FakeFault("unverified") for i in range(20)}
    result = make_runner(
        FakeBackend(lattice=LAT, start=START, faults=faults), closed_loop=False
    ).run(START, GOAL, run_id="blind")
    assert result.outcome == "reached" and result.moves_done == 6


class FallingBackend:
    """Lands every move with only two tips on the ground."""

    def __init__(self) -> None:
        self.stops: list[str] = []
        self.segments: list = []

    def execute(self, segment, *, timeout_s, cancel):
        self.segments.append(segment)
        tips = rest_tips(State.from_tuple(segment.end_state), LAT)
        state = protocol.RobotState(
            backend="test", t_s=0.0, tips_m=tips.tolist(), contacts=[True, True, False, False]
        )
        return SegmentOutcome("done", state=state, energy_j=42.0, energy_measured=True)

    def stop(self, reason):
        self.stops.append(reason)

    def latest_state(self):
        return None


def test_a_robot_that_stays_fallen_ends_the_run_after_its_rightings():
    """Found fallen after a move, the robot gets max_rightings manoeuvres (relax, then curls);
    one that stays fallen ends the run; with none allowed it ends at once."""
    backend = FallingBackend()
    result = make_runner(backend).run(START, GOAL, run_id="fall")
    assert result.outcome == "failed" and result.reason == "fallen" and "2 tips" in result.message
    assert "after 3 righting manoeuvres" in result.message
    assert result.energy_j == 4 * 42.0 and backend.stops == ["fallen"]
    assert [s.move.get("manoeuvre") for s in backend.segments[1:]] == ["relax", "curl", "curl"]
    backend = FallingBackend()
    none = replace(FAST, max_rightings=0)
    result = make_runner(backend, executor=none).run(START, GOAL, run_id="fall")
    assert result.outcome == "failed" and result.reason == "fallen" and result.energy_j == 42.0


class RightedBackend(FallingBackend):
    """Reports a fall after the first tumble; a righting manoeuvre stands it up again."""

    def execute(self, segment, *, timeout_s, cancel):
        self.segments.append(segment)
        righting = segment.move.get("type") == "righting"
        end = State.from_tuple(segment.end_state)
        tips = rest_tips(end, LAT)
        fallen = not righting and len(self.segments) == 1
        contacts = [True, True, False, False] if fallen else [i != end.up for i in range(4)]
        state = protocol.RobotState(
            backend="test", t_s=0.0, tips_m=tips.tolist(), contacts=contacts
        )
        return SegmentOutcome("done", state=state, energy_j=1.0, energy_measured=True)


def test_a_fallen_robot_is_righted_and_the_run_goes_on():
    backend = RightedBackend()
    log = NullLog(keep=1000)
    result = make_runner(backend, log=log).run(START, GOAL, run_id="up")
    assert result.outcome == "reached"
    assert [e["manoeuvre"] for e in log.events if e["event"] == "righting"] == ["relax"]


def test_measured_energy_replaces_the_cost_model():
    fake = FakeBackend(lattice=LAT, start=START, behaviour=FakeBehaviour(energy_j_per_move=55.0))
    result = make_runner(fake).run(START, GOAL, run_id="e")
    assert result.energy_j == pytest.approx(6 * 55.0)


def test_run_config_is_checked_up_front():
    with pytest.raises(BadInput, match="objective"):
        RunConfig(objective="fun")
    with pytest.raises(BadInput, match="moves"):
        RunConfig(moves=("hop",))
    with pytest.raises(BadInput, match="frequency"):
        RunConfig(frequency_hz=20.0)
    assert RunConfig(moves=["crawl", "tumble"]).moves == ("tumble", "crawl")
