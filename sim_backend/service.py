"""The sim process: Zenoh in, PyBullet world, state and events out.

Subscribes ``cmd/segment`` (raw, through executor.wire.backend's SegmentGate, so
a malformed or NaN segment is answered with a ``segment_refused`` event, never
dropped silently), ``cmd/stop`` and ``estop``; publishes ``state`` every
1 / sim.state_rate_hz of sim time while a segment plays (as fast as the CPU
allows, or paced to the wall clock with ``realtime``) and at
sim.idle_state_rate_hz of wall time while idle (simulating sim.idle_sim_rate of
real time so the robot keeps settling); and ``event``: ready, segment_started,
segment_done (with the observed state), segment_refused (with the reason),
stopped, estop, fault. It stops the segment when the executor's liveliness token goes away, and
when its own loop stalled for the segment's ``state_deadline_s`` (the executor has given up on
it by then). The liveliness token
``tumble/<robot>/alive/sim`` is held by the Link. One thread owns PyBullet;
Zenoh callbacks only queue messages.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from executor.robot.pneumatic import PneumaticConfig
from executor.wire import protocol as P
from executor.wire.backend import (
    EXECUTOR_GONE,
    EStopLatch,
    Ids,
    Refusal,
    SegmentGate,
    StallWatch,
    backend_event,
    stall_limit_s,
    stalled_text,
)
from sim_backend.player import Player, PneumaticReading
from sim_backend.pybullet_world import BulletWorld, Observation

log = logging.getLogger("tumble.sim")

BACKEND = "sim"
#: how long a map update waits for the sim thread to change the world
MAP_UPDATE_WAIT_S = 10.0


class SimBusy(P.Unavailable):
    """The sim could not change its world for a map update."""

    code = "sim_busy"


#: after a stop the robot counts as moving until no tip moves faster than this (m/s) over a
#: state period: measured, a stopped robot comes below it 2.2-2.9 s (sim) after the stop
SETTLED_TIP_SPEED_M_S = 0.01
#: ... or at the latest this long (s, sim) after the relax ramp
MAX_SETTLE_S = 10.0
#: a segment is done when its settle hold is over and the robot has come to rest: the hub
#: slower than this (m/s) over a state period. A tumble at 1.1 Hz is still rolling when its
#: 0.25 s settle ends (the hub at 0.1-0.4 m/s); observed then, it would be judged fallen
LANDED_HUB_SPEED_M_S = 0.02
#: ... or at the latest this long (s, sim) after the settle hold (the executor's default
#: execute margin is 2 s)
MAX_LANDING_WAIT_S = 1.0


def robot_state(
    obs: Observation,
    *,
    seq: int,
    moving: bool,
    segment_id: str | None,
    faults: list[str],
    plant: PneumaticReading | None = None,
) -> P.RobotState:
    """The wire state of an observation; ``plant`` adds the muscles' pressures, the supply, its
    flow and power, and the cumulative eq. 9 energy (the [pneumatic] convention)."""
    pneumatic: dict[str, Any] = {}
    if plant is not None:
        pneumatic = {
            "pressures_bar": [round(p, 4) for p in plant.pressures_bar],
            "supply_bar": plant.supply_bar,
            "flow_lpm": plant.flow_lpm,
            "power_w": plant.power_w,
            "energy_j": plant.energy_j,
            "energy_convention": plant.energy_convention,
        }
    return P.RobotState(
        backend=BACKEND,
        t_s=obs.t_s,
        seq=seq,
        pose_observed=True,
        base_pos_m=list(obs.base_pos_m),
        base_quat_xyzw=list(obs.base_quat_xyzw),
        tips_m=[[float(v) for v in row] for row in obs.tips_m],
        contacts=list(obs.contacts),
        tracking_err_rad=obs.tracking_err_rad,
        moving=moving,
        segment_id=segment_id,
        faults=list(faults),
        **pneumatic,
    )


class SimService:
    """Runs one world; ``publish(key, msg)`` is the only way out (a Link's, or a test's)."""

    def __init__(
        self,
        *,
        world: BulletWorld,
        robot_name: str,
        publish: Callable[[str, Any], None],
        realtime: bool = False,
        clock: Callable[[], float] = time.monotonic,
        tracker: Any = None,
        pneumatic: PneumaticConfig | None = None,
    ) -> None:
        """``tracker`` (executor.world.maps.WorldTracker, handed in by the CLI) turns map
        updates into world changes; without one, map updates are refused."""
        self.world = world
        self.tracker = tracker
        self.sim = world.sim
        self.keys = P.Keys(robot_name)
        self.publish = publish
        self.realtime = realtime
        self.clock = clock
        self.player = Player(robot=world.robot, sim=world.sim, pneumatic=pneumatic)
        self.gate = SegmentGate(robot_name, log=log, clock=clock)
        self.inbox: queue.Queue[tuple[str, Any]] = queue.Queue()
        self.estop = EStopLatch()
        self.faults: list[str] = []
        self.seq = 0
        self.settling = False  # relaxing after a stop: played like a segment, reported moving
        self._tips_before: np.ndarray | None = None
        self._hub_before: np.ndarray | None = None  # the hub at the last state period
        self.stall = StallWatch(clock)
        self._segment_since = 0.0  # clock() when the playing segment started
        self._quit = threading.Event()
        self._state_every = max(1, int(round(1.0 / (self.sim.state_rate_hz * self.sim.dt_s))))

    # ------------------------------------------------------------------ inputs (any thread)

    def on_segment_bytes(self, raw: bytes) -> None:
        self.inbox.put(("segment", raw))

    def on_stop(self, msg: P.Stop) -> None:
        self.inbox.put(("stop", msg))

    def on_estop(self, msg: P.EStop) -> None:
        self.inbox.put(("estop", msg))

    def on_executor_gone(self) -> None:
        self.inbox.put(("stop", P.Stop(reason=EXECUTOR_GONE)))

    def quit(self) -> None:
        self._quit.set()
        self.inbox.put(("quit", None))

    def on_map_update(self, raw: bytes) -> P.MapUpdateReply:
        """A map update (queryable handler, any thread): the world changes on the sim thread
        between two physics steps; the reply says what it did once it is done."""
        t0 = time.perf_counter()
        try:
            if self.tracker is None:
                raise P.BadInput("this sim was started without a map to follow")
            update = P.decode(raw, P.MapUpdate)
            change = self.tracker.change_for(update)
            done: dict[str, Any] = {}
            finished = threading.Event()
            self.inbox.put(("world", (update, change, done, finished)))
            if not finished.wait(MAP_UPDATE_WAIT_S):
                raise SimBusy(
                    f"the sim thread did not take the change within {MAP_UPDATE_WAIT_S:g} s"
                )
            if "error" in done:
                raise done["error"]
        except P.TumbleError as exc:
            log.warning("map update refused: %s: %s", exc.code, exc)
            return self.map_refusal(exc.code, str(exc), seconds=time.perf_counter() - t0)
        added, removed = done["counts"]
        return P.MapUpdateReply(
            ok=True,
            robot=self.keys.robot,
            role=BACKEND,
            revision=change.revision,
            pixels_changed=change.taken.pixels,
            resynced_from=change.taken.resynced_from,
            bodies_added=added,
            bodies_removed=removed,
            bodies_total=done["bodies"],
            regions_total=done["regions"],
            probe_heights_m=done["heights"],
            detail="" if change.taken.window is not None else "nothing changed",
            seconds=time.perf_counter() - t0,
        )

    def map_refusal(self, code: str, message: str, *, seconds: float = 0.0) -> P.MapUpdateReply:
        """A map update not taken (also the link's answer to an unsigned or a surplus one)."""
        return P.MapUpdateReply.refused(
            robot=self.keys.robot,
            role=BACKEND,
            revision=self.tracker.keeper.revision if self.tracker is not None else 0,
            code=code,
            message=message,
            seconds=seconds,
        )

    def _world_change(self, update: P.MapUpdate, change: Any, done: dict, finished: Any) -> None:
        """Sim thread: add and remove the bodies and regions of a map revision."""
        try:
            added, removed = self.world.edit_world(
                remove=change.remove, add=change.add, regions=change.regions
            )
            self.tracker.commit(change)
            done["counts"] = (added, removed)
            done["bodies"] = len(self.world.box_bodies)
            done["regions"] = len(self.world.regions)
            done["heights"] = [self._probe(p) for p in update.patches]
            log.info("map revision %d: %d boxes added, %d removed", change.revision, added, removed)
        except Exception as exc:  # a failed change is refused, never fatal
            done["error"] = exc if isinstance(exc, P.TumbleError) else SimBusy(f"{exc}")
        finally:
            finished.set()

    def _probe(self, patch: P.MapPatch) -> float:
        """Height of the world's surface at a patch's centre (0 on the floor)."""
        pts = [patch.box[:2], patch.box[2:]] if patch.box is not None else patch.polygon or []
        x = sum(p[0] for p in pts) / len(pts)
        y = sum(p[1] for p in pts) / len(pts)
        z, _ = self.world.height_at(x, y)
        return float(max(z, 0.0))

    # ------------------------------------------------------------------ outputs

    def state(self, obs: Observation | None = None) -> P.RobotState:
        self.seq += 1
        seg = self.player.segment
        obs = obs if obs is not None else self.world.observe()
        return robot_state(
            obs,
            seq=self.seq,
            moving=seg is not None or self.settling,
            segment_id=seg.segment_id if seg else None,
            faults=self.estop.faults + self.faults,
            plant=self.player.reading(obs.t_s),
        )

    def publish_state(self, obs: Observation | None = None) -> None:
        self.publish(self.keys.state, self.state(obs))

    def event(
        self,
        kind: str,
        *,
        about: Ids | None = None,
        reason: str = "",
        with_state: bool = False,
    ) -> None:
        self.publish(
            self.keys.event,
            backend_event(
                kind,
                backend=BACKEND,
                t_s=self.world.t_s,
                about=about,
                state=self.state() if with_state else None,
                reason=reason,
            ),
        )

    # ------------------------------------------------------------------ handling (sim thread)

    def handle(self, kind: str, payload: Any) -> None:
        if kind == "segment":
            self._segment(payload)
        elif kind == "stop":
            seg = self.player.stop(t_s=self.world.t_s)
            self._start_settling()
            why = payload.reason or "stop received"
            self.event(
                "stopped", about=seg, reason=why if seg else f"{why} (idle)", with_state=True
            )
        elif kind == "estop":
            self._estop(payload)
        elif kind == "world":
            self._world_change(*payload)

    def _segment(self, raw: bytes) -> None:
        seg = self.player.segment
        got = self.gate.take(
            raw,
            lambda new: self.player.start(new, t_s=self.world.t_s),
            estop=self.estop.refusal,
            fault=f"sim faulted: {', '.join(self.faults)}" if self.faults else None,
            busy=seg.segment_id if seg is not None else None,
        )
        if isinstance(got, Refusal):
            self.event("segment_refused", about=got, reason=got.reason)
        else:
            self._segment_since = self.clock()
            self._hub_before = None
            self.event("segment_started", about=got)

    def _estop(self, msg: P.EStop) -> None:
        text = self.estop.apply(msg)
        if not msg.engage:
            self.event("estop", reason=text)
            return
        seg = self.player.relax(t_s=self.world.t_s)
        self._start_settling()
        if seg is not None:
            self.event("stopped", about=seg, reason="estop", with_state=True)
        self.event("estop", reason=text, with_state=True)

    def _drain(self, timeout_s: float = 0.0) -> None:
        try:
            item = self.inbox.get(timeout=timeout_s) if timeout_s > 0 else self.inbox.get_nowait()
        except queue.Empty:
            return
        while True:
            kind, payload = item
            if kind != "quit":
                try:
                    self.handle(kind, payload)
                except Exception:  # a bad message never kills the process
                    log.exception("handling %s failed", kind)
            try:
                item = self.inbox.get_nowait()
            except queue.Empty:
                return

    # ------------------------------------------------------------------ stepping

    def advance(self, n_steps: int) -> None:
        """Step the physics n steps under the player's targets."""
        times = self.world.t_s + self.sim.dt_s * np.arange(1, n_steps + 1)
        self.world.run_table(self.player.joints_for(times))

    def _check_health(self, obs: Observation) -> None:
        obs_speed = obs.max_joint_speed_rad_s
        if obs_speed >= 0.95 * self.sim.max_joint_velocity_rad_s and "unstable" not in self.faults:
            self.faults.append("unstable")
            seg = self.player.relax(t_s=self.world.t_s)
            self.event(
                "fault",
                about=seg,
                reason=f"simulation unstable: a joint reached {obs_speed:.0f} rad/s",
                with_state=True,
            )

    def _start_settling(self) -> None:
        self.settling = True
        self._tips_before = None

    def _settled(self, obs: Observation) -> bool:
        """After a stop: the relax ramp is over and no tip moves faster than
        SETTLED_TIP_SPEED_M_S over the last state period (or MAX_SETTLE_S passed)."""
        before, self._tips_before = self._tips_before, np.asarray(obs.tips_m, dtype=float)
        if obs.t_s < self.player.relaxed_at_s or before is None:
            return False
        if obs.t_s > self.player.relaxed_at_s + MAX_SETTLE_S:
            return True
        period = self._state_every * self.sim.dt_s
        return float(np.abs(self._tips_before - before).max()) < SETTLED_TIP_SPEED_M_S * period

    def _stop_if_stalled(self) -> bool:
        """Stop the playing segment when this loop stalled past its state deadline."""
        seg = self.player.segment
        if seg is None:
            return False
        stall_s = self.stall.stalled(since_s=self._segment_since, limit_s=stall_limit_s(seg))
        if stall_s is None:
            return False
        seg = self.player.stop(t_s=self.world.t_s)
        self._start_settling()
        self.event("stopped", about=seg, reason=stalled_text(stall_s), with_state=True)
        return True

    def _come_to_rest(self, obs: Observation) -> bool:
        """The hub moved slower than LANDED_HUB_SPEED_M_S over the last state period (or
        MAX_LANDING_WAIT_S passed since the segment's settle hold ended)."""
        hub = np.asarray(obs.base_pos_m, dtype=float)
        before, self._hub_before = self._hub_before, hub
        if obs.t_s > self.player.end_s + MAX_LANDING_WAIT_S:
            return True
        if before is None:
            return False
        period = self._state_every * self.sim.dt_s
        return float(np.linalg.norm(hub - before)) < LANDED_HUB_SPEED_M_S * period

    def play_step(self) -> None:
        """One state period of an active segment (or of the relax after a stop), then state
        (and the done event when the segment ends and the robot has come to rest)."""
        self.advance(self._state_every)
        obs = self.world.observe()
        self._check_health(obs)
        if self.settling and (self.player.busy or self._settled(obs)):
            self.settling = False
        self.publish_state(obs)
        landed = self._come_to_rest(obs)
        if self.player.finished(self.world.t_s) and landed:
            seg = self.player.finish()
            if seg is not None:
                self.event("segment_done", about=seg, with_state=True)

    def run(self, *, max_wall_s: float = math.inf) -> None:
        """Serve until :meth:`quit` (or ``max_wall_s``)."""
        self.event("ready", with_state=True)
        start = self.clock()
        idle_period = 1.0 / self.sim.idle_state_rate_hz
        idle_steps = max(1, int(round(self.sim.idle_sim_rate * idle_period / self.sim.dt_s)))
        pace_wall = self.clock()
        pace_sim = self.world.t_s
        was_busy = False
        while not self._quit.is_set() and self.clock() - start < max_wall_s:
            self._drain()
            self.stall.beat()
            if self.player.busy and self._stop_if_stalled():
                continue
            if self.player.busy or self.settling:
                if not was_busy:
                    pace_wall = self.clock()
                    pace_sim = self.world.t_s
                    was_busy = True
                self.play_step()
                if self.realtime:
                    ahead = (self.world.t_s - pace_sim) - (self.clock() - pace_wall)
                    if ahead > 0:
                        self._quit.wait(ahead)
                continue
            was_busy = False
            t0 = self.clock()
            self.advance(idle_steps)
            self.publish_state()
            self._drain(max(0.0, idle_period - (self.clock() - t0)))
        seg = self.player.stop(t_s=self.world.t_s)
        self.event("stopped", about=seg, reason="sim shutting down")
