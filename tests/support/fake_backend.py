"""An in-process backend for tests and dry runs: it lands the robot by geometry, no physics.

By default each segment lands exactly in its planned end state (ground tips on the end cell's
vertices, the up tip above the centroid). A :class:`FakeBehaviour` makes every move land short
along the travel direction and/or turn the footprint; with ``accumulate`` the fake carries its
true pose forward instead (the next tumble rolls over the *actual* edge, as the robot does, so
slip adds up). It reads the roles from the segment (tail, right, left), so a wrong role
assignment lands the robot elsewhere. :class:`FakeFault` scripts one call: land in a wrong
cell, never answer, hang (ignore even the timeout), refuse, lose the link, fault, or report
without a pose.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np

from executor.run.ports import SegmentOutcome
from executor.testing.pose import rest_tips, up_tip_height_m
from executor.wire.protocol import RobotState, Segment
from lattice_planner.errors import BadInput
from lattice_planner.lattice import Lattice, State

FaultKind = Literal["wrong_cell", "silent", "hang", "refuse", "lost", "fault", "unverified"]


@dataclass(frozen=True)
class FakeFault:
    kind: FaultKind
    state: State | None = None  # wrong_cell: where the robot lands
    reason: str = ""
    offset_xy_m: tuple[float, float] = (0.0, 0.0)  # wrong_cell: its tips moved by this

    def __post_init__(self) -> None:
        if self.kind == "wrong_cell" and self.state is None:
            raise BadInput("a wrong_cell fault needs the state the robot lands in")


@dataclass(frozen=True, kw_only=True)
class FakeBehaviour:
    short_fraction: float = 0.0  # of a step a / sqrt(3), against the travel direction
    yaw_per_move_rad: float = 0.0  # footprint turn added by every move
    accumulate: bool = False
    energy_j_per_move: float = 0.0  # > 0: reported as the measured energy of each move
    delay_s: float = 0.0  # wall time per segment (a cancel ends it early)

    def __post_init__(self) -> None:
        if not (0.0 <= self.short_fraction < 1.0):
            raise BadInput(f"short_fraction must be in [0, 1), got {self.short_fraction}")
        if self.delay_s < 0 or self.energy_j_per_move < 0:
            raise BadInput("delay_s and energy_j_per_move must be >= 0")


def _rotate_ground(tips: np.ndarray, up: int, angle_rad: float) -> np.ndarray:
    out = tips.copy()
    ground = [i for i in range(4) if i != up]
    g = tips[ground, :2].mean(axis=0)
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    rot = np.array([[c, -s], [s, c]])
    out[ground, :2] = (tips[ground, :2] - g) @ rot.T + g
    return out


def _up_of(tips: np.ndarray) -> int:
    return int(np.argmax(tips[:, 2]))


def _place_up(tips: np.ndarray, up: int, height_m: float) -> np.ndarray:
    out = tips.copy()
    ground = [i for i in range(4) if i != up]
    out[up, :2] = tips[ground, :2].mean(axis=0)
    out[up, 2] = height_m
    return out


class FakeBackend:
    """Implements executor.run.ports.BackendPort in process."""

    def __init__(
        self,
        *,
        lattice: Lattice,
        start: State,
        behaviour: FakeBehaviour = FakeBehaviour(),
        faults: Mapping[int, FakeFault] | None = None,
        name: str = "fake",
    ) -> None:
        self.lattice = lattice
        self.behaviour = behaviour
        self.faults = dict(faults or {})
        self.name = name
        self.segments: list[Segment] = []  # every segment received, in order
        self.stops: list[str] = []
        self._tips = rest_tips(start, lattice)
        self._seq = 0
        self._release = threading.Event()
        self._latest: RobotState | None = self._report(None)

    # ------------------------------------------------------------------ BackendPort

    def execute(
        self, segment: Segment, *, timeout_s: float, cancel: threading.Event
    ) -> SegmentOutcome:
        call = len(self.segments)
        self.segments.append(segment)
        fault = self.faults.get(call)
        if fault is not None and fault.kind in ("silent", "hang", "refuse", "lost", "fault"):
            return self._misbehave(fault, timeout_s=timeout_s, cancel=cancel)
        if self.behaviour.delay_s > 0 and cancel.wait(self.behaviour.delay_s):
            return SegmentOutcome("cancelled", state=self._latest, reason="cancelled mid-segment")
        if fault is not None and fault.kind == "wrong_cell":
            assert fault.state is not None
            self._tips = rest_tips(fault.state, self.lattice)
            self._tips[:, :2] += np.asarray(fault.offset_xy_m, dtype=float)
        else:
            self._tips = self._land(segment)
        report = self._report(segment.segment_id)
        self._latest = report
        energy = self.behaviour.energy_j_per_move
        if fault is not None and fault.kind == "unverified":
            blind = RobotState(
                backend=self.name,
                t_s=report.t_s,
                seq=report.seq,
                pose_observed=False,
                segment_id=segment.segment_id,
            )
            return SegmentOutcome(
                "done", state=blind, verified=False, energy_j=energy, energy_measured=energy > 0
            )
        return SegmentOutcome(
            "done", state=report, verified=True, energy_j=energy, energy_measured=energy > 0
        )

    def stop(self, reason: str) -> None:
        self.stops.append(reason)

    def latest_state(self) -> RobotState | None:
        return self._latest

    # ------------------------------------------------------------------ helpers

    def release(self) -> None:
        """Unblock a call stuck in a ``hang`` fault (tests call it on teardown)."""
        self._release.set()

    @property
    def tips_m(self) -> np.ndarray:
        return self._tips.copy()

    def _misbehave(
        self, fault: FakeFault, *, timeout_s: float, cancel: threading.Event
    ) -> SegmentOutcome:
        if fault.kind == "silent":
            if cancel.wait(timeout_s):
                return SegmentOutcome("cancelled", reason="cancelled while waiting for the backend")
            return SegmentOutcome("timeout", reason=f"no answer within {timeout_s:.2f} s")
        if fault.kind == "hang":
            self._release.wait(60.0)
            return SegmentOutcome("lost", reason="released after hanging")
        status = {"refuse": "refused", "lost": "lost", "fault": "fault"}[fault.kind]
        return SegmentOutcome(status, state=self._latest, reason=fault.reason or fault.kind)  # type: ignore[arg-type]

    def _report(self, segment_id: str | None) -> RobotState:
        self._seq += 1
        up = _up_of(self._tips)
        return RobotState(
            backend=self.name,
            t_s=time.monotonic(),
            seq=self._seq,
            tips_m=self._tips.tolist(),
            contacts=[i != up for i in range(4)],
            segment_id=segment_id,
        )

    def _land(self, seg: Segment) -> np.ndarray:
        b = self.behaviour
        kind = seg.move.get("type")
        if b.accumulate:
            tips = self._move_actual(seg, kind)
        else:
            tips = rest_tips(State.from_tuple(seg.end_state), self.lattice)
        up = _up_of(tips)
        ground = [i for i in range(4) if i != up]
        if b.short_fraction > 0 and kind in ("tumble", "crawl"):
            d = self._travel(tips) if b.accumulate else self._planned_travel(seg)
            tips[ground, :2] -= b.short_fraction * self.lattice.step_m * d
        if b.yaw_per_move_rad:
            tips = _rotate_ground(tips, up, b.yaw_per_move_rad)
        return _place_up(tips, up, up_tip_height_m(self.lattice.side_m))

    def _planned_travel(self, seg: Segment) -> np.ndarray:
        a = np.array(self.lattice.centroid(State.from_tuple(seg.start_state).cell))
        b = np.array(self.lattice.centroid(State.from_tuple(seg.end_state).cell))
        n = float(np.linalg.norm(b - a))
        return (b - a) / n if n > 1e-12 else np.zeros(2)

    def _travel(self, new_tips: np.ndarray) -> np.ndarray:
        """Unit vector from the old footprint's centroid to the new one's (before slip)."""
        old_up, new_up = _up_of(self._tips), _up_of(new_tips)
        old = self._tips[[i for i in range(4) if i != old_up], :2].mean(axis=0)
        new = new_tips[[i for i in range(4) if i != new_up], :2].mean(axis=0)
        d = new - old
        n = float(np.linalg.norm(d))
        return d / n if n > 1e-12 else np.zeros(2)

    def _move_actual(self, seg: Segment, kind: object) -> np.ndarray:
        tips = self._tips.copy()
        up = _up_of(tips)
        height = up_tip_height_m(self.lattice.side_m)
        if kind == "tumble":
            tail, head = seg.roles.index("tail"), seg.roles.index("head")
            right = tips[seg.roles.index("right"), :2]
            left = tips[seg.roles.index("left"), :2]
            e = (left - right) / np.linalg.norm(left - right)
            t = tips[tail, :2] - right
            landed = right + 2.0 * float(t @ e) * e - t  # the tail tip mirrored over the roll edge
            tips[head] = (landed[0], landed[1], 0.0)
            tips[tail, 2] = height
            return _place_up(tips, tail, height)
        if kind == "pivot":
            return _rotate_ground(tips, up, math.radians(120.0) * int(seg.move["dir"]))
        if kind == "trim":
            return _rotate_ground(tips, up, float(seg.move["angle_rad"]))
        if kind == "crawl":
            start, to = State.from_tuple(seg.start_state), seg.move["to"]
            a = np.array(self.lattice.centroid(start.cell))
            b = np.array(self.lattice.centroid((int(to[0]), int(to[1]), int(to[2]))))
            ground = [i for i in range(4) if i != up]
            tips[ground, :2] += b - a
            return _place_up(tips, up, height)
        raise BadInput(f"the fake backend cannot execute a {kind!r} move")
