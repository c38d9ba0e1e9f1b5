"""BackendPort over Zenoh: segments out on ``cmd/segment``, events and state back.

``execute`` publishes one Segment and waits for the backend's ``segment_done``,
``segment_refused``, ``fault`` or ``stopped`` event carrying the same
``segment_id``. It gives up with ``SegmentOutcome('lost', reason='backend_lost')``
when the backend's liveliness token disappears (a killed process: ~ms) or when
its state stream stalls for ``state_deadline_s`` (a frozen process whose socket
is still open; ``tumble serve`` passes ``[executor] backend_timeout_s``, 0.8 s),
whichever comes first. ``on_state`` / ``on_event`` see every state and event
received (``tumble serve --rrd`` records them); they must return quickly.

Only signed messages count (executor.wire.auth): each segment is sealed for the backend life
whose signed states the executor follows (``to``), and only that life's outcome ends it. A
backend lost mid-segment is owed a stop: the executor publishes ``cmd/stop`` again as soon as
the backend is back (its token returns, its states resume) and before the next segment.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

import msgspec

from executor.run.ports import TERMINAL, SegmentOutcome
from executor.wire import protocol as P
from executor.wire.auth import Origin
from executor.wire.link import Link

log = logging.getLogger("tumble.zenoh_backend")

#: liveliness roles that are backends (the processes that take cmd/segment)
BACKEND_ROLES = ("sim", "hw", "minimal")
POLL_S = 0.01
#: state-stream stall that loses a backend (the default of ExecutorConfig.backend_timeout_s)
STATE_DEADLINE_S = 0.8

class ZenohBackend:
    """The executor's view of whatever backend process is alive for the link's robot."""

    def __init__(
        self,
        *,
        link: Link,
        state_deadline_s: float = STATE_DEADLINE_S,
        roles: tuple[str, ...] = BACKEND_ROLES,
        on_state: Callable[[P.RobotState], None] | None = None,
        on_event: Callable[[P.Event], None] | None = None,
    ) -> None:
        if not (0.05 <= state_deadline_s <= 30.0):
            raise ValueError(f"state_deadline_s must be in [0.05, 30], got {state_deadline_s}")
        self.link = link
        self.keys = link.keys
        self.state_deadline_s = state_deadline_s
        self.roles = roles
        self._taps = {"state": on_state, "event": on_event}
        self._tap_failed: set[str] = set()
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self._alive: set[str] = set()
        self._state: P.RobotState | None = None
        self._state_at = 0.0
        self._events: dict[str, P.Event] = {}
        self._waiting: dict[str, str] = {}  # segment id -> the backend life it was sent to
        self._sender: str | None = None  # the backend life of the latest signed state
        self._stop_owed: str | None = None  # why a backend lost mid-segment is stopped first
        self._estop_at = 0.0
        self._handles = [
            link.subscribe(self.keys.state, P.RobotState, self._on_state, origin=True),
            link.subscribe(self.keys.event, P.Event, self._on_event, origin=True),
            link.subscribe(self.keys.estop, P.EStop, self._on_estop),
            link.watch_alive("*", self._on_alive),
        ]

    # ---------------------------------------------------------------- inputs

    def _on_state(self, msg: P.RobotState, origin: Origin | None) -> None:
        with self._cond:
            self._state = msg
            self._state_at = time.monotonic()
            if origin is not None:
                self._sender = origin.sender
            owed, self._stop_owed = self._stop_owed, None
        if owed is not None:  # the lost backend reports again: stop it before anything else
            self.stop(f"{owed}: stopped again now that the backend is back")
        self._tap("state", msg)

    def _on_event(self, ev: P.Event, origin: Origin | None) -> None:
        with self._cond:
            if ev.state is not None:
                self._state = ev.state
                self._state_at = time.monotonic()
                if origin is not None:
                    self._sender = origin.sender
            sent_to = self._waiting.get(ev.segment_id) if ev.segment_id is not None else None
            if (
                sent_to is not None
                and origin is not None
                and origin.sender == sent_to
                and ev.kind in TERMINAL
            ):
                self._events[ev.segment_id] = ev
            self._cond.notify_all()
        self._tap("event", ev)

    def _tap(self, kind: str, msg: object) -> None:
        """Hand a received message on; a failing listener is reported once and never stops the
        executor."""
        fn = self._taps[kind]
        if fn is None:
            return
        try:
            fn(msg)
        except Exception as exc:
            if kind not in self._tap_failed:
                self._tap_failed.add(kind)
                log.warning(
                    "the %s listener failed (%s: %s); the executor goes on (reported once)",
                    kind,
                    type(exc).__name__,
                    exc,
                )

    def _on_estop(self, msg: P.EStop) -> None:
        if msg.engage:
            with self._cond:
                self._estop_at = time.monotonic()
                self._cond.notify_all()

    def _on_alive(self, key: str, alive: bool) -> None:
        role = key.rsplit("/", 1)[-1]
        if role not in self.roles:
            return
        with self._cond:
            if alive:
                self._alive.add(role)
            else:
                self._alive.discard(role)
            self._cond.notify_all()
            owed = self._stop_owed if alive else None
        log.info("backend %s %s", role, "alive" if alive else "gone")
        if owed is not None:  # said again at its first state, should it miss this one
            self.stop(f"{owed}: stopped again now that the backend is back")

    # ---------------------------------------------------------------- queries

    def alive_backends(self) -> list[str]:
        with self._lock:
            return sorted(self._alive)

    def latest_state(self) -> P.RobotState | None:
        with self._lock:
            return self._state

    @property
    def backend_sender(self) -> str | None:
        """The backend life segments are sealed for (the sender of the latest signed state, or
        of the latest signed event that carried one)."""
        with self._lock:
            return self._sender

    def state_age_s(self) -> float:
        with self._lock:
            return time.monotonic() - self._state_at if self._state_at else float("inf")

    # ---------------------------------------------------------------- BackendPort

    def execute(
        self, segment: P.Segment, *, timeout_s: float, cancel: threading.Event
    ) -> SegmentOutcome:
        sid = segment.segment_id
        t0 = time.monotonic()
        with self._cond:
            # a backend that has just come up may not have reported yet: wait for it as long as
            # for a stalled one
            self._cond.wait_for(
                lambda: self._sender is not None or not self._alive, timeout=self.state_deadline_s
            )
            to = self._sender
            if not self._alive or to is None:
                if self._alive:
                    log.warning(
                        "no signed state from the backend yet: is its bus key the same as "
                        "ours (%s, fingerprint %s)?",
                        self.link.key.path,
                        self.link.key.fingerprint,
                    )
                return SegmentOutcome("lost", reason="backend_lost")
            self._waiting[sid] = to
            self._events.pop(sid, None)
            start_energy = self._state.energy_j if self._state is not None else None
            owed, self._stop_owed = self._stop_owed, None
        try:
            if owed is not None:  # a backend that came back is stopped before anything else
                self.stop(f"{owed}: stopped again before the next segment")
            sent = msgspec.structs.replace(segment, state_deadline_s=self.state_deadline_s)
            self.link.publish(self.keys.segment, sent, to=to)
            outcome = self._wait(segment, t0, timeout_s, cancel, start_energy)
        finally:
            with self._cond:
                self._waiting.pop(sid, None)
                self._events.pop(sid, None)
        if outcome.status == "lost":
            with self._cond:
                self._stop_owed = f"segment {sid} lost"
        return outcome

    def _wait(
        self,
        segment: P.Segment,
        t0: float,
        timeout_s: float,
        cancel: threading.Event,
        start_energy: float | None,
    ) -> SegmentOutcome:
        """Wait for the outcome of the segment just sent (an event, a loss, a stop, the time)."""
        sid = segment.segment_id
        while True:
            with self._cond:
                ev = self._events.pop(sid, None)
                if ev is None:
                    self._cond.wait(POLL_S)
                    ev = self._events.pop(sid, None)
                alive = bool(self._alive)
                last_state = max(self._state_at, t0)
                estopped = self._estop_at > t0
            if ev is not None:
                return SegmentOutcome.from_event(ev, start_energy_j=start_energy)
            now = time.monotonic()
            if cancel.is_set():
                self.stop("cancelled")
                return SegmentOutcome("cancelled", state=self.latest_state(), reason="cancelled")
            if estopped:
                return SegmentOutcome("stopped", state=self.latest_state(), reason="estop")
            if not alive:
                return SegmentOutcome("lost", reason="backend_lost")
            if now - last_state > self.state_deadline_s:
                log.warning("backend state stalled for %.2f s: lost", now - last_state)
                self.stop(f"segment {sid}: the backend's states stalled")
                return SegmentOutcome("lost", reason="backend_lost")
            if now - t0 > timeout_s:
                self.stop(f"segment {sid} timed out")
                return SegmentOutcome(
                    "timeout",
                    state=self.latest_state(),
                    reason=f"no outcome for segment {sid} within {timeout_s:g} s",
                )

    def stop(self, reason: str) -> None:
        try:
            self.link.publish(self.keys.stop, P.Stop(reason=reason), urgent=True)
        except Exception as exc:  # a closed link at shutdown
            log.warning("could not publish stop (%s): %s", reason, exc)

    def close(self) -> None:
        for h in self._handles:
            h.close()
