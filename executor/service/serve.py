"""``tumble serve``'s core: planner + executor of one robot on the Zenoh bus.

Answers ``tumble/<robot>/goal``, ``plan`` and ``cancel`` (queryables) and runs
accepted goals, one at a time, in a worker thread with the closed-loop
:class:`executor.run.runner.Runner` against whatever backend process is alive for
the robot (the backend port it is given, :class:`executor.service.backend.ZenohBackend`
in ``tumble serve``). Publishes ``status`` and ``result``; writes one JSONL run log per
run. Every request is answered, every refusal carries a code (docs/protocol.md), and
the class of the refusal decides it:

``bad_request`` (malformed or invalid message), ``busy`` (:class:`RobotBusy`: a run is
going on), ``no_backend`` (:class:`NoBackend`: no sim/hw/minimal backend alive),
``backend_conflict`` (:class:`BackendConflict`: more than one alive), ``estop``
(:class:`EStopEngaged`: the backend reports its e-stop engaged), ``fallen`` /
``off_lattice`` (:class:`RobotFallen` / :class:`RobotOffLattice`: the observed robot is
not on the lattice; a fallen one is refused only with ``[executor] max_rightings = 0``, else
the goal's run rights it first), the planner's ``start_blocked``, ``goal_blocked``, ``off_map``,
``unreachable``, ``timeout`` (also :class:`PlannerBusy`, and :class:`DeadlinePassed`: the
client's deadline passed while its query waited in line or was planned; such a goal is never
started), and for cancel ``not_running`` (:class:`NotRunning`) / ``unknown_run``
(:class:`UnknownRun`). Each query key has a bounded line (executor.wire.link): one more query is
refused ``busy`` at once. Refusals are logged at a bounded rate, with their count.
"""

from __future__ import annotations

import logging
import threading
import time
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from executor.motion.config import GaitConfig
from executor.robot.model import RobotModel
from executor.run.config import ExecutorConfig
from executor.run.log import RunLog, find_interrupted_runs
from executor.run.observe import observe_state
from executor.run.ports import BackendPort, PlannerPort, ServiceBackendPort
from executor.run.runner import RunConfig, Runner, RunResult, pose_msg
from executor.service.maps import MapService, Revision
from executor.service.memory import Remembered, StateMemory
from executor.wire import protocol as P
from executor.wire.link import Link, Reply
from executor.wire.ratelog import BoundedLog
from executor.wire.recording import claim_fresh_path
from lattice_planner.errors import BadInput, SearchTimeout, TumbleError, Unavailable
from lattice_planner.grid import OccupancyGrid
from lattice_planner.lattice import Lattice, State
from lattice_planner.plan import Goal, Plan, parse_move_kinds
from lattice_planner.pose import Pose
from lattice_planner.search.edit import EditReport

if TYPE_CHECKING:
    from executor.service.record import ServiceRecording

log = logging.getLogger("tumble.service")

QUERY_MARGIN_S = 5.0  # a client waits this much longer than the request's planning budget
#: a goal that comes while the robot still settles after a stop waits this long (s) for it
STILL_WAIT_S = 5.0
#: the answer to a query must be out this long before its deadline (its way back to the client)
REPLY_MARGIN_S = 0.1


# --------------------------------------------------------------------------- refusals


class RobotBusy(Unavailable):
    """A run is going on: the robot takes one goal at a time."""

    code = "busy"


class NoBackend(Unavailable):
    """No backend process (sim, hw, minimal) is alive for the robot."""

    code = "no_backend"


class BackendConflict(Unavailable):
    """More than one backend process is alive for the robot."""

    code = "backend_conflict"


class EStopEngaged(Unavailable):
    """The backend reports its e-stop engaged (latched until released)."""

    code = "estop"


class RobotFallen(Unavailable):
    """The observed robot has fallen (or is mirrored): it must be put back on the lattice."""

    code = "fallen"


class RobotStateUnknown(Unavailable):
    """A robot its backend cannot observe, whose last move was not seen to end."""

    code = "unknown_state"


#: what to do about a fallen robot, by backend role
FALLEN_HELP = {
    "sim": "restart `tumble sim` (it spawns the robot standing at --start)",
    "hw": "stand the robot on three tips by hand, on a lattice cell",
}


class RobotOffLattice(Unavailable):
    """The observed robot stands too far from any lattice state."""

    code = "off_lattice"


class NotRunning(Unavailable):
    """A cancel while no run is going on."""

    code = "not_running"


