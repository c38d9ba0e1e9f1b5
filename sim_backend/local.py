"""The simulator in-process: the sim process's code (SimService) minus Zenoh.

What the ``tumble.backends`` entry point ``sim`` names (pyproject.toml): the experiments
(executor.experiments.backends.open_backend) and the closed-loop tests reach the simulator
through it without importing this package. :meth:`LocalSim.open` builds the world of a
``WorldSpec`` and spawns the robot in its start state; :meth:`LocalSim.play` plays one segment
on sim time to its end (as fast as the CPU allows) and returns the segment's last event, whose
state carries the plant's cumulative eq. 9 energy. The executor's side turns that event into a
``SegmentOutcome`` (executor.experiments.backends.InProcessBackend): a backend never imports the
run loop.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable, Mapping

from executor.robot.pneumatic import PneumaticConfig, load_pneumatic
from executor.wire import protocol as P
from sim_backend.model import load_models
from sim_backend.pybullet_world import BulletWorld
from sim_backend.service import SimService

#: the events that end a segment
TERMINAL = ("segment_done", "segment_refused", "stopped", "fault")


class LocalSim:
    """One simulated robot in one world, played on the caller's thread."""

    def __init__(self, svc: SimService) -> None:
        self.svc = svc
        self.events: list[P.Event] = []
        self.sim_s = 0.0  # sim time played by segments (s)

    @classmethod
    def open(
        cls,
        *,
        world: P.WorldSpec,
        robot_file: str | None = None,
        seed: int = 0,
        sim_scale: Mapping[str, float] | None = None,
        sim_set: Mapping[str, float] | None = None,
        pneumatic: PneumaticConfig | None = None,
    ) -> LocalSim:
        """A sim of ``world`` with the robot spawned in its start state.

        ``sim_scale`` multiplies fields of the robot file's [sim] (``{"stiffness_scale": 1.03}``),
        ``sim_set`` replaces them (``{"spawn_yaw_jitter_rad": 0.05}``); ``seed`` seeds the spawn
        perturbations; ``pneumatic`` defaults to the robot file's [pneumatic].
        """
        robot, sim = load_models(robot_file)
        changes = {k: getattr(sim, k) * float(v) for k, v in (sim_scale or {}).items()}
        changes.update(dict(sim_set or {}))
        try:
            sim = dataclasses.replace(sim, **changes)
        except TypeError as exc:
            raise P.BadInput(f"[sim] override: {exc}") from None
        bullet = BulletWorld(robot=robot, sim=sim, world=world, seed=seed)
        try:
            bullet.spawn_from_world()
        except Exception:
            bullet.close()
            raise
        if pneumatic is None:
            pneumatic = load_pneumatic(robot_file)
        return cls.around(bullet, pneumatic=pneumatic)

    @classmethod
    def around(cls, world: BulletWorld, *, pneumatic: PneumaticConfig | None = None) -> LocalSim:
        """A sim over a world built by the caller (the robot file's [pneumatic] unless given)."""
        events: list[P.Event] = []
        svc = SimService(
            world=world,
            robot_name="r1",
            publish=lambda k, m: events.append(m) if k.endswith("/event") else None,
            pneumatic=pneumatic if pneumatic is not None else load_pneumatic(),
        )
        port = cls(svc)
        port.events = events
        return port

    def play(
        self,
        segment: P.Segment,
        *,
        cancel: threading.Event | None = None,
        until: Callable[[P.RobotState], bool] | None = None,
    ) -> P.Event | None:
        """Play ``segment`` to its end; the event that ended it (segment_done, segment_refused,
        stopped, fault), or None when ``cancel`` was set first.

        ``until(state)``, asked after every state period, stops the segment when it returns
        True (the robot relaxes; the ``stopped`` event's state is the one it stopped in).
        """
        n0 = len(self.events)
        t0 = self.svc.world.t_s
        self.svc.handle("segment", P.encode(segment))
        ended = None
        while self.svc.player.busy and (cancel is None or not cancel.is_set()):
            self.svc.play_step()
            if until is not None and self.svc.player.busy and until(self.svc.state()):
                self.svc.handle("stop", P.Stop(reason="until: the caller's condition holds"))
                break
        self.sim_s += self.svc.world.t_s - t0
        for ev in self.events[n0:]:
            if ev.kind in TERMINAL:
                ended = ev
        return ended

    def stop(self, reason: str) -> None:
        self.svc.handle("stop", P.Stop(reason=reason))

    def latest_state(self) -> P.RobotState:
        return self.svc.state()

    def close(self) -> None:
        self.svc.world.close()
