"""THE wire protocol: key expressions and message schemas (JSON, versioned by ``v``).

Every process that talks over Zenoh uses this module and nothing else to name keys and to encode /
decode messages. Messages are msgspec Structs: decoding validates types, required fields and value
ranges; anything wrong raises :class:`ProtocolError` with a reason, never a bare traceback. See
docs/protocol.md.
"""

from __future__ import annotations

import itertools
import math
import re
import zlib
from typing import Any, Literal, TypeVar

import msgspec

from lattice_planner.errors import BadInput, TumbleError, Unavailable  # the one error hierarchy

__all_errors__ = (BadInput, TumbleError, Unavailable)  # re-exported for the backends

SCHEMA_VERSION = 1
MAX_MESSAGE_BYTES = 8 * 1024 * 1024
DEFAULT_ROBOT = "r1"
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"

_ROBOT_RE = re.compile(r"^[A-Za-z0-9_\-]{1,64}$")


class ProtocolError(BadInput, ValueError):
    """A message that cannot be accepted (code ``bad_request``); the message says why."""


# --------------------------------------------------------------------------- keys


def validate_robot(name: object) -> str:
    if not isinstance(name, str) or not _ROBOT_RE.match(name):
        raise ProtocolError(f"robot name {name!r} must be 1-64 characters of A-Z a-z 0-9 _ -")
    return name


class Keys:
    """Key expressions of one robot: ``tumble/<robot>/...``."""

    def __init__(self, robot: str = DEFAULT_ROBOT) -> None:
        self.robot = validate_robot(robot)
        self.base = base = f"tumble/{self.robot}"
        self.goal = f"{base}/goal"  # queryable: GoalRequest -> GoalReply
        self.plan = f"{base}/plan"  # queryable: PlanRequest -> plan JSON | error JSON
        self.cancel = f"{base}/cancel"  # queryable: CancelRequest -> CancelReply
        self.status = f"{base}/status"  # pub: Status
        self.result = f"{base}/result"  # pub: Result
        self.segment = f"{base}/cmd/segment"  # pub executor -> backend: Segment
        self.stop = f"{base}/cmd/stop"  # pub: Stop
        self.estop = f"{base}/estop"  # pub: EStop engage (anyone allowed, no code needed)
        self.estop_release = f"{base}/estop/release"  # pub operator: EStop release (signed)
        self.state = f"{base}/state"  # pub backend: RobotState (20-100 Hz)
        self.event = f"{base}/event"  # pub backend: Event
        self.pose = f"{base}/pose"  # pub pose source (mocap, camera): Pose
        self.map = f"{base}/map"  # queryable serve: MapRequest -> MapDoc (the current map)
        self.map_update = f"{base}/map/update"  # queryable serve, sim: MapUpdate -> MapUpdateReply
        self.alive_prefix = f"{base}/alive"

    def alive(self, role: str) -> str:
        """Liveliness token of a process: planner, executor, sim, hw, ..."""
        return f"{self.alive_prefix}/{role}"


#: every robot's map-update queryable (one update reaches every serve and sim on the bus)
ALL_MAP_UPDATES = "tumble/*/map/update"
#: every serve's map queryable (a serve that missed revisions asks them all)
ALL_MAPS = "tumble/*/map"


def map_update_key(robot: str | None) -> str:
    """The map-update key of one robot, or of every robot (None)."""
    return ALL_MAP_UPDATES if robot is None else Keys(robot).map_update


def map_key(robot: str | None) -> str:
    """The map key of one robot's serve, or of every serve (None)."""
    return ALL_MAPS if robot is None else Keys(robot).map


# --------------------------------------------------------------------------- helpers