class UnknownRun(BadInput):
    """A cancel naming a run that is not the one going on."""

    code = "unknown_run"


class PlannerBusy(SearchTimeout):
    """The request's planning budget ran out while another request held the planner."""


class DeadlinePassed(SearchTimeout):
    """The client's deadline passed before the query could be answered: it is not started."""


def query_deadline(req: P.GoalRequest | P.PlanRequest, *, arrived_s: float) -> float:
    """When (time.monotonic()) the answer to ``req`` must be out: its own ``deadline_s`` from its
    arrival, else its planning budget plus the client's margin."""
    wait_s = req.deadline_s if req.deadline_s is not None else req.timeout_s + QUERY_MARGIN_S
    return arrived_s + wait_s - REPLY_MARGIN_S


def time_left_s(deadline: float, what: str) -> float:
    """Seconds left before ``deadline``; :class:`DeadlinePassed` when there are none."""
    left = deadline - time.monotonic()
    if left <= 0.0:
        raise DeadlinePassed(
            f"the {what} waited {-left + REPLY_MARGIN_S:.2f} s past its client's deadline; "
            f"not started"
        )
    return left


def _goal_refusal(code: str, text: str) -> P.GoalReply:
    return P.GoalReply(ok=False, error=P.ErrorBody(code=code, message=text))


def _cancel_refusal(code: str, text: str) -> P.CancelReply:
    return P.CancelReply(ok=False, error=P.ErrorBody(code=code, message=text))


def _error_body(exc: TumbleError) -> P.ErrorBody:
    return P.ErrorBody(code=exc.code, message=str(exc))


# --------------------------------------------------------------------------- the service


class LockedPlanner:
    """One planner shared by queries, runs and map edits (the search planner is not
    thread-safe)."""

    def __init__(self, planner: PlannerPort) -> None:
        self._planner = planner
        self._lock = threading.Lock()

    @property
    def map_revision(self) -> int:
        """The revision of the map the planner holds (0 for a planner that cannot be edited)."""
        return int(getattr(self._planner, "map_revision", 0))

    def edit(
        self,
        grid: OccupancyGrid,
        windows: Sequence[tuple[int, int, int, int]],
        *,
        revision: int,
        wait_s: float,
    ) -> EditReport:
        """Apply a map edit (``Planner.edit``) once no search holds the planner."""
        if not self._lock.acquire(timeout=wait_s):
            raise PlannerBusy(f"the planner stayed busy for {wait_s:g} s; the map was not edited")
        try:
            return self._planner.edit(grid, windows, revision=revision)  # type: ignore[attr-defined]
        finally:
            self._lock.release()

    def plan(
        self, start: State, goal: Goal, *, moves: tuple[str, ...], objective: str, timeout_s: float
    ) -> Plan:
        t0 = time.monotonic()
        if not self._lock.acquire(timeout=timeout_s):
            raise PlannerBusy(f"the planner stayed busy for {timeout_s:g} s")
        try:
            left = max(0.01, timeout_s - (time.monotonic() - t0))
            return self._planner.plan(start, goal, moves=moves, objective=objective, timeout_s=left)
        finally:
            self._lock.release()


@dataclass
class _ActiveRun:
    run_id: str
    cancel: threading.Event
    thread: threading.Thread | None = None
    log: RunLog | None = None
    role: str = ""


@dataclass(frozen=True)
class _Accepted:
    """A goal that passed every check, with what its run starts from."""

    request: P.GoalRequest
    moves: tuple[str, ...]
    goal: Goal
    start: State
    source: str  # "observed", "planned", "given", "remembered" or "fallen" (righted first)
    role: str  # the backend's role (sim, hw, minimal)
    plan: Plan


