"""Move costs (spec "Default costs") and the robot/cost TOML file.

Energy and time of a move depend on its kind, the lattice side and the terrain
class of the cell the move ends in. Every number of the spec's table is a field
of :class:`CostRates`, so a ``[costs]`` section can override it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from lattice_planner.config import (
    ROBOT_FILE_SECTIONS,
    check_sections,
    read_toml,
    section_dataclass,
)
from lattice_planner.errors import ConfigError
from lattice_planner.grid import TERRAIN_CLASSES
from lattice_planner.lattice import SQRT3, Lattice
from lattice_planner.plan import OBJECTIVES

#: Index of each move kind in a :class:`MoveCosts` row.
TUMBLE = 0
PIVOT = 1
CRAWL = 2
#: Inflation radius (m) when neither the robot file nor a flag gives one.
DEFAULT_INFLATION_M = 0.02


@dataclass(frozen=True)
class CostRates:
    """Per-metre energies (by terrain class), mean speeds and the slope model.

    Flat and natural: the seed paper's Table III and speeds (the spec's defaults). Cluttered,
    slopes and the slope limits: measured in the sim (docs/terrain.md, benchmarks/sim_terrain.py).
    A move on a grade alpha (+ uphill) costs its terrain's cost x (1 + k sin|alpha|), k the
    ``*_k`` of its kind and direction (the extra share per unit of sin alpha, fitted to the
    sim's runs; >= 0, so no slope makes a move cheaper than on the level and the planner's
    heuristic stays a lower bound).
    """

    tumble_energy_flat_j_per_m: float = 680.0
    tumble_energy_natural_j_per_m: float = 728.0
    crawl_energy_flat_j_per_m: float = 1840.0
    crawl_energy_natural_j_per_m: float = 2284.0
    tumble_speed_m_per_s: float = 0.125
    crawl_speed_m_per_s: float = 0.138
    #: cluttered ground (a sheet over bumps): the flat figures x the sim's cluttered / flat
    #: ratios, energy 1.49 and time 1.69 per metre (benchmarks/sim_terrain.py, docs/terrain.md)
    tumble_energy_cluttered_j_per_m: float = 1013.0
    crawl_energy_cluttered_j_per_m: float = 2742.0
    cluttered_time_factor: float = 1.69
    #: slope factors: extra share of a move's cost per unit of sin(grade). Uphill: the sim's
    #: 2 m runs at 2.5 deg cost x1.175 energy, x1.189 time per metre of the flat runs; downhill
    #: the sim was cheaper (x0.91 at 2.5 deg, x0.75 at 5: the robot slides), held at 0
    tumble_up_energy_k: float = 4.01
    tumble_up_time_k: float = 4.33
    tumble_down_energy_k: float = 0.0
    tumble_down_time_k: float = 0.0
    crawl_slope_energy_k: float = 0.0
    crawl_slope_time_k: float = 0.0
    pivot_slope_energy_k: float = 0.0
    pivot_slope_time_k: float = 0.0
    #: the steepest ground each move kind is planned on (degrees; the sim's trials,
    #: docs/terrain.md): the grade of a tumble up / down, and the tilt of the cells a move
    #: touches
    tumble_up_max_deg: float = 2.5
    tumble_down_max_deg: float = 20.0
    tumble_tilt_max_deg: float = 20.0
    crawl_max_deg: float = 1.0
    pivot_max_deg: float = 5.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"costs.{f.name} must be a number, got {value!r}")
            if f.name.endswith("_k"):
                if not (math.isfinite(value) and 0 <= value <= 100):
                    raise ConfigError(f"costs.{f.name} must be in [0, 100], got {value!r}")
            elif f.name.endswith("_max_deg"):
                if not (math.isfinite(value) and 0 <= value <= 90):
                    raise ConfigError(f"costs.{f.name} must be in [0, 90] degrees, got {value!r}")
            elif not math.isfinite(value) or value <= 0:
                raise ConfigError(f"costs.{f.name} must be a finite number > 0, got {value!r}")

    def tumble_energy_j_per_m(self, terrain: int) -> float:
        return (
            self.tumble_energy_flat_j_per_m,
            self.tumble_energy_natural_j_per_m,
            self.tumble_energy_cluttered_j_per_m,
        )[terrain]

    def crawl_energy_j_per_m(self, terrain: int) -> float:
        return (
            self.crawl_energy_flat_j_per_m,
            self.crawl_energy_natural_j_per_m,
            self.crawl_energy_cluttered_j_per_m,
        )[terrain]

    def without_slope_limits(self) -> CostRates:
        """The same model with every slope limit at 90 degrees (what the sim can do decides:
        the measurements of the limits and the terrain experiment's slopes)."""
        return replace(self, **{f.name: 90.0 for f in fields(self) if f.name.endswith("_max_deg")})

    def time_factor(self, terrain: int) -> float:
        return (1.0, 1.0, self.cluttered_time_factor)[terrain]

    def slope_model(self, objective: str) -> SlopeModel:
        """The slope factors of one objective and the limits (radians), by move kind."""
        e = objective == "energy"
        t = objective == "time"

        def k(energy: float, time_: float) -> float:
            return energy if e else time_ if t else 0.0

        return SlopeModel(
            k_up=(
                k(self.tumble_up_energy_k, self.tumble_up_time_k),
                k(self.pivot_slope_energy_k, self.pivot_slope_time_k),
                k(self.crawl_slope_energy_k, self.crawl_slope_time_k),
            ),
            k_down=(
                k(self.tumble_down_energy_k, self.tumble_down_time_k),
                k(self.pivot_slope_energy_k, self.pivot_slope_time_k),
                k(self.crawl_slope_energy_k, self.crawl_slope_time_k),
            ),
            max_up_rad=(
                math.radians(self.tumble_up_max_deg),
                math.radians(self.pivot_max_deg),
                math.radians(self.crawl_max_deg),
            ),
            max_down_rad=(
                math.radians(self.tumble_down_max_deg),
                math.radians(self.pivot_max_deg),
                math.radians(self.crawl_max_deg),
            ),
            max_tilt_rad=(
                math.radians(self.tumble_tilt_max_deg),
                math.radians(self.pivot_max_deg),
                math.radians(self.crawl_max_deg),
            ),
        )


@dataclass(frozen=True)
class SlopeModel:
    """Per move kind (TUMBLE, PIVOT, CRAWL): slope factors up / down and the steepest ground.

    A move's *grade* is the rise of the ground's height (mean of a cell's three vertex heights)
    from its start cell to its end cell over the distance its centroid moves (a pivot: none,
    its grade is the tilt of its cell, priced as uphill); its *tilt* is the larger tilt of the
    two cells (the slope of the plane through a cell's vertices). A move is refused where its
    |grade| exceeds the limit of its direction (up for grade >= 0) or its tilt the tilt limit
    of its kind.
    """

    k_up: tuple[float, float, float]
    k_down: tuple[float, float, float]
    max_up_rad: tuple[float, float, float]
    max_down_rad: tuple[float, float, float]
    max_tilt_rad: tuple[float, float, float]

    def factor(self, kind: int | np.ndarray, grade_rad: np.ndarray | float) -> np.ndarray:
        """1 + k sin|grade|, k of the grade's direction."""
        kind = np.asarray(kind)
        grade = np.asarray(grade_rad, dtype=float)
        k = np.where(grade >= 0, np.asarray(self.k_up)[kind], np.asarray(self.k_down)[kind])
        return 1.0 + k * np.sin(np.abs(grade))

    def allowed(
        self, kind: int | np.ndarray, grade_rad: np.ndarray | float, tilt_rad: np.ndarray | float
    ) -> np.ndarray:
        kind = np.asarray(kind)
        grade = np.asarray(grade_rad, dtype=float)
        limit = np.where(
            grade >= 0, np.asarray(self.max_up_rad)[kind], np.asarray(self.max_down_rad)[kind]
        )
        tilt_ok = np.asarray(tilt_rad) <= np.asarray(self.max_tilt_rad)[kind] + 1e-9
        return (np.abs(grade) <= limit + 1e-9) & tilt_ok


@dataclass(frozen=True, eq=False)
class MoveCosts:
    """Cost of each move kind (columns TUMBLE, PIVOT, CRAWL) per terrain class (rows)."""

    objective: str
    table: np.ndarray  # float [n_terrain, 3]: on level ground
    slope: SlopeModel | None = None  # None: the ground is costed as level

    def cost(self, kind: int, terrain: int) -> float:
        return float(self.table[terrain, kind])

    def cheapest(self, kind: int) -> float:
        return float(self.table[:, kind].min())


def move_costs(rates: CostRates, *, side_m: float, objective: str) -> MoveCosts:
    """The spec's cost table for one objective: energy (J), time (s) or moves (1 each)."""
    if objective not in OBJECTIVES:
        raise ConfigError(f"objective must be one of {', '.join(OBJECTIVES)}, got {objective!r}")
    step_m = side_m / SQRT3  # a tumble moves the centroid a / sqrt 3
    arc_m = (2.0 * math.pi / 3.0) * step_m  # a pivot turns the tips 120 degrees
    rows = []
    for terrain in range(len(TERRAIN_CLASSES)):
        if objective == "energy":
            e_c = rates.crawl_energy_j_per_m(terrain)
            rows.append((rates.tumble_energy_j_per_m(terrain) * step_m, e_c * arc_m, e_c * side_m))
        elif objective == "time":
            f = rates.time_factor(terrain)
            rows.append(
                (
                    f * step_m / rates.tumble_speed_m_per_s,
                    f * arc_m / rates.crawl_speed_m_per_s,
                    f * side_m / rates.crawl_speed_m_per_s,
                )
            )
        else:
            rows.append((1.0, 1.0, 1.0))
    return MoveCosts(
        objective=objective,
        table=np.asarray(rows, dtype=float),
        slope=rates.slope_model(objective),
    )


@dataclass(frozen=True)
class PlannerConfig:
    """Everything a ``tumble plan`` needs besides the map: lattice, inflation, cost rates."""

    lattice: Lattice = field(default_factory=Lattice)
    inflation_m: float = DEFAULT_INFLATION_M
    rates: CostRates = field(default_factory=CostRates)
    source: str = "<defaults>"
    #: a start cell blocked under ``inflation_m`` but free under this (the robot's footprint
    #: itself clear) is planned out of; None: the spec's start_blocked
    escape_inflation_m: float | None = None

    def __post_init__(self) -> None:
        check_inflation(self.inflation_m, where="inflation_m")
        check_escape_inflation(
            self.escape_inflation_m, self.inflation_m, where="escape_inflation_m"
        )


def check_inflation(value: Any, *, where: str) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not math.isfinite(value)
        or value < 0
    ):
        raise ConfigError(f"{where} must be a finite number >= 0 (metres), got {value!r}")
    return float(value)


