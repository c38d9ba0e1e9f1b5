"""The run loop: plan -> one segment -> backend -> observe -> replan, until the goal.

Closed loop (default): every step plans from the *observed* state through the PlannerPort,
executes the first move only, and observes where the robot landed (tumbles land short: the
plan's next state is not where the robot is). Open loop follows the first plan blindly, for
backends that cannot observe. See docs/gait.md ("Run loop") for outcomes and reasons.
"""

from __future__ import annotations

import functools
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

from executor.motion.config import GaitConfig
from executor.motion.gait import check_frequency
from executor.motion.righting import manoeuvre_for, righting_segment
from executor.motion.segments import build_segment, build_trim_segment, timeout_for
from executor.robot.model import RobotModel
from executor.run.config import ExecutorConfig
from executor.run.figures import RunFigures
from executor.run.log import NullLog, RunLog
from executor.run.observe import Observation, observe_state
from executor.run.ports import BackendPort, PlannerPort, SegmentOutcome
from executor.run.recovery import (
    SideLever,
    SteerLever,
    escape_plan,
    landing_stroke,
    shifted_plan,
    with_landing,
)
from executor.wire import protocol
from lattice_planner.costs import CRAWL, PIVOT, TUMBLE, CostRates, move_costs
from lattice_planner.errors import BadInput, GoalBlocked, StartBlocked, TumbleError
from lattice_planner.lattice import Lattice, Move, State, Tumble, apply
from lattice_planner.plan import OBJECTIVES, Goal, Plan, parse_move_kinds
from lattice_planner.pose import Pose

Outcome = Literal["reached", "failed", "cancelled"]
#: observations a righting manoeuvre answers (and, mid-run in closed loop, off_lattice: a
#: footprint torn out of shape is a limb caught, a rigid one always snaps within tolerance)
RIGHTED = ("fallen", "mirrored")
_FAIL_BY_STATUS = {"timeout": "backend_timeout", "lost": "backend_lost"}
#: the fields of a segment, its outcome and a status that their run-log events record
_LOGGED_SEGMENT = (
    "segment_id",
    "kind",
    "move",
    "start_state",
    "end_state",
    "roles",
    "gamma_rad",
    "duration_s",
)
_LOGGED_OUTCOME = ("status", "reason", "verified", "energy_j")
_LOGGED_STATUS = (
    "move_index",
    "moves_total",
    "state",
    "xy_m",
    "energy_j",
    "time_s",
    "map_revision",
)


def _fields(obj: Any, names: tuple[str, ...]) -> dict[str, Any]:
    return {name: getattr(obj, name) for name in names}


@dataclass(frozen=True, kw_only=True)
class RunConfig:
    objective: str = "energy"
    moves: tuple[str, ...] = ("tumble", "pivot", "crawl")
    frequency_hz: float | None = None
    closed_loop: bool = True
    robot_id: str = protocol.DEFAULT_ROBOT
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise BadInput(
                f"objective must be one of {', '.join(OBJECTIVES)}, got {self.objective!r}"
            )
        object.__setattr__(self, "moves", parse_move_kinds(self.moves))
        if self.frequency_hz is not None:
            check_frequency(self.frequency_hz)
        protocol.validate_robot(self.robot_id)


@dataclass(frozen=True)
class RunResult:
    run_id: str
    outcome: Outcome
    reason: str = ""
    final_state: State | None = None
    energy_j: float = 0.0
    time_s: float = 0.0
    moves_done: int = 0
    moves_planned: int = 0
    replans: int = 0
    message: str = ""
    map_revision: int = 0
    time_base: protocol.TimeBase = "wall"
    energy_source: protocol.EnergySource = "model"
    #: False when the run ended during a move that was not seen to end (a cancel, a stop, a
    #: fault, a lost backend): a blind robot may stand in the move's start or end cell
    state_certain: bool = True

    def to_protocol(self, lattice: Lattice | None = None) -> protocol.Result:
        pose = None
        if self.final_state is not None and lattice is not None:
            pose = pose_msg(self.final_state, lattice)
        return protocol.Result(
            run_id=self.run_id,
            outcome=self.outcome,
            reason=self.reason,
            final_state=list(self.final_state.as_tuple()) if self.final_state else None,
            energy_j=self.energy_j,
            time_s=self.time_s,
            moves_done=self.moves_done,
            moves_planned=self.moves_planned,
            replans=self.replans,
            map_revision=self.map_revision,
            final_pose=pose,
            time_base=self.time_base,
            energy_source=self.energy_source,
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "run_id": self.run_id,
            "outcome": self.outcome,
            "reason": self.reason,
            "final_state": list(self.final_state.as_tuple()) if self.final_state else None,
            "energy_j": self.energy_j,
            "time_s": self.time_s,
            "moves_done": self.moves_done,
            "moves_planned": self.moves_planned,
            "replans": self.replans,
            "message": self.message,
            "map_revision": self.map_revision,
            "time_base": self.time_base,
            "energy_source": self.energy_source,
            "state_certain": self.state_certain,
        }


