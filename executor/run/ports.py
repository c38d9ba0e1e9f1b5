"""The executor's ports: what it needs from a planner and from a backend.

The run loop (executor.run.runner) talks only to these; the Zenoh adapter
(executor.service.backend) and the in-process fake (support.fake_backend)
implement :class:`BackendPort`; ``lattice_planner.search.planner.Planner`` satisfies
:class:`PlannerPort`. ``tumble serve`` (executor.service.serve) is handed a
:class:`ServiceBackendPort`: a backend port that also says which backends are alive.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Literal, Protocol

from executor.wire.protocol import Event, RobotState, Segment
from lattice_planner.lattice import State
from lattice_planner.plan import Goal, Plan

OutcomeStatus = Literal["done", "refused", "timeout", "lost", "cancelled", "fault", "stopped"]
#: a backend's events that end a segment, and the outcome each one means
TERMINAL: dict[str, OutcomeStatus] = {
    "segment_done": "done",
    "segment_refused": "refused",
    "fault": "fault",
    "stopped": "stopped",
}


@dataclass(frozen=True)
class SegmentOutcome:
    """What became of one segment.

    ``state`` is the backend's report at the end of the segment (tips, contacts);
    ``verified`` is False when the backend cannot observe the robot (the rig
    without a pose source): the executor then assumes the planned end state.
    ``energy_measured``: ``energy_j`` is the backend's own measurement of the move (else the
    executor prices the move with the cost model).
    """

    status: OutcomeStatus
    state: RobotState | None = None
    verified: bool = True
    reason: str = ""
    energy_j: float = 0.0
    energy_measured: bool = False

    @classmethod
    def from_event(cls, ev: Event, *, start_energy_j: float | None) -> SegmentOutcome:
        """The outcome a backend's terminal event reports (segment_done, segment_refused,
        fault, stopped); the move's energy is the state's cumulative energy less
        ``start_energy_j`` (the backend's figure before the segment, None if it had none)."""
        energy = 0.0
        end = ev.state.energy_j if ev.state is not None else None
        measured = end is not None and start_energy_j is not None
        if measured:
            energy = max(0.0, end - start_energy_j)  # type: ignore[operator]
        return cls(
            TERMINAL[ev.kind],
            state=ev.state,
            verified=ev.verified,  # type: ignore[arg-type]
            reason=ev.reason,
            energy_j=energy,
            energy_measured=measured,
        )


class BackendPort(Protocol):
    def execute(
        self, segment: Segment, *, timeout_s: float, cancel: threading.Event
    ) -> SegmentOutcome:
        """Send one segment and block until its outcome (never longer than ``timeout_s``)."""
        ...

    def stop(self, reason: str) -> None:
        """Tell the backend to stop now (idempotent)."""
        ...

    def latest_state(self) -> RobotState | None:
        """The backend's most recent state report, if any."""
        ...


class PlannerPort(Protocol):
    def plan(
        self, start: State, goal: Goal, *, moves: tuple[str, ...], objective: str, timeout_s: float
    ) -> Plan:
        """An optimal plan from ``start`` to ``goal``; raises lattice_planner.errors.NoPlan."""
        ...


class ServiceBackendPort(BackendPort, Protocol):
    """What ``tumble serve`` needs of its backend on top of :class:`BackendPort`."""

    def alive_backends(self) -> list[str]:
        """The roles (sim, hw, minimal) of the backend processes alive for the robot."""
        ...

    def close(self) -> None:
        """Stop listening to the backend (idempotent)."""
        ...