def check_escape_inflation(value: Any, inflation_m: float, *, where: str) -> float | None:
    """None, or an inflation (m) no larger than the planner's."""
    if value is None:
        return None
    value = check_inflation(value, where=where)
    if value > inflation_m:
        raise ConfigError(
            f"{where} ({value:g} m) must not exceed the inflation ({inflation_m:g} m)"
        )
    return value


MAX_SIDE_M = 10.0  # larger is a unit mistake (centimetres written as metres), not a robot


@dataclass(frozen=True, kw_only=True)
class LatticeSection:
    """The ``[lattice]`` section of the robot file (the defaults are those of :class:`Lattice`)."""

    side_m: float = Lattice.side_m
    origin_m: tuple[float, float] = (Lattice.origin_x_m, Lattice.origin_y_m)
    psi_rad: float = Lattice.psi_rad
    inflation_m: float = DEFAULT_INFLATION_M
    #: see PlannerConfig.escape_inflation_m (absent: the spec's start_blocked)
    escape_inflation_m: float | None = None

    def __post_init__(self) -> None:
        if not 0.01 <= self.side_m <= MAX_SIDE_M:
            raise ConfigError(
                f"lattice.side_m must be in [0.01, {MAX_SIDE_M:g}] m (a robot's tip-to-tip "
                f"distance), got {self.side_m}"
            )
        check_inflation(self.inflation_m, where="lattice.inflation_m")
        check_escape_inflation(
            self.escape_inflation_m, self.inflation_m, where="lattice.escape_inflation_m"
        )

    def lattice(self) -> Lattice:
        x_m, y_m = self.origin_m
        return Lattice(side_m=self.side_m, origin_x_m=x_m, origin_y_m=y_m, psi_rad=self.psi_rad)


