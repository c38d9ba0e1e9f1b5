"""Plans, goals and search statistics, with the spec's plan JSON document."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from lattice_planner.errors import BadInput
from lattice_planner.lattice import MOVE_KINDS, Lattice, Move, State, apply, move_from_json, yaw_rad

OBJECTIVES = ("energy", "time", "moves")


@dataclass(frozen=True)
class Goal:
    """Reach the cell holding (x, y), optionally with a required up limb."""

    x_m: float
    y_m: float
    up_limb: int | None = None

    def __post_init__(self) -> None:
        if not (
            isinstance(self.x_m, (int, float))
            and isinstance(self.y_m, (int, float))
            and math.isfinite(self.x_m)
            and math.isfinite(self.y_m)
        ):
            raise BadInput(f"goal ({self.x_m!r}, {self.y_m!r}) must be two finite numbers")
        if self.up_limb is not None and self.up_limb not in (0, 1, 2, 3):
            raise BadInput(f"goal up limb must be 0..3, got {self.up_limb!r}")


@dataclass(frozen=True)
class SearchStats:
    expansions: int = 0
    generated: int = 0
    seconds: float = 0.0
    free_space_seconds: float = 0.0
    states: int = 0
    #: moves at the plan's start that leave a cell blocked only by the inflation margin
    escape_moves: int = 0

    def to_json(self) -> dict[str, Any]:
        doc: dict[str, Any] = {
            "expansions": self.expansions,
            "generated": self.generated,
            "search_s": self.seconds,
            "free_space_s": self.free_space_seconds,
            "states": self.states,
        }
        if self.escape_moves:
            doc["escape_moves"] = self.escape_moves
        return doc


@dataclass(frozen=True)
class MoveTerrain:
    """The ground of one move of a plan: its terrain class (of the cell it ends in), grade
    (+ uphill) and tilt (lattice_planner.costs.SlopeModel), the roughness of the cell it
    ends in, and the move's energy and time by the cost model."""

    terrain: str
    grade_deg: float
    tilt_deg: float
    roughness_m: float
    energy_j: float
    time_s: float

    def to_json(self) -> dict[str, Any]:
        return {
            "terrain": self.terrain,
            "grade_deg": round(self.grade_deg, 3),
            "tilt_deg": round(self.tilt_deg, 3),
            "roughness_m": round(self.roughness_m, 5),
            "energy_j": self.energy_j,
            "time_s": self.time_s,
        }


@dataclass(frozen=True)
class Plan:
    """``states[0]`` is the start; ``moves[i]`` takes ``states[i]`` to ``states[i+1]``."""

    lattice: Lattice
    objective: str
    states: tuple[State, ...]
    moves: tuple[Move, ...]
    energy_j: float
    time_s: float
    stats: SearchStats = field(default_factory=SearchStats)
    map_revision: int = 0  # the revision of the map the plan was made on (Planner.edit)
    #: the ground of each move (empty: not known, e.g. a plan read from a document)
    ground: tuple[MoveTerrain, ...] = ()

    def __post_init__(self) -> None:
        if len(self.states) != len(self.moves) + 1:
            raise BadInput("a plan has one more state than moves")
        if self.ground and len(self.ground) != len(self.moves):
            raise BadInput("a plan's ground names each move once")
        if self.objective not in OBJECTIVES:
            raise BadInput(f"objective must be one of {OBJECTIVES}, got {self.objective!r}")

    @property
    def cost(self) -> float:
        """The value of the plan's own objective."""
        return {"energy": self.energy_j, "time": self.time_s, "moves": float(len(self.moves))}[
            self.objective
        ]

    def to_json(self) -> dict[str, Any]:
        lat = self.lattice
        return {
            "lattice": lat.to_json(),
            "objective": self.objective,
            "states": [
                {
                    "cell": list(s.cell),
                    "limbs": list(s.limbs),
                    "xy": list(lat.centroid(s.cell)),
                    "yaw": yaw_rad(s, lat),
                }
                for s in self.states
            ],
            "moves": [
                {**m.to_json(), **(self.ground[i].to_json() if self.ground else {})}
                for i, m in enumerate(self.moves)
            ],
            "cost": {"energy_j": self.energy_j, "time_s": self.time_s, "moves": len(self.moves)},
            "stats": self.stats.to_json(),
            "map_revision": self.map_revision,
        }

    @classmethod
    def from_json(cls, doc: dict[str, Any]) -> Plan:
        """Read a plan document; every move is checked against the lattice rules."""
        try:
            lattice = Lattice.from_json(doc["lattice"])
            states = tuple(
                State.from_tuple(list(s["cell"]) + list(s["limbs"])) for s in doc["states"]
            )
            moves = tuple(move_from_json(m) for m in doc["moves"])
            cost = doc.get("cost", {})
            plan = cls(
                lattice=lattice,
                objective=doc.get("objective", "energy"),
                states=states,
                moves=moves,
                energy_j=float(cost.get("energy_j", 0.0)),
                time_s=float(cost.get("time_s", 0.0)),
                map_revision=int(doc.get("map_revision", 0)),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise BadInput(f"bad plan document: {exc!r}") from None
        for i, (s, m) in enumerate(zip(plan.states, plan.moves, strict=False)):
            if apply(s, m) != plan.states[i + 1]:
                raise BadInput(
                    f"plan move {i} ({m.to_json()}) does not lead from state {i} to state {i + 1}"
                )
        return plan


def parse_move_kinds(text: str | list[str] | tuple[str, ...]) -> tuple[str, ...]:
    items = [
        t.strip() for t in (text.split(",") if isinstance(text, str) else text) if str(t).strip()
    ]
    bad = [t for t in items if t not in MOVE_KINDS]
    if bad or not items:
        raise BadInput(f"moves must be a non-empty subset of {','.join(MOVE_KINDS)}, got {text!r}")
    return tuple(k for k in MOVE_KINDS if k in items)