class Service:
    """Planner + executor of one robot; construct, then :meth:`start`; :meth:`close` at the end.

    ``planner`` plans on ``lattice``; ``backend`` is the port to the robot's backend
    process (``tumble serve`` gives it a :class:`executor.service.backend.ZenohBackend`).
    """

    def __init__(
        self,
        *,
        link: Link,
        planner: PlannerPort,
        lattice: Lattice,
        backend: ServiceBackendPort,
        robot: RobotModel,
        gait: GaitConfig,
        executor: ExecutorConfig,
        start: State,
        runs_dir: Path,
        recording: ServiceRecording | None = None,
        grid: OccupancyGrid | None = None,
        start_given: bool = False,
    ) -> None:
        """``grid``: the map ``planner`` was built on; with it (and a planner that can be
        edited) the service also takes map updates and serves its map (executor.service.maps).
        ``start_given``: ``start`` was given (``--start``), so what an earlier serve
        remembers of a blind robot (executor.service.memory) is not used."""
        self.link = link
        self.keys = link.keys
        self.planner = LockedPlanner(planner)
        self.lattice = lattice
        self.backend = backend
        self.robot = robot
        self.gait = gait
        self.executor = executor
        self.runs_dir = Path(runs_dir)
        self.recording = recording  # tumble serve --rrd: closed by close()
        self._lock = threading.Lock()
        self._state = start  # the last planned (or observed) state
        self._initial = start
        self._source = "given" if start_given else "planned"
        self._uncertain = ""  # why the state of a blind robot is not known ("" = it is)
        self._blind_role = ""  # the backend the blind state was planned on
        self.memory = StateMemory(self.runs_dir, robot=self.keys.robot, lattice=lattice)
        if not start_given:
            self._recall()
        self._run: _ActiveRun | None = None
        self._handles: list[Any] = []
        self._refusals = BoundedLog(log, level=logging.INFO, what="refusals")
        self.results: list[RunResult] = []
        self.maps: MapService | None = None
        if grid is not None and hasattr(planner, "edit"):
            self.maps = MapService(
                link=link, grid=grid, planner=self.planner, on_revision=self._on_revision
            )

    # ------------------------------------------------------------------ lifetime

    def start(self) -> None:
        try:
            self.runs_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BadInput(f"runs dir {self.runs_dir}: cannot create it ({exc})") from None
        self._handles = [
            self.link.queryable(self.keys.goal, self.on_goal, refuse=_goal_refusal, timed=True),
            self.link.queryable(self.keys.plan, self.on_plan, timed=True),
            self.link.queryable(self.keys.cancel, self.on_cancel, refuse=_cancel_refusal),
            self.link.declare_token("planner"),
        ]
        if self.maps is not None:
            self.maps.catch_up()  # updates sent while this serve was down
            self.maps.start()

    def close(self, *, join_s: float = 3.0) -> None:
        """Cancel a run that goes on (the backend is told to stop), wait for it, undeclare."""
        with self._lock:
            run = self._run
        if run is not None:
            run.cancel.set()
            self.backend.stop("tumble serve is shutting down")
            if run.thread is not None and run.thread.ident is not None:  # started
                run.thread.join(join_s)
        try:
            if self.maps is not None:
                self.maps.close()
            for h in self._handles:
                h.close()
            self.backend.close()
        finally:
            if self.recording is not None:
                self.recording.close()

    @property
    def current_run(self) -> str | None:
        with self._lock:
            return self._run.run_id if self._run else None

    # ------------------------------------------------------------------ state

    def _recall(self) -> None:
        """Start from what an earlier serve remembered of a blind robot; an unfinished run log
        of it makes the state uncertain."""
        remembered = self.memory.load()
        if remembered is not None:
            self._state, self._source = remembered.state, "remembered"
            self._uncertain = "" if remembered.certain else remembered.reason
            self._blind_role = remembered.backend
        mine = f"{self.keys.robot}-"
        for run in find_interrupted_runs(self.runs_dir):
            if run.run_id.startswith(mine):
                self._uncertain = (
                    f"the run {run.run_id} of an earlier tumble serve was interrupted after "
                    f"{run.moves_done} moves"
                )
                self._remember(certain=False, reason=self._uncertain)

    def _remember(self, *, certain: bool, reason: str = "") -> None:
        self.memory.save(
            Remembered(state=self._state, certain=certain, reason=reason, backend=self._blind_role)
        )

    def current_state(self, role: str | None = None) -> tuple[State, str]:
        """(state, source): observed from the backend's latest report, else the last planned
        state (source "planned", "given" for --start, "remembered" from an earlier serve).

        A robot observed fallen gives the last planned state with source "fallen" (the run
        rights it before it plans, executor.run.runner), or, with ``[executor] max_rightings``
        0, raises RobotFallen. Raises RobotOffLattice for an observed robot that cannot move, and
        RobotStateUnknown for a blind one whose last move was not seen to end. ``role``: the
        backend's; what an earlier serve remembered is for the backend it was planned on."""
        report = self.backend.latest_state()
        if report is not None and report.pose_observed and report.tips_m is not None:
            obs = observe_state(report, lattice=self.lattice, config=self.executor)
            if obs.ok and obs.state is not None:
                return obs.state, "observed"
            if obs.status in ("fallen", "mirrored") and self.executor.max_rightings > 0:
                with self._lock:  # the run rights it first (executor.run.runner), then plans
                    return self._state, "fallen"
            if obs.status in ("fallen", "mirrored"):
                what = FALLEN_HELP.get(report.backend, "stand it on three tips on a lattice cell")
                raise RobotFallen(
                    f"the robot has fallen ({obs.reason}); {what}, then send the goal again"
                )
            if obs.status == "off_lattice":
                raise RobotOffLattice(
                    f"the robot is off the lattice ({obs.reason}); move it onto a cell, then "
                    f"send the goal again"
                )
        with self._lock:
            if self._source == "remembered" and role and role != self._blind_role:
                return self._initial, "planned"  # remembered of another backend's robot
            if self._uncertain and report is not None and not report.pose_observed:
                raise RobotStateUnknown(
                    f"the robot's state is not known: {self._uncertain}, and backend "
                    f"{report.backend if report else '?'} cannot observe it. Restart tumble "
                    f"serve with --start X,Y --start-limbs A,B,C,U where it stands (or give it "
                    f"a pose source on {self.keys.pose})"
                )
            return self._state, self._source

    def _backend_blind(self) -> bool:
        """Whether the backend's latest report carries no pose (the rig without a pose source):
        then serve remembers the robot's states (executor.service.memory)."""
        report = self.backend.latest_state()
        return report is not None and not report.pose_observed

    def known_state(self) -> tuple[State, str]:
        """The last planned (or remembered, or given) state, whatever the backend says."""
        with self._lock:
            return self._state, self._source

    def _check_idle(self) -> None:
        with self._lock:
            if self._run is not None:
                raise RobotBusy(
                    f"robot {self.keys.robot} is busy with run {self._run.run_id} "
                    f"(cancel it first: tumble cancel --robot {self.keys.robot})"
                )

    def _backend_role(self) -> str:
        alive = self.backend.alive_backends()
        if not alive:
            raise NoBackend(
                f"no backend alive for robot {self.keys.robot} (start a sim or hw backend, "
                f"watched at {self.keys.alive_prefix}/<sim|hw|minimal>)"
            )
        if len(alive) > 1:
            raise BackendConflict(
                f"several backends alive for robot {self.keys.robot}: {', '.join(alive)}; "
                f"stop all but one"
            )
        return alive[0]

    def _check_backend_faults(self) -> None:
        """Refuse while the backend reports a latched e-stop (other faults: the backend refuses
        segments)."""
        report = self.backend.latest_state()
        if report is not None and "estop" in report.faults:
            raise EStopEngaged(
                f"backend {report.backend} has its e-stop engaged; release it first "
                f"(tumble estop --release: a signed EStop with engage false on "
                f"{self.keys.estop_release})"
            )

    def _wait_still(self, *, until: float = float("inf")) -> None:
        """Wait (at most STILL_WAIT_S, and not past ``until``, the query's deadline) while the
        backend reports the robot moving with no run going on: it relaxes to the rest pose after
        a stop."""
        deadline = min(time.monotonic() + STILL_WAIT_S, until)
        while True:
            report = self.backend.latest_state()
            if report is None or not report.moving:
                return
            if time.monotonic() > deadline:
                raise RobotBusy(
                    f"the robot is still moving {STILL_WAIT_S:g} s after its last run "
                    f"(settling after a stop); send the goal again when it rests"
                )
            time.sleep(0.05)

    # ------------------------------------------------------------------ queryables

    def on_goal(self, raw: bytes, *, arrived_s: float | None = None) -> P.GoalReply | Reply:
        """``arrived_s``: when the query arrived (time.monotonic(); default now)."""
        try:
            accepted = self._check_goal(raw, arrived_s=arrived_s or time.monotonic())
        except TumbleError as exc:  # a ProtocolError too: it is a BadInput
            self._refusals.note(exc.code, f"goal refused: {exc.code}: {exc}")
            return P.GoalReply(ok=False, error=_error_body(exc))
        return self._start_run(accepted)

    def _check_goal(self, raw: bytes, *, arrived_s: float) -> _Accepted:
        """Decode, check the deadline, robot and backend, and plan; raises the refusal."""
        req = P.decode(raw, P.GoalRequest)
        deadline = query_deadline(req, arrived_s=arrived_s)
        time_left_s(deadline, "goal")
        moves = parse_move_kinds(list(req.moves))
        goal = Goal(req.x_m, req.y_m, req.goal_up)
        self._check_idle()
        role = self._backend_role()
        self._check_backend_faults()
        self._wait_still(until=deadline)
        start, source = self.current_state(role)
        budget_s = min(req.timeout_s, time_left_s(deadline, "goal"))
        plan = self.planner.plan(
            start, goal, moves=moves, objective=req.objective, timeout_s=budget_s
        )
        time_left_s(deadline, "goal")  # a plan found too late is not started either
        return _Accepted(req, moves, goal, start, source, role, plan)

    def _start_run(self, accepted: _Accepted) -> P.GoalReply | Reply:
        req = accepted.request
        run_id = f"{self.keys.robot}-{time.strftime('%Y%m%dT%H%M%S')}-{uuid.uuid4().hex[:6]}"
        active = _ActiveRun(
            run_id=run_id,
            cancel=threading.Event(),
            role=accepted.role,
        )
        with self._lock:
            if self._run is not None:  # only the goal worker starts runs, so this cannot happen
                busy = RobotBusy("a run started meanwhile")
                return P.GoalReply(ok=False, error=_error_body(busy))
            self._run = active
        config = RunConfig(
            objective=req.objective,
            moves=accepted.moves,
            frequency_hz=req.frequency_hz,
            robot_id=self.keys.robot,
            executor=self.executor,
        )
        active.thread = threading.Thread(
            target=self._run_goal,
            name=f"run-{run_id}",
            daemon=True,
            args=(active, accepted, config),
        )
        log.info(
            "run %s accepted: %d moves from %s (%s) on backend %s",
            run_id,
            len(accepted.plan.moves),
            Pose.of(accepted.start, self.lattice).text(),
            accepted.source,
            accepted.role,
        )
        # the run starts once the reply is out (a busy run thread would delay the reply by a
        # GIL switch)
        return Reply(
            P.GoalReply(ok=True, run_id=run_id, moves_planned=len(accepted.plan.moves)),
            then=active.thread.start,
        )

    def on_plan(self, raw: bytes, *, arrived_s: float | None = None) -> dict:
        try:
            req = P.decode(raw, P.PlanRequest)
            deadline = query_deadline(req, arrived_s=arrived_s or time.monotonic())
            moves = parse_move_kinds(list(req.moves))
            goal = Goal(req.x_m, req.y_m, req.goal_up)
            start = (
                State.from_tuple(req.start) if req.start is not None else self.current_state()[0]
            )
            budget_s = min(req.timeout_s, time_left_s(deadline, "plan"))
            plan = self.planner.plan(
                start, goal, moves=moves, objective=req.objective, timeout_s=budget_s
            )
        except TumbleError as exc:  # a ProtocolError too: it is a BadInput
            self._refusals.note(f"plan {exc.code}", f"plan refused: {exc.code}: {exc}")
            return P.error_doc(exc.code, str(exc))
        return plan.to_json()

    def on_cancel(self, raw: bytes) -> P.CancelReply:
        try:
            req = P.decode(raw, P.CancelRequest) if raw.strip() else P.CancelRequest()
        except P.ProtocolError as exc:
            return P.CancelReply(ok=False, error=_error_body(exc))
        with self._lock:
            run = self._run
        try:
            run = self._run_to_cancel(run, req.run_id)
        except TumbleError as exc:
            return P.CancelReply(
                ok=False, run_id=run.run_id if run else None, error=_error_body(exc)
            )
        run.cancel.set()
        self.backend.stop("cancelled")
        log.info("run %s: cancel requested", run.run_id)
        return P.CancelReply(ok=True, run_id=run.run_id)

    def _run_to_cancel(self, run: _ActiveRun | None, run_id: str | None) -> _ActiveRun:
        if run is None:
            raise NotRunning(f"robot {self.keys.robot} has no run going on")
        if run_id is not None and run_id != run.run_id:
            raise UnknownRun(f"run {run_id} is not going on (the current run is {run.run_id})")
        return run

    # ------------------------------------------------------------------ runs

    def _run_goal(self, active: _ActiveRun, accepted: _Accepted, config: RunConfig) -> None:
        run_id = active.run_id
        runlog: RunLog | None = None
        try:
            runlog = self._open_run_log(run_id, accepted)
            with self._lock:
                active.log = runlog
            self._publish_started(run_id, accepted)
            runner = self._runner(config, runlog)
            result = runner.run(accepted.start, accepted.goal, run_id=run_id, cancel=active.cancel)
        except Exception as exc:  # a bug must end the run with a result, not kill the service
            log.exception("run %s failed inside the executor", run_id)
            result = RunResult(
                run_id=run_id,
                outcome="failed",
                reason="internal",
                final_state=self.current_state_or_none(),
                message=f"{type(exc).__name__}: {exc}",
                state_certain=False,
            )
        finally:
            with self._lock:
                active.log = None
            if runlog is not None:
                runlog.close()
        self._finish_run(result)

    def _open_run_log(self, run_id: str, accepted: _Accepted) -> RunLog:
        runlog = RunLog(claim_fresh_path(self.runs_dir / f"{run_id}.jsonl"), run_id=run_id)
        runlog.event(
            "service",
            robot=self.keys.robot,
            backend=accepted.role,
            start_source=accepted.source,
            client=accepted.request.client,
            plan=accepted.plan.to_json(),
        )
        return runlog

    def _publish_started(self, run_id: str, accepted: _Accepted) -> None:
        xy = self.lattice.centroid(accepted.start.cell)
        self._publish(
            self.keys.status,
            P.Status(
                run_id=run_id,
                move_index=0,
                moves_total=len(accepted.plan.moves),
                state=list(accepted.start.as_tuple()),
                xy_m=[float(xy[0]), float(xy[1])],
                phase="started",
                map_revision=accepted.plan.map_revision,
                pose=pose_msg(accepted.start, self.lattice),
            ),
        )

    def _runner(self, config: RunConfig, runlog: RunLog) -> Runner:
        """The run loop on the shared planner and the backend (both recorded with --rrd)."""
        planner: PlannerPort = self.planner
        backend: BackendPort = self.backend
        on_observation = None
        if self.recording is not None:
            planner, backend = self.recording.wrap(planner=self.planner, backend=self.backend)
            on_observation = self.recording.on_observation
        return Runner(
            planner=planner,
            backend=backend,
            robot=self.robot,
            gait=self.gait,
            config=config,
            log=runlog,
            on_status=self._on_status,
            on_observation=on_observation,
        )

    def _finish_run(self, result: RunResult) -> None:
        with self._lock:
            run = self._run
            if result.final_state is not None:
                self._state, self._source = result.final_state, "planned"
            if run is not None and self._backend_blind():
                self._blind_role = run.role
                self._uncertain = (
                    ""
                    if result.state_certain
                    else f"run {result.run_id} ended during a move ({result.reason})"
                )
                self._remember(certain=result.state_certain, reason=self._uncertain)
            self._run = None
            self.results.append(result)
        log.info(
            "run %s %s%s after %d moves",
            result.run_id,
            result.outcome,
            f" ({result.reason})" if result.reason and result.outcome != "reached" else "",
            result.moves_done,
        )
        self._publish(self.keys.result, result.to_protocol(self.lattice))

    def _on_revision(self, revision: Revision) -> None:
        """A new map revision: into the active run's log and the recording."""
        report = revision.report
        with self._lock:
            run = self._run
            runlog = run.log if run is not None else None
        if runlog is not None:
            runlog.event(
                "map_update",
                revision=revision.revision,
                patches=[] if revision.update is None else P.to_builtins(revision.update.patches),
                blocked=report.blocked.tolist(),
                freed=report.freed.tolist(),
                pixels=revision.pixels,
                seconds=revision.seconds,
                resynced_from=revision.resynced_from,
            )
        if self.recording is not None:
            self.recording.on_map_revision(revision)

    def current_state_or_none(self) -> State | None:
        with self._lock:
            return self._state

    def _on_status(self, status: P.Status) -> None:
        if status.state is not None:
            try:
                state = State.from_tuple(status.state)
            except BadInput:
                state = None
            if state is not None:
                with self._lock:
                    self._state, self._source = state, "planned"
                    run = self._run
                    if run is not None and self._backend_blind():  # if serve dies now: unknown
                        self._blind_role = run.role
                        self._remember(
                            certain=False,
                            reason=f"run {run.run_id} was going on (move {status.move_index} "
                            f"of {status.moves_total} done) when tumble serve stopped",
                        )
        self._publish(self.keys.status, status)

    def _publish(self, key: str, msg: Any) -> None:
        if self.recording is not None:
            self.recording.on_published(msg)
        try:
            self.link.publish(key, msg)
        except Exception as exc:  # a closing link at shutdown
            log.warning("could not publish on %s: %s", key, exc)