def parse_config(doc: dict[str, Any], *, source: str = "<memory>") -> PlannerConfig:
    """Read the ``[lattice]`` and ``[costs]`` sections of a robot TOML document."""
    check_sections(doc, ROBOT_FILE_SECTIONS, source=source)
    lattice = section_dataclass(
        LatticeSection, doc.get("lattice", {}), where="lattice", source=source
    )
    rates = section_dataclass(CostRates, doc.get("costs", {}), where="costs", source=source)
    return PlannerConfig(
        lattice=lattice.lattice(),
        inflation_m=lattice.inflation_m,
        rates=rates,
        source=source,
        escape_inflation_m=lattice.escape_inflation_m,
    )


def load_config(path: str | Path) -> PlannerConfig:
    """Parse a robot/cost TOML file; any problem is a :class:`ConfigError` naming file and key."""
    path = Path(path)
    return parse_config(read_toml(path, what="robot/cost file"), source=str(path))


def with_costs_file(config: PlannerConfig, path: str | Path) -> PlannerConfig:
    """``config`` with the ``[costs]`` table of a TOML file on top (``tumble plan --costs``):
    any number of the cost model (docs/terrain.md); the file holds that one table."""
    path = Path(path)
    doc = read_toml(path, what="cost model file")
    extra = sorted(k for k in doc if k != "costs")
    if extra or "costs" not in doc:
        raise ConfigError(
            f"{path}: a cost model file holds one [costs] table"
            + (f", found {extra}" if extra else ", found none")
        )
    base = {f.name: getattr(config.rates, f.name) for f in fields(config.rates)}
    if not isinstance(doc["costs"], dict):
        raise ConfigError(f"{path}: costs must be a table")
    rates = section_dataclass(CostRates, {**base, **doc["costs"]}, where="costs", source=str(path))
    return replace(config, rates=rates)


def with_overrides(
    config: PlannerConfig,
    *,
    side_m: float | None = None,
    origin_m: tuple[float, float] | None = None,
    psi_rad: float | None = None,
    inflation_m: float | None = None,
) -> PlannerConfig:
    """A copy with the given lattice values replaced (command-line flags beat the file)."""
    lat = config.lattice
    lat = Lattice(
        side_m=lat.side_m if side_m is None else side_m,
        origin_x_m=lat.origin_x_m if origin_m is None else origin_m[0],
        origin_y_m=lat.origin_y_m if origin_m is None else origin_m[1],
        psi_rad=lat.psi_rad if psi_rad is None else psi_rad,
    )
    inflation = config.inflation_m if inflation_m is None else inflation_m
    escape = config.escape_inflation_m
    return replace(
        config,
        lattice=lat,
        inflation_m=inflation,
        escape_inflation_m=None
        if escape is None
        else min(escape, check_inflation(inflation, where="inflation_m")),
    )