def pose_msg(state: State, lattice: Lattice) -> protocol.PoseMsg:
    """The wire's pose of a state (x, y, heading, up limb)."""
    pose = Pose.of(state, lattice)
    return protocol.PoseMsg(
        x_m=pose.x_m, y_m=pose.y_m, heading_deg=pose.heading_deg, up_limb=pose.up_limb
    )


def default_move_energy_j(kind: str, lattice: Lattice) -> float:
    """The spec's default (flat terrain) energy of one move, from lattice_planner.costs."""
    return _default_energy_j(kind, lattice.side_m)


@functools.lru_cache(maxsize=64)
def _default_energy_j(kind: str, side_m: float) -> float:
    column = {"tumble": TUMBLE, "pivot": PIVOT, "crawl": CRAWL}.get(kind)
    if column is None:
        return 0.0
    return move_costs(CostRates(), side_m=side_m, objective="energy").cheapest(column)


def planned_move_energy_j(plan: Plan, index: int) -> float:
    """Move ``index``'s share of the plan's energy, weighted by the spec's default move costs."""
    weights = [default_move_energy_j(m.type, plan.lattice) for m in plan.moves]
    total = sum(weights)
    if total <= 0 or plan.energy_j <= 0:
        return weights[index] if weights else 0.0
    return plan.energy_j * weights[index] / total


@dataclass
class _Run:
    run_id: str
    goal: Goal
    state: State
    figures: RunFigures
    cancel: threading.Event
    lattice: Lattice | None = None
    budget: int = 0
    moves_planned: int = 0
    moves_done: int = 0
    remaining: int = 0
    last_obs: Observation | None = None
    escapes: int = 0
    map_revision: int = 0  # of the current plan
    rightings: int = 0