def _finite(name: str, *values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise ValueError(f"{name} must be finite, got {v}")


def _shape(name: str, values: list | None, n: int) -> None:
    if values is not None and len(values) != n:
        raise ValueError(f"{name} must have {n} values, got {len(values)}")


def _rows(
    name: str, rows: list[list[float]], n: int, bounds: tuple[float, float, str] | None = None
) -> None:
    """Every row has ``n`` finite values.

    With ``bounds`` (low, high, text) each value lies in [low, high].
    """
    for row in rows:
        if len(row) != n:
            raise ValueError(f"{name} rows have {n} values")
        _finite(name, *row)
        if bounds is not None and any(p < bounds[0] or p > bounds[1] for p in row):
            raise ValueError(f"{name} must lie in {bounds[2]}")


def _check_goal(
    goal_up: int | None,
    moves: list,
    timeout_s: float,
    frequency_hz: float | None = None,
    deadline_s: float | None = None,
) -> None:
    if goal_up is not None and goal_up not in (0, 1, 2, 3):
        raise ValueError(f"goal_up must be 0..3, got {goal_up}")
    if not moves:
        raise ValueError("moves must name at least one move kind")
    if frequency_hz is not None and not (0.05 <= frequency_hz <= 5.0):
        raise ValueError(f"frequency_hz must be in [0.05, 5], got {frequency_hz}")
    if not (0.0 < timeout_s <= 120.0):
        raise ValueError(f"timeout_s must be in (0, 120], got {timeout_s}")
    if deadline_s is not None and not (0.0 < deadline_s <= 600.0):
        raise ValueError(f"deadline_s must be in (0, 600], got {deadline_s}")


class _Msg(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=False):
    v: int = SCHEMA_VERSION

    def __post_init__(self) -> None:  # the version first, then the message's own checks
        if self.v != SCHEMA_VERSION:
            raise ValueError(
                f"unsupported message version v={self.v} (this side speaks v={SCHEMA_VERSION})"
            )
        self._check()

    def _check(self) -> None:
        pass


class ErrorBody(msgspec.Struct, frozen=True):
    code: str
    message: str


# --------------------------------------------------------------------------- client <-> service

MoveKind = Literal["tumble", "pivot", "crawl"]
Objective = Literal["energy", "time", "moves"]


class GoalRequest(_Msg, frozen=True):
    x_m: float
    y_m: float
    goal_up: int | None = None
    objective: Objective = "energy"
    moves: list[MoveKind] = msgspec.field(default_factory=lambda: ["tumble", "pivot", "crawl"])
    frequency_hz: float | None = None
    timeout_s: float = 5.0
    client: str = ""
    #: seconds after sending within which the client wants the reply (it waits no longer): a
    #: goal that cannot be answered by then is answered ``timeout`` and never started; None: the
    #: service gives it ``timeout_s`` + its query margin, from when the query arrived
    deadline_s: float | None = None

    def _check(self) -> None:
        _finite("goal x_m/y_m", self.x_m, self.y_m)
        _check_goal(self.goal_up, self.moves, self.timeout_s, self.frequency_hz, self.deadline_s)
        if len(self.client) > 256:
            raise ValueError("client name longer than 256 characters")


class GoalReply(_Msg, frozen=True):
    ok: bool
    run_id: str | None = None
    moves_planned: int = 0
    error: ErrorBody | None = None


class PlanRequest(_Msg, frozen=True):
    """Plan only; ``start`` = (m, n, p, A, B, C, U), default the robot's current state."""

    x_m: float
    y_m: float
    start: list[int] | None = None
    goal_up: int | None = None
    objective: Objective = "energy"
    moves: list[MoveKind] = msgspec.field(default_factory=lambda: ["tumble", "pivot", "crawl"])
    timeout_s: float = 5.0
    deadline_s: float | None = None  # as GoalRequest.deadline_s

    def _check(self) -> None:
        _finite("plan x_m/y_m", self.x_m, self.y_m)
        if self.start is not None and len(self.start) != 7:
            raise ValueError("start must be 7 integers (m, n, p, A, B, C, U)")
        _check_goal(self.goal_up, self.moves, self.timeout_s, deadline_s=self.deadline_s)


class CancelRequest(_Msg, frozen=True):
    run_id: str | None = None  # None: whatever runs


class CancelReply(_Msg, frozen=True):
    ok: bool
    run_id: str | None = None
    error: ErrorBody | None = None


#: the clock a run's ``time_s`` is measured on: the backend's (sim time for the simulator, wall
#: time for the rig and the others), or the executor's wall clock when no backend time is known
TimeBase = Literal["sim", "wall"]
#: where a run's ``energy_j`` comes from: the backend's measurement of every move, the cost model
#: for every move, or some of each
EnergySource = Literal["backend", "model", "mixed"]
#: backends whose clock (RobotState.t_s) is simulated time
SIMULATED_CLOCKS = ("sim",)


def time_base_of(backend: str | None) -> TimeBase:
    """The time base of a backend's ``t_s``: ``sim`` for the simulator, ``wall`` otherwise."""
    return "sim" if backend in SIMULATED_CLOCKS else "wall"


class PoseMsg(msgspec.Struct, frozen=True):
    """Where a robot stands, as a person reads it: the footprint centroid (m), the heading
    (the state's yaw, degrees CCW from +x, docs/lattice_spec.md) and the up limb."""

    x_m: float
    y_m: float
    heading_deg: float
    up_limb: int


class Status(_Msg, frozen=True):
    run_id: str
    move_index: int
    moves_total: int
    state: list[int] | None = None
    xy_m: list[float] | None = None
    energy_j: float = 0.0
    time_s: float = 0.0
    phase: str = "running"
    map_revision: int = 0  # the map revision the run's current plan was made on
    pose: PoseMsg | None = None
    time_base: TimeBase = "wall"
    energy_source: EnergySource = "model"


class Result(_Msg, frozen=True):
    run_id: str
    outcome: Literal["reached", "failed", "cancelled"]
    reason: str = ""
    final_state: list[int] | None = None
    energy_j: float = 0.0
    time_s: float = 0.0
    moves_done: int = 0
    moves_planned: int = 0
    replans: int = 0  # plans that changed the path (not the one plan per move of the loop)
    final_pose: PoseMsg | None = None
    time_base: TimeBase = "wall"
    energy_source: EnergySource = "model"
    map_revision: int = 0  # the map revision of the run's last plan


# --------------------------------------------------------------------------- map updates

Occupancy = Literal["occupied", "free", "unknown"]
TerrainClass = Literal["flat", "natural"]
MAX_MAP_PATCHES = 1000
MAX_POLYGON_VERTICES = 10_000
MAX_REPLY_CELLS = 20_000  # cells listed in a MapUpdateReply (the totals count them all)
MAX_REVISION = 2**53
MAX_MAP_PIXELS = 50_000_000
MAX_COORD_M = 1.0e7


def _check_point(name: str, values: list[float], n: int) -> None:
    if len(values) != n:
        raise ValueError(f"{name} must have {n} numbers, got {len(values)}")
    _finite(name, *values)
    if any(abs(v) > MAX_COORD_M for v in values):
        raise ValueError(f"{name} lies beyond {MAX_COORD_M:g} m (a unit mistake?)")


class MapPatch(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """One shape of a map update: a ``box`` [x_min, y_min, x_max, y_max] or a ``polygon``
    [[x, y], ...] in world metres, whose pixels are ``set`` to an occupancy and / or given a
    ``terrain`` class. Unknown keys are refused here (a typo must not edit the wrong map)."""

    box: list[float] | None = None
    polygon: list[list[float]] | None = None
    set: Occupancy | None = None
    terrain: TerrainClass | None = None

    def __post_init__(self) -> None:
        if (self.box is None) == (self.polygon is None):
            raise ValueError("a map patch needs exactly one of `box` or `polygon`")
        if self.set is None and self.terrain is None:
            raise ValueError("a map patch needs `set` (occupied/free/unknown), `terrain`, or both")
        if self.box is not None:
            _check_point("box", self.box, 4)
            if self.box[0] > self.box[2] or self.box[1] > self.box[3]:
                raise ValueError(f"box {self.box} must be [x_min, y_min, x_max, y_max], min <= max")
        else:
            assert self.polygon is not None
            if not 3 <= len(self.polygon) <= MAX_POLYGON_VERTICES:
                raise ValueError(
                    f"a polygon has 3 to {MAX_POLYGON_VERTICES} vertices, got {len(self.polygon)}"
                )
            for point in self.polygon:
                _check_point("polygon vertex", point, 2)


class MapUpdate(_Msg, frozen=True):
    """Edit the map: ``patches`` applied in order; the result is map revision ``revision``.

    A receiver at revision ``revision - 1`` applies it; at ``revision`` or later it has it
    already; further behind, it first fetches the full map (``map`` queryable) from a serve
    that has revision ``revision - 1`` or later (docs/protocol.md, "Map updates").
    """

    revision: int
    patches: list[MapPatch]
    source: str = ""

    def _check(self) -> None:
        if not 1 <= self.revision <= MAX_REVISION:
            raise ValueError(f"revision must be in [1, 2^53], got {self.revision}")
        if not 1 <= len(self.patches) <= MAX_MAP_PATCHES:
            raise ValueError(
                f"an update has 1 to {MAX_MAP_PATCHES} patches, got {len(self.patches)}"
            )
        if len(self.source) > 256:
            raise ValueError("source name longer than 256 characters")


class MapUpdateReply(_Msg, frozen=True):
    """What one receiver (``role`` planner: a serve; sim: a simulator) did with an update.

    ``revision``: the revision it holds now. ``blocked_cells`` / ``freed_cells``: lattice cells
    (m, n, p) whose free status changed (at most MAX_REPLY_CELLS listed; the totals count all);
    ``seconds``: the time it took (map, free space, graph, tables). ``resynced_from``: the
    serve whose full map it fetched first (it had missed revisions). A sim reports the
    obstacle bodies it added and removed, how many it holds, its friction regions, and the
    height of its world's surface at the centre of each patch (``probe_heights_m``, a ray
    cast after the change: a box put down shows its height).
    """

    ok: bool
    robot: str
    role: str
    revision: int
    blocked_cells: list[list[int]] = msgspec.field(default_factory=list)
    freed_cells: list[list[int]] = msgspec.field(default_factory=list)
    blocked_total: int = 0
    freed_total: int = 0
    pixels_changed: int = 0
    seconds: float = 0.0
    resynced_from: str | None = None
    bodies_added: int = 0
    bodies_removed: int = 0
    bodies_total: int = 0
    regions_total: int = 0
    probe_heights_m: list[float] = msgspec.field(default_factory=list)
    detail: str = ""
    error: ErrorBody | None = None

    @classmethod
    def refused(
        cls, *, robot: str, role: str, revision: int, code: str, message: str, seconds: float = 0.0
    ) -> MapUpdateReply:
        """The reply of a receiver that did not take an update (``code`` says why)."""
        return cls(
            ok=False,
            robot=robot,
            role=role,
            revision=revision,
            seconds=seconds,
            error=ErrorBody(code=code, message=message),
        )


class MapRequest(_Msg, frozen=True):
    """Ask a serve for its current map (reply: :class:`MapDoc`)."""


class MapDoc(_Msg, frozen=True):
    """A whole map at one revision: pixels row by row from the bottom (``occ``: 0 free,
    1 occupied, 2 unknown; ``terrain``: 0 flat, 1 natural), each zlib-compressed.

    ``base``: the fingerprint of the map the revisions count from (a serve resynchronises
    only from a map of the same base).
    """

    robot: str
    revision: int
    base: str
    width: int
    height: int
    resolution_m: float
    origin_x_m: float
    origin_y_m: float
    occ_zlib: bytes
    terrain_zlib: bytes
    source: str = ""

    def _check(self) -> None:
        if not (0 <= self.revision <= MAX_REVISION):
            raise ValueError(f"revision must be in [0, 2^53], got {self.revision}")
        if self.width < 1 or self.height < 1 or self.width * self.height > MAX_MAP_PIXELS:
            raise ValueError(
                f"a map is 1 to {MAX_MAP_PIXELS} pixels, got {self.width} x {self.height}"
            )
        _finite("resolution_m/origin", self.resolution_m, self.origin_x_m, self.origin_y_m)
        if self.resolution_m <= 0:
            raise ValueError(f"resolution_m must be > 0, got {self.resolution_m}")
        _pixels("occ", self.occ_zlib, self.width * self.height, b"\x00\x01\x02")
        _pixels("terrain", self.terrain_zlib, self.width * self.height, b"\x00\x01")

    def pixels(self) -> tuple[bytes, bytes]:
        """(occ, terrain) as raw bytes, ``width`` a row, the bottom row first."""
        n = self.width * self.height
        return _inflate(self.occ_zlib, n), _inflate(self.terrain_zlib, n)


def _inflate(data: bytes, n: int) -> bytes:
    """Exactly ``n`` bytes out of zlib ``data`` (never more: no decompression bomb)."""
    try:
        d = zlib.decompressobj()
        out = d.decompress(data, n + 1)
    except zlib.error as exc:
        raise ValueError(f"not zlib data ({exc})") from None
    if len(out) != n or d.unconsumed_tail:
        raise ValueError(f"holds {len(out)}{'+' if d.unconsumed_tail else ''} bytes, not {n}")
    return out


def _pixels(name: str, data: bytes, n: int, allowed: bytes) -> None:
    try:
        raw = _inflate(data, n)
    except ValueError as exc:
        raise ValueError(f"{name}_zlib {exc}") from None
    if raw.translate(None, allowed):
        raise ValueError(f"{name} pixels must be one of {list(allowed)}")


def deflate(raw: bytes) -> bytes:
    """zlib-compress map pixels for a :class:`MapDoc`."""
    return zlib.compress(raw, 6)


# --------------------------------------------------------------------------- executor <-> backend


class LatticeMsg(msgspec.Struct, frozen=True):
    side: float
    origin: list[float]
    psi: float = 0.0


class Segment(_Msg, frozen=True):
    """One move as limb trajectories, each limb in its own frame.

    ``theta_rad`` / ``phi_rad``: N x 4 (limb 0..3); ``l_m``: N x 12, index 3 i + (j - 1) for limb i,
    muscle j (paper eq. 1); ``t_s``: N sample times from the segment start, strictly increasing.
    """

    robot: str
    run_id: str
    segment_id: str
    index: int
    kind: MoveKind
    move: dict[str, Any]
    start_state: list[int]
    end_state: list[int]
    lattice: LatticeMsg
    roles: list[str]
    gamma_rad: list[float]
    frequency_hz: float
    settle_s: float
    t_s: list[float]
    theta_rad: list[list[float]]
    phi_rad: list[list[float]]
    l_m: list[list[float]]
    #: the executor gives up on a backend whose states stall this long (docs/protocol.md): a
    #: backend that could not run for this long while playing the segment stops it instead of
    #: finishing it (None: the backend's own default)
    state_deadline_s: float | None = None

    def _check(self) -> None:
        n = len(self.t_s)
        if n < 2:
            raise ValueError("a segment needs at least 2 samples")
        if len(self.theta_rad) != n or len(self.phi_rad) != n or len(self.l_m) != n:
            raise ValueError("t_s, theta_rad, phi_rad and l_m must have the same number of samples")
        if len(self.roles) != 4 or len(self.gamma_rad) != 4:
            raise ValueError("roles and gamma_rad name the 4 limbs")
        if len(self.start_state) != 7 or len(self.end_state) != 7:
            raise ValueError("start_state and end_state are 7 integers")
        _finite("frequency_hz/settle_s", self.frequency_hz, self.settle_s, *self.gamma_rad)
        if not all(math.isfinite(t) for t in self.t_s) or any(
            b <= a for a, b in itertools.pairwise(self.t_s)
        ):
            raise ValueError("t_s must be finite and strictly increasing")
        _rows("theta_rad", self.theta_rad, 4)
        _rows("phi_rad", self.phi_rad, 4, (-1e-9, math.pi + 1e-9, "[0, pi]"))
        _rows("l_m", self.l_m, 12)
        if self.state_deadline_s is not None and not (0.01 <= self.state_deadline_s <= 60.0):
            raise ValueError(f"state_deadline_s must be in [0.01, 60], got {self.state_deadline_s}")

    @property
    def duration_s(self) -> float:
        return self.t_s[-1]


class Stop(_Msg, frozen=True):
    reason: str = ""
    run_id: str | None = None


class EStop(_Msg, frozen=True):
    """``engage`` true latches the e-stop; false (a reset) releases it."""

    source: str = ""
    reason: str = ""
    engage: bool = True


class RobotState(_Msg, frozen=True):
    """What a backend reports, 20-100 Hz. Positions in world metres, z up."""

    backend: str
    t_s: float
    seq: int = 0
    pose_observed: bool = True
    base_pos_m: list[float] | None = None
    base_quat_xyzw: list[float] | None = None
    tips_m: list[list[float]] | None = None
    contacts: list[bool] | None = None
    tracking_err_rad: float = 0.0
    moving: bool = False
    segment_id: str | None = None
    pressures_bar: list[float] | None = None
    supply_bar: float | None = None
    flow_lpm: float | None = None
    power_w: float | None = None
    #: cumulative eq. 9 energy [J] and its definition (executor.robot.pneumatic.energy, e.g.
    #: "supply_gauge_anr": gauge supply pressure x ANR flow, the rig's sensors)
    energy_j: float | None = None
    energy_convention: str | None = None
    faults: list[str] = msgspec.field(default_factory=list)

    def _check(self) -> None:
        _shape("base_pos_m", self.base_pos_m, 3)
        _shape("base_quat_xyzw", self.base_quat_xyzw, 4)
        _shape("contacts", self.contacts, 4)
        if self.tips_m is not None and len(self.tips_m) != 4:
            raise ValueError(f"tips_m must hold the 4 limb tips, got {len(self.tips_m)}")
        for tip in self.tips_m or ():
            _shape("tips_m rows", tip, 3)


class Pose(_Msg, frozen=True):
    """An external pose source (motion capture, camera): ground tips of the robot."""

    t_s: float
    tips_m: list[list[float]]
    contacts: list[bool]
    source: str = ""

    def _check(self) -> None:
        if len(self.contacts) != len(self.tips_m):
            raise ValueError("tips_m and contacts must have the same length")
        for tip in self.tips_m:
            _shape("tips_m rows", tip, 3)


EventKind = Literal[
    "segment_started", "segment_done", "segment_refused", "stopped", "estop", "fault", "ready"
]


class Event(_Msg, frozen=True):
    kind: EventKind
    backend: str
    t_s: float
    segment_id: str | None = None
    run_id: str | None = None
    state: RobotState | None = None
    verified: bool = True  # False: the backend cannot observe the end state
    reason: str = ""


class _WorldRect(
    msgspec.Struct, frozen=True
):  # the floor rectangle (world metres) of boxes, regions, slopes
    x_min_m: float
    y_min_m: float
    x_max_m: float
    y_max_m: float


class WorldBox(_WorldRect, frozen=True):
    """A static obstacle: axis-aligned box on the floor (world metres)."""

    height_m: float = 0.5


class WorldRegion(_WorldRect, frozen=True):
    """A floor region with its own friction (terrain class ``natural`` etc.)."""

    friction: float
    terrain: str = "flat"


class WorldSlope(_WorldRect, frozen=True):
    angle_rad: float
    heading_rad: float = 0.0


#: the most height samples a WorldGround may carry (1000 x 1000)
MAX_GROUND_SAMPLES = 1_000_000


class WorldGround(msgspec.Struct, frozen=True, kw_only=True):
    """The floor's height, sampled on a regular grid: what a simulator builds as a heightfield.

    ``heights_m[j * n_x + i]`` is the height at (origin_x_m + i cell_m, origin_y_m + j cell_m);
    it holds the map's slopes and relief (lattice_planner.maps.ground).
    """

    origin_x_m: float
    origin_y_m: float
    cell_m: float
    n_x: int
    n_y: int
    heights_m: list[float]

    def __post_init__(self) -> None:
        if not (self.cell_m > 0 and math.isfinite(self.cell_m)):
            raise ValueError(f"ground cell_m must be a finite number > 0, got {self.cell_m}")
        if not (2 <= self.n_x and 2 <= self.n_y and self.n_x * self.n_y <= MAX_GROUND_SAMPLES):
            raise ValueError(
                f"ground must be at least 2 x 2 samples and at most {MAX_GROUND_SAMPLES}, "
                f"got {self.n_x} x {self.n_y}"
            )
        if len(self.heights_m) != self.n_x * self.n_y:
            raise ValueError(
                f"ground heights_m holds {len(self.heights_m)} values, n_x * n_y = "
                f"{self.n_x * self.n_y}"
            )
        if not all(math.isfinite(h) and abs(h) <= 100.0 for h in self.heights_m):
            raise ValueError("ground heights_m must be finite and within +-100 m")


class WorldSpec(_Msg, frozen=True):
    """Everything a simulator needs to build the world of a map and spawn the robot.

    The robot spawns in ``spawn_state``.

    ``spawn_tips_xy_m``: the world xy of the three ground tips at slots 0, 1, 2 of the start cell.
    ``ground``: the floor's heights when it is not flat (then the simulator builds it as one
    heightfield, slopes included, instead of ramps); None: a flat floor (and ``slopes`` ramps).
    """

    bounds_m: list[float]
    boxes: list[WorldBox]
    regions: list[WorldRegion]
    slopes: list[WorldSlope]
    lattice: LatticeMsg
    spawn_state: list[int]
    spawn_tips_xy_m: list[list[float]]
    floor_friction: float = 0.6
    source: str = ""
    ground: WorldGround | None = None


# --------------------------------------------------------------------------- codec

T = TypeVar("T")
_ENCODER = msgspec.json.Encoder()


def encode(msg: msgspec.Struct | dict) -> bytes:
    return _ENCODER.encode(msg)


def decode(data: bytes | bytearray | memoryview | str, kind: type[T]) -> T:
    """Decode and validate one message; raise :class:`ProtocolError` naming the problem."""
    data = data.encode("utf-8", "surrogatepass") if isinstance(data, str) else data
    if len(data) > MAX_MESSAGE_BYTES:
        raise ProtocolError(
            f"{kind.__name__}: message of {len(data)} bytes exceeds {MAX_MESSAGE_BYTES}"
        )
    try:
        return msgspec.json.decode(data, type=kind)
    except msgspec.ValidationError as exc:
        raise ProtocolError(f"{kind.__name__}: {exc}") from None
    except msgspec.DecodeError as exc:
        raise ProtocolError(f"{kind.__name__}: malformed JSON ({exc})") from None
    except (ValueError, TypeError, RecursionError) as exc:
        raise ProtocolError(f"{kind.__name__}: {exc}") from None


def to_builtins(msg: Any) -> Any:
    """A message (or a list of them) as plain JSON values (dicts, lists, numbers, strings)."""
    return msgspec.to_builtins(msg)


def error_doc(code: str, message: str) -> dict[str, Any]:
    """The spec's error document."""
    return {"error": {"code": code, "message": message}}
