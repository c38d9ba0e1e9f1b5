"""Alternative schemas of GoalRequest and Segment, for bench_protocol.py only.

- pydantic v2 models equivalent to executor.wire.protocol's Structs: same fields,
  defaults, strictness (no str -> number coercion) and the same post-decode
  checks, so the comparison is like with like. pydantic is not a dependency.
- ``SegmentConstrained``: the msgspec Segment with its per-row checks moved
  into msgspec ``Meta`` constraints (row lengths, phi in [0, pi]) that the C
  decoder applies; only the t_s order stays in Python.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import msgspec

from executor.wire import protocol as P


def finite(name: str, *values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise ValueError(f"{name} must be finite, got {v}")


def _check_goal(goal) -> None:
    """The pydantic goal model's checks (the same rules as protocol.GoalRequest)."""
    if goal.v != P.SCHEMA_VERSION:
        raise ValueError(f"unsupported message version v={goal.v}")
    finite("goal x_m/y_m", goal.x_m, goal.y_m)
    if goal.goal_up is not None and goal.goal_up not in (0, 1, 2, 3):
        raise ValueError("goal_up must be 0..3")
    if not goal.moves:
        raise ValueError("moves must name at least one move kind")
    if goal.frequency_hz is not None and not (0.05 <= goal.frequency_hz <= 5.0):
        raise ValueError("frequency_hz must be in [0.05, 5]")
    if not (0.0 < goal.timeout_s <= 120.0):
        raise ValueError("timeout_s must be in (0, 120]")
    if len(goal.client) > 256:
        raise ValueError("client name longer than 256 characters")


def _check_segment(seg) -> None:
    """The pydantic segment model's cross-field checks (the same rules as protocol.Segment)."""
    n = len(seg.t_s)
    if n < 2:
        raise ValueError("a segment needs at least 2 samples")
    if len(seg.theta_rad) != n or len(seg.phi_rad) != n or len(seg.l_m) != n:
        raise ValueError("t_s, theta_rad, phi_rad and l_m must have the same number of samples")
    if len(seg.roles) != 4 or len(seg.gamma_rad) != 4:
        raise ValueError("roles and gamma_rad name the 4 limbs")
    if len(seg.start_state) != 7 or len(seg.end_state) != 7:
        raise ValueError("start_state and end_state are 7 integers")
    finite("frequency_hz/settle_s", seg.frequency_hz, seg.settle_s, *seg.gamma_rad)
    prev = -math.inf
    for t in seg.t_s:
        if not math.isfinite(t) or t <= prev:
            raise ValueError("t_s must be finite and strictly increasing")
        prev = t
    for row in seg.theta_rad:
        if len(row) != 4:
            raise ValueError("theta_rad rows have 4 values")
        finite("theta_rad", *row)
    for row in seg.phi_rad:
        if len(row) != 4:
            raise ValueError("phi_rad rows have 4 values")
        finite("phi_rad", *row)
        if any(p < -1e-9 or p > math.pi + 1e-9 for p in row):
            raise ValueError("phi_rad must lie in [0, pi]")
    for row in seg.l_m:
        if len(row) != 12:
            raise ValueError("l_m rows have 12 values")
        finite("l_m", *row)


def pydantic_models() -> tuple[type, type]:
    from pydantic import BaseModel, ConfigDict, Field, model_validator

    class Strict(BaseModel):
        model_config = ConfigDict(strict=True, frozen=True, extra="ignore")

    class GoalRequestPd(Strict):
        v: int = P.SCHEMA_VERSION
        x_m: float
        y_m: float
        goal_up: int | None = None
        objective: Literal["energy", "time", "moves"] = "energy"
        moves: list[Literal["tumble", "pivot", "crawl"]] = Field(
            default_factory=lambda: ["tumble", "pivot", "crawl"]
        )
        frequency_hz: float | None = None
        timeout_s: float = 5.0
        client: str = ""

        @model_validator(mode="after")
        def check(self) -> GoalRequestPd:
            _check_goal(self)
            return self

    class LatticePd(Strict):
        side: float
        origin: list[float]
        psi: float = 0.0

    class SegmentPd(Strict):
        v: int = P.SCHEMA_VERSION
        robot: str
        run_id: str
        segment_id: str
        index: int
        kind: Literal["tumble", "pivot", "crawl"]
        move: dict[str, Any]
        start_state: list[int]
        end_state: list[int]
        lattice: LatticePd
        roles: list[str]
        gamma_rad: list[float]
        frequency_hz: float
        settle_s: float
        t_s: list[float]
        theta_rad: list[list[float]]
        phi_rad: list[list[float]]
        l_m: list[list[float]]

        @model_validator(mode="after")
        def check(self) -> SegmentPd:
            _check_segment(self)
            return self

    return GoalRequestPd, SegmentPd


Row4 = Annotated[list[float], msgspec.Meta(min_length=4, max_length=4)]
Phi4 = Annotated[
    list[Annotated[float, msgspec.Meta(ge=-1e-9, le=math.pi + 1e-9)]],
    msgspec.Meta(min_length=4, max_length=4),
]
Row12 = Annotated[list[float], msgspec.Meta(min_length=12, max_length=12)]
State7 = Annotated[list[int], msgspec.Meta(min_length=7, max_length=7)]
Four = msgspec.Meta(min_length=4, max_length=4)


class SegmentConstrained(msgspec.Struct, frozen=True, kw_only=True):
    v: int = P.SCHEMA_VERSION
    robot: str
    run_id: str
    segment_id: str
    index: int
    kind: Literal["tumble", "pivot", "crawl"]
    move: dict[str, Any]
    start_state: State7
    end_state: State7
    lattice: P.LatticeMsg
    roles: Annotated[list[str], Four]
    gamma_rad: Annotated[list[float], Four]
    frequency_hz: float
    settle_s: float
    t_s: Annotated[list[float], msgspec.Meta(min_length=2)]
    theta_rad: list[Row4]
    phi_rad: list[Phi4]
    l_m: list[Row12]

    def __post_init__(self) -> None:
        if self.v != P.SCHEMA_VERSION:
            raise ValueError(f"unsupported message version v={self.v}")
        n = len(self.t_s)
        if len(self.theta_rad) != n or len(self.phi_rad) != n or len(self.l_m) != n:
            raise ValueError("t_s, theta_rad, phi_rad and l_m must have the same number of samples")
        t = self.t_s
        if not all(a < b for a, b in zip(t, t[1:], strict=False)):
            raise ValueError("t_s must be strictly increasing")