class Runner:
    def __init__(
        self,
        *,
        planner: PlannerPort,
        backend: BackendPort,
        robot: RobotModel,
        gait: GaitConfig,
        config: RunConfig = RunConfig(),
        log: RunLog | NullLog | None = None,
        on_status: Callable[[protocol.Status], None] | None = None,
        on_observation: Callable[..., None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """``on_status(status)`` after each move; ``on_observation(obs, planned=state,
        move_index=i)`` after each landing is observed (a viewer's hooks: they must not raise,
        nor block). ``clock`` (seconds, monotonic) times the run and the backend's deadlines."""
        self.planner = planner
        self.backend = backend
        self.robot = robot
        self.gait = gait
        self.config = config
        self.log = log if log is not None else NullLog()
        self.on_status = on_status
        self.on_observation = on_observation
        self.clock = clock
        ex = config.executor
        #: landing control's side-bend and steering levers (used on flat level ground only)
        self._side_lever = SideLever(
            gain=ex.landing_side_gain, band=ex.landing_side_band, max_hz=ex.landing_side_max_hz
        )
        self._steer_lever = SteerLever(
            band=ex.landing_steer_band,
            yaw_per_bias_rad=ex.landing_steer_yaw_per_bias_rad,
            max_hz=ex.landing_steer_max_hz,
            yaw_weight=ex.landing_steer_yaw_weight,
        )

    # ------------------------------------------------------------------ public

    def run(
        self, start: State, goal: Goal, *, run_id: str, cancel: threading.Event | None = None
    ) -> RunResult:
        figures = RunFigures(clock=self.clock, t0_wall=self.clock())
        figures.start(self.backend.latest_state())
        run = _Run(run_id, goal, start, figures, cancel or threading.Event())
        self.log.event(
            "run_start",
            run=run_id,
            start=start,
            goal={"x_m": goal.x_m, "y_m": goal.y_m, "up_limb": goal.up_limb},
            closed_loop=self.config.closed_loop,
            objective=self.config.objective,
            moves=list(self.config.moves),
        )
        try:
            result = self._right_at_start(run) or self._loop(run)
        except BaseException as exc:
            self._stop_backend(f"executor error: {exc}")
            self.log.event("error", error=f"{type(exc).__name__}: {exc}")
            raise
        self.log.event("end", result=result.to_json())
        return result

    # ------------------------------------------------------------------ loop

    def _loop(self, run: _Run) -> RunResult:
        plan: Plan | None = None
        step = 0  # open loop: index into the first plan
        while True:
            if run.cancel.is_set():
                return self._cancelled(run)
            if run.lattice is not None and self._reached(run.state, run.goal, run.lattice):
                return self._end(run, "reached")
            if self.config.closed_loop or plan is None or self._map_changed(run):
                planned = self._plan(run)
                if isinstance(planned, RunResult):
                    return planned
                plan, step = planned, 0  # open loop: a new plan is walked from its start
            ended = self._step(run, plan, step)
            if ended is not None:
                return ended
            step += 1

    def _plan(self, run: _Run) -> Plan | RunResult:
        """A plan from the run's state (an escape out of a blocked cell), or the failed result."""
        try:
            plan = self.planner.plan(
                run.state,
                run.goal,
                moves=self.config.moves,
                objective=self.config.objective,
                timeout_s=self.config.executor.plan_timeout_s,
            )
        except TumbleError as exc:
            blocked = self._blocked_by_map(run, exc)
            if blocked is not None:
                return blocked
            escape = self._escape(run, exc)
            if escape is None:
                self.log.event("plan_failed", code=exc.code, message=exc.message, start=run.state)
                return self._end(run, "failed", f"no_plan:{exc.code}", exc.message)
            plan = escape
            run.figures.forget()
        self._note_plan(run, plan)
        return plan

    def _map_revision(self) -> int | None:
        """The planner's map revision now (None: a planner without revisions)."""
        revision = getattr(self.planner, "map_revision", None)
        return None if revision is None else int(revision)

    def _map_changed(self, run: _Run) -> bool:
        """Whether the map changed since the run's current plan (open loop replans then)."""
        revision = self._map_revision()
        return run.lattice is not None and revision is not None and revision != run.map_revision

    def _blocked_by_map(self, run: _Run, exc: TumbleError) -> RunResult | None:
        """Mid-run, a map update that blocks the goal cell, or the robot's own cell: stop safely
        and end with the code (``goal_blocked`` / ``start_blocked``); None for anything else."""
        if run.lattice is None:
            return None
        goal = isinstance(exc, GoalBlocked)
        if not goal and not (isinstance(exc, StartBlocked) and self._map_changed(run)):
            return None
        self._stop_backend(exc.code)
        self.log.event(
            "blocked_by_map",
            code=exc.code,
            message=exc.message,
            state=run.state,
            map_revision=self._map_revision(),
        )
        run.map_revision = self._map_revision() or run.map_revision
        return self._end(run, "failed", exc.code, exc.message)

    def _step(self, run: _Run, plan: Plan, step: int) -> RunResult | None:
        """One move of ``plan`` (its first, or move ``step`` in open loop); a final result or
        None to go on."""
        lattice = plan.lattice
        if self._reached(run.state, run.goal, lattice):
            return self._end(run, "reached")
        picked = self._pick_move(run, plan, step)
        if isinstance(picked, RunResult):
            return picked
        seg_start, move = picked
        spent = self._budget_spent(run)
        if spent is not None:
            return spent
        closed_loop = self.config.closed_loop
        run.figures.expect(plan, step=0 if closed_loop else step)
        seg = build_segment(
            run_id=run.run_id,
            index=run.moves_done,
            start=seg_start,
            move=move,
            lattice=lattice,
            robot=self.robot,
            gait=self._gait_for(
                run, seg_start, move, lattice, level=_level(plan, 0 if closed_loop else step)
            ),
            frequency_hz=self.config.frequency_hz,
            robot_id=self.config.robot_id,
        )
        energy = planned_move_energy_j(plan, 0 if closed_loop else step)
        rightings = run.rightings
        obs, failed = self._do_segment(
            run, seg, planned_end=apply(seg_start, move), energy_j=energy
        )
        if failed is not None:
            return failed
        if obs is not None and closed_loop:  # after a fall, any yaw is trimmed, none stops
            return self._guard_yaw(run, obs, lattice, stop=run.rightings == rightings)
        return None

    def _pick_move(self, run: _Run, plan: Plan, step: int) -> tuple[State, Move] | RunResult:
        """(start state, move) of the next segment, or the failed result when the plan has none."""
        if self.config.closed_loop:
            if not plan.moves:
                return self._end(
                    run,
                    "failed",
                    "no_plan:empty",
                    "the planner returned no moves but the goal is not reached",
                )
            run.remaining = len(plan.moves)
            return run.state, plan.moves[0]
        if step >= len(plan.moves):
            return self._end(
                run, "failed", "not_reached", "open loop: the plan ended away from the goal"
            )
        run.remaining = len(plan.moves) - step
        return plan.states[step], plan.moves[step]

    def _budget_spent(self, run: _Run) -> RunResult | None:
        if run.moves_done < run.budget:
            return None
        return self._end(
            run, "failed", "move_budget", f"{run.moves_done} moves done, budget {run.budget}"
        )

    def _escape(self, run: _Run, exc: TumbleError) -> Plan | None:
        """Mid-run, a robot observed in a blocked cell tumbles out of it (executor.run.recovery)."""
        ex = self.config.executor
        if (
            not isinstance(exc, StartBlocked)
            or run.lattice is None
            or not self.config.closed_loop
            or run.escapes >= ex.max_escapes
        ):
            return None
        plan = self._shift(run, exc)
        if plan is not None:
            return plan
        plan = escape_plan(
            self.planner,
            run.state,
            run.goal,
            moves=self.config.moves,
            objective=self.config.objective,
            timeout_s=ex.plan_timeout_s,
        )
        if plan is not None:
            run.escapes += 1
            self.log.event(
                "escape", state=run.state, move=plan.moves[0].to_json(), reason=exc.message
            )
        return plan

    def _shift(self, run: _Run, exc: TumbleError) -> Plan | None:
        """A plan from another cell the robot's measured footprint fits within the off-lattice
        tolerance (executor.run.recovery); the run's state moves there. None if there is none."""
        obs = run.last_obs
        if obs is None or not obs.centroid_xy_m or run.lattice is None:
            return None
        ex = self.config.executor
        plan = shifted_plan(
            self.planner,
            run.state,
            run.goal,
            lattice=run.lattice,
            centroid_xy_m=obs.centroid_xy_m,
            within_m=ex.off_lattice_fraction * run.lattice.side_m,
            moves=self.config.moves,
            objective=self.config.objective,
            timeout_s=ex.plan_timeout_s,
        )
        if plan is not None:
            run.escapes += 1
            self.log.event("shift", state=run.state, to=plan.states[0], reason=exc.message)
            run.state = plan.states[0]
        return plan

    def _gait_for(
        self, run: _Run, start: State, move: Any, lattice: Lattice, *, level: bool = True
    ) -> GaitConfig:
        """The gait with the stroke that lands the next tumble on its cell (closed loop only);
        the side bend, the steering and the measured reference step only on ``level`` ground,
        where they were measured (on 3 cm bumps at their ends they stopped tumbles:
        docs/gait.md)."""
        if not self.config.closed_loop or not isinstance(move, Tumble):
            return self.gait
        ex = self.config.executor
        if level:
            side, steer, reference = (
                self._side_lever,
                self._steer_lever,
                ex.landing_reference_step_m,
            )
        else:
            side, steer, reference = None, None, 0.0
        corr = landing_stroke(
            gait=self.gait,
            obs=run.last_obs,
            start=start,
            edge=move.edge,
            lattice=lattice,
            gain=ex.landing_gain,
            band=ex.landing_band,
            side=side,
            steer=steer,
            frequency_hz=self.config.frequency_hz,
            reference_step_m=reference,
        )
        if corr is None:
            return self.gait
        self.log.event(
            "landing_control",
            needed_m=corr.needed_m,
            step_m=corr.step_m,
            stroke_scale=corr.stroke_scale,
            side_scale=corr.side_scale,
            side_bias=corr.side_bias,
        )
        return with_landing(self.gait, corr)

    def _note_plan(self, run: _Run, plan: Plan) -> None:
        if run.lattice is not None and plan.map_revision != run.map_revision:
            self.log.event(
                "reroute",
                from_revision=run.map_revision,
                map_revision=plan.map_revision,
                state=run.state,
            )
        run.map_revision = plan.map_revision
        first = run.lattice is None
        if first:
            ex = self.config.executor
            run.lattice = plan.lattice
            run.moves_planned = len(plan.moves)
            run.budget = (
                int(math.ceil(ex.move_budget_factor * len(plan.moves))) + ex.move_budget_extra
            )
        changed = run.figures.note_plan(plan, first=first)
        self.log.event(
            "plan",
            start=plan.states[0],
            moves=[m.to_json() for m in plan.moves[:8]],
            n_moves=len(plan.moves),
            energy_j=plan.energy_j,
            time_s=plan.time_s,
            changed=changed,
            replans=run.figures.replans,
            budget=run.budget,
            map_revision=plan.map_revision,
            escape_moves=plan.stats.escape_moves,
        )

    def _do_segment(
        self,
        run: _Run,
        seg: protocol.Segment,
        *,
        planned_end: State,
        energy_j: float,
        phase: str = "running",
    ) -> tuple[Observation | None, RunResult | None]:
        """Execute, classify and observe one segment; returns (the observation if ok, a final
        result or None)."""
        assert run.lattice is not None
        outcome = self._send(run, seg)
        failed = self._outcome_failure(run, outcome)
        if failed is not None:
            return None, failed
        run.moves_done += 1
        run.figures.add_move(
            report=outcome.state,
            measured_j=outcome.energy_j if outcome.energy_measured else None,
            model_j=energy_j,
        )
        obs = self._observe(run.lattice, seg, outcome, planned_end)
        if obs.status in RIGHTED or (obs.status == "off_lattice" and self.config.closed_loop):
            righted = self._right(run, obs)  # a torn footprint: a limb caught, as in a fall
            if isinstance(righted, RunResult):
                return obs, righted
            obs = righted
        if obs.status == "off_lattice" and self.config.closed_loop:
            self._stop_backend("off_lattice")
            return obs, self._end(run, "failed", "off_lattice", obs.reason)
        run.state = obs.state if obs.state is not None and obs.status == "ok" else planned_end
        run.last_obs = obs if obs.status == "ok" else None
        self._status(run, phase, obs)
        return (obs if obs.status == "ok" else None), None

    # ------------------------------------------------------------------ righting

    def _right_at_start(self, run: _Run) -> RunResult | None:
        """A robot observed fallen before the run is righted first (None: it stands, or it was
        righted and the run goes on from its observed state)."""
        report = self.backend.latest_state()
        if report is None or not report.pose_observed or report.tips_m is None:
            return None
        lattice = getattr(self.planner, "lattice", None) or Lattice()
        obs = observe_state(report, lattice=lattice, config=self.config.executor)
        if obs.status not in RIGHTED:
            return None
        run.lattice = lattice
        righted = self._right(run, obs)
        run.lattice = None  # the first plan sets the lattice, the budget and the counts
        return righted if isinstance(righted, RunResult) else None

    def _right(self, run: _Run, obs: Observation) -> Observation | RunResult:
        """Righting manoeuvres (executor.motion.righting) until the robot stands on three tips
        in the shape of its footprint: its observation then (the run's state is its snapped
        state), or the failed result (``fallen`` / ``off_lattice``, what the robot still is)."""
        assert run.lattice is not None
        limit = self.config.executor.max_rightings
        if limit == 0 and obs.status == "off_lattice":
            self._stop_backend("off_lattice")
            return self._end(run, "failed", "off_lattice", obs.reason)
        for attempt in range(limit):
            if run.cancel.is_set():
                return self._cancelled(run)
            manoeuvre = manoeuvre_for(attempt)
            self.log.event("righting", attempt=attempt + 1, manoeuvre=manoeuvre, reason=obs.reason)
            seg = righting_segment(
                run_id=run.run_id,
                index=run.moves_done,
                guess=run.state,
                manoeuvre=manoeuvre,
                lattice=run.lattice,
                robot=self.robot,
                robot_id=self.config.robot_id,
            )
            outcome = self._send(run, seg)
            failed = self._outcome_failure(run, outcome)
            if failed is not None:
                return failed
            run.moves_done += 1
            run.rightings += 1
            run.figures.add_move(
                report=outcome.state,
                measured_j=outcome.energy_j if outcome.energy_measured else None,
                model_j=0.0,
            )
            obs = self._observe(run.lattice, seg, outcome, run.state)
            if obs.status not in (*RIGHTED, "off_lattice"):
                if obs.state is not None:
                    run.state = obs.state
                run.last_obs = None
                return obs
        reason = "off_lattice" if obs.status == "off_lattice" else "fallen"
        self._stop_backend(reason)
        return self._end(
            run,
            "failed",
            reason,
            f"{obs.reason}" + (f" after {limit} righting manoeuvres" if limit else ""),
        )

    def _send(self, run: _Run, seg: protocol.Segment) -> SegmentOutcome:
        """The segment to the backend and its outcome, both logged."""
        timeout = timeout_for(seg, margin_s=self.config.executor.execute_margin_s)
        self.log.event("segment", **_fields(seg, _LOGGED_SEGMENT), timeout_s=timeout)
        outcome = self._execute(seg, timeout, run.cancel)
        self.log.event("outcome", segment_id=seg.segment_id, **_fields(outcome, _LOGGED_OUTCOME))
        return outcome

    def _outcome_failure(self, run: _Run, outcome: SegmentOutcome) -> RunResult | None:
        """The run's end when the segment was not done (cancelled, refused, lost...), else None."""
        if outcome.status == "done":
            return None
        if outcome.status == "cancelled" or run.cancel.is_set():
            self._stop_backend("cancelled")
            return self._end(run, "cancelled", "cancelled", certain=False)
        reason = _FAIL_BY_STATUS.get(
            outcome.status, f"{outcome.status}:{outcome.reason or 'no reason given'}"
        )
        self._stop_backend(reason)
        return self._end(run, "failed", reason, outcome.reason, certain=False)

    def _observe(
        self, lattice: Lattice, seg: protocol.Segment, outcome: SegmentOutcome, planned_end: State
    ) -> Observation:
        """Where the robot landed after a done segment (logged, and handed to the viewer hook)."""
        obs = (
            observe_state(outcome.state, lattice=lattice, config=self.config.executor)
            if outcome.verified
            else Observation("unobserved", reason="the backend did not verify the landing")
        )
        self.log.event("observed", segment_id=seg.segment_id, planned=planned_end, observation=obs)
        self._callback(
            "observation", self.on_observation, obs, planned=planned_end, move_index=seg.index
        )
        return obs

    def _guard_yaw(
        self, run: _Run, obs: Observation, lattice: Lattice, *, stop: bool = True
    ) -> RunResult | None:
        ex = self.config.executor
        trims = 0
        while True:
            yaw = obs.yaw_error_rad
            if abs(yaw) >= ex.yaw_stop_rad and (stop or trims >= ex.max_trims_per_move):
                self._stop_backend("yaw_drift")
                return self._end(
                    run,
                    "failed",
                    "yaw_drift",
                    f"footprint yaw error {math.degrees(yaw):.1f} deg "
                    f"(limit {math.degrees(ex.yaw_stop_rad):.1f})",
                )
            can_trim = ex.yaw_correction == "trim" and "pivot" in self.config.moves
            if abs(yaw) <= ex.yaw_correct_rad or not can_trim or trims >= ex.max_trims_per_move:
                return None
            spent = self._budget_spent(run)
            if spent is not None:
                return spent
            if run.cancel.is_set():
                return self._cancelled(run)
            seg = build_trim_segment(
                run_id=run.run_id,
                index=run.moves_done,
                state=run.state,
                angle_rad=-yaw,
                lattice=lattice,
                robot=self.robot,
                gait=self.gait,
                frequency_hz=self.config.frequency_hz,
                robot_id=self.config.robot_id,
            )
            self.log.event("trim", yaw_error_rad=yaw, angle_rad=-yaw, state=run.state)
            energy = default_move_energy_j("pivot", lattice) * abs(yaw) / (2.0 * math.pi / 3.0)
            new_obs, failed = self._do_segment(
                run, seg, planned_end=run.state, energy_j=energy, phase="trim"
            )
            if failed is not None:
                return failed
            if new_obs is None:
                return None
            obs = new_obs
            trims += 1

    # ------------------------------------------------------------------ backend

    def _execute(
        self, seg: protocol.Segment, timeout_s: float, cancel: threading.Event
    ) -> SegmentOutcome:
        """backend.execute in a worker thread, so a backend that ignores its timeout cannot hang
        the run; the deadlines run on the injected clock."""
        grace = self.config.executor.execute_grace_s
        box: dict[str, Any] = {}

        def work() -> None:
            try:
                box["outcome"] = self.backend.execute(seg, timeout_s=timeout_s, cancel=cancel)
            except Exception as exc:  # an adapter bug must end the run, not the process
                box["error"] = exc

        worker = threading.Thread(target=work, name=f"execute-{seg.segment_id}", daemon=True)
        worker.start()
        deadline = self.clock() + timeout_s + grace
        cancelled_at: float | None = None
        while worker.is_alive():
            worker.join(0.01)
            now = self.clock()
            if cancel.is_set() and cancelled_at is None:
                cancelled_at = now
            if cancelled_at is not None and now - cancelled_at > grace and worker.is_alive():
                return SegmentOutcome("cancelled", reason="the backend did not confirm the cancel")
            if now > deadline and worker.is_alive():
                return SegmentOutcome(
                    "timeout", reason=f"no answer within {timeout_s + grace:.2f} s"
                )
        if "error" in box:
            err = box["error"]
            return SegmentOutcome("fault", reason=f"backend raised {type(err).__name__}: {err}")
        outcome = box.get("outcome")
        if not isinstance(outcome, SegmentOutcome):
            return SegmentOutcome(
                "fault", reason=f"backend returned {type(outcome).__name__}, not a SegmentOutcome"
            )
        return outcome

    def _stop_backend(self, reason: str) -> None:
        try:
            self.backend.stop(reason)
        except Exception as exc:
            self.log.event("stop_failed", reason=reason, error=f"{type(exc).__name__}: {exc}")

    # ------------------------------------------------------------------ results

    @staticmethod
    def _reached(state: State, goal: Goal, lattice: Lattice) -> bool:
        if state.cell != lattice.cell_at(goal.x_m, goal.y_m):
            return False
        return goal.up_limb is None or state.up == goal.up_limb

    def _status(self, run: _Run, phase: str, obs: Observation | None) -> None:
        assert run.lattice is not None
        xy = (
            obs.centroid_xy_m
            if obs is not None and obs.centroid_xy_m
            else run.lattice.centroid(run.state.cell)
        )
        figures = run.figures
        status = protocol.Status(
            run_id=run.run_id,
            move_index=run.moves_done,
            moves_total=run.moves_done + max(run.remaining - 1, 0),
            state=list(run.state.as_tuple()),
            xy_m=[float(xy[0]), float(xy[1])],
            energy_j=figures.energy_j,
            time_s=figures.time_s,
            phase=phase,
            map_revision=run.map_revision,
            pose=pose_msg(run.state, run.lattice),
            time_base=figures.time_base,
            energy_source=figures.energy_source,
        )
        self.log.event("status", **_fields(status, _LOGGED_STATUS), phase=phase)
        self._callback("status", self.on_status, status)

    def _callback(
        self, what: str, fn: Callable[..., None] | None, *args: Any, **kwargs: Any
    ) -> None:
        if fn is None:
            return
        try:
            fn(*args, **kwargs)
        except Exception as exc:  # a viewer must not stop the robot
            self.log.event(f"{what}_callback_failed", error=f"{type(exc).__name__}: {exc}")

    def _cancelled(self, run: _Run) -> RunResult:
        self._stop_backend("cancelled")
        return self._end(run, "cancelled", "cancelled")

    def _end(
        self,
        run: _Run,
        outcome: Outcome,
        reason: str = "",
        message: str = "",
        *,
        certain: bool = True,
    ) -> RunResult:
        figures = run.figures
        return RunResult(
            run_id=run.run_id,
            outcome=outcome,
            reason=reason,
            final_state=run.state,
            energy_j=figures.energy_j,
            time_s=figures.time_s,
            moves_done=run.moves_done,
            moves_planned=run.moves_planned,
            replans=figures.replans,
            message=message,
            map_revision=run.map_revision,
            time_base=figures.time_base,
            energy_source=figures.energy_source,
            state_certain=certain,
        )


def _level(plan: Plan, index: int) -> bool:
    """Whether move ``index`` of ``plan`` is on flat, level ground (true when the plan does not
    know its ground: a plan read from a document)."""
    if not plan.ground or index >= len(plan.ground):
        return True
    g = plan.ground[index]
    return g.terrain == "flat" and g.grade_deg == 0.0 and g.tilt_deg == 0.0
