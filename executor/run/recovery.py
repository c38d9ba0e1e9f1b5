"""Closed-loop corrections between moves: landing control and escape from a blocked cell.

Landing control. Tumbles land short or long of the lattice step by the slip of the roll-edge
tips (docs/simulation.md), and without correction the offset adds up until the robot is
classified in the wrong cell or sits in a blocked one. Before each tumble the executor
compares where the robot really is (the observed footprint centroid) with the centroid of the
cell it is about to tumble into, and scales the right/left stroke so that the step fits:

    stroke = s0 * (1 + gain * (needed / step - 1)),  clipped to s0 * (1 -+ band)

``needed`` is the distance still to go along the travel direction, ``step`` = a / sqrt(3).
``gain`` is 1 / the step's sensitivity to the stroke, so one tumble would remove the whole
offset: 3.8 for the sim's measured 0.26 at 0.75 Hz (the physical limb model, Table II stroke;
the old inflated-inertia model had 2.2 and gain 0.45). The band keeps the stroke inside what
tumbled reliably (below 4/3), so with that sensitivity one tumble corrects at most about
4 % of the step.

The second lever is the side limbs' bend (Table II's 7 pi / 18 ceiling of right and left):
less side bend lets the roll-edge tips slip back less, and the step moves about half as fast
as the bend, the other way (sensitivity -0.52 at 0.75 Hz: 0.85 of the bend lands 0.236 m
against 0.219 m; docs/simulation.md). What the stroke leaves of the relative error r is
taken by the side bend, side = 1 - side_gain x r_left, clipped to [1 - side_band, 1]: it only
ever lowers Table II's bend (a tumble that would land long is left to the stroke: in one of four
demo runs a tumble with the stroke at 0.85 and the side bend at 1.15, from a footprint 8 deg off
its yaw, fell). Less bend sits next to a cliff where tumbles stop (0.7 of the bend at 0.75 Hz,
0.9 at 1.0 Hz), so the side lever is used only up to ``side_max_hz``; the rest is absorbed by
replanning.

The reference step. The sensitivities are measured about the gait's own tumble, which lands
its measured step (``reference_step_m``: 0.219 m for Table II at 0.75 Hz), not the lattice's:
the relative error is needed / reference - 1, so a robot exactly on its cell on a lattice whose
step the gait does not make by itself already gets the levers that make it (without the
reference a proportional law leaves the difference as a standing lag). It holds at the gait's
own frequency only; at another the lattice step is the reference.

Steering. A footprint turned by yaw from its cell tumbles along the travel direction turned by
the same yaw (the reflection over a turned edge), so a yaw error becomes a sideways error of
step x yaw a tumble, and the zig-zag of a path makes that a lag the next tumbles carry. The
third lever is a side bias: the right side's bend ceiling x (1 + b), the left's x (1 - b),
which turns the landed footprint by -b x ``yaw_per_bias_rad`` about the start (measured 0.8-1.05
rad per unit at 0.75 Hz, the landing moving sideways by the step x that angle). Before each
tumble the bias is the turn t that minimises what is left after it of the sideways error of
the landing and of the yaw (weighted by the step, the tips' distance from the centroid):
t = -(lateral / step + w yaw) / (1 + w), w = ``yaw_weight`` (1), clipped to the band.
The runner passes the side and steering levers only for moves on flat, level ground, where
they were measured (on bumps, at their ends, they stopped tumbles).

Escape. A robot that lands in a cell that the free-space rule blocks (its triangle comes within
the inflation radius of an obstacle) has no plan under the spec, yet it is physically there.
Rather than give up, the executor first asks whether the footprint fits another cell as well:
a tumble lands 0.86 of the lattice step, so a robot between two cells of its parity is
snapped to the nearer one, and that one may touch a wall its real footprint clears (the
paths experiment's robot, 0.21 m from a cell on the map edge and 0.23 m from a free one). It
is then taken to be in the free cell (the same limbs in the same slots: a lattice translation)
when that cell's centroid is within the off-lattice tolerance of the measured one. Otherwise
it tumbles into the free neighbour with the cheapest plan to the goal, then plans normally.
Only the first move leaves a blocked cell; every later move obeys the spec.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from executor.motion.config import GaitConfig
from executor.run.observe import Observation
from executor.run.ports import PlannerPort
from lattice_planner.costs import TUMBLE, CostRates, move_costs
from lattice_planner.errors import NoPlan
from lattice_planner.lattice import Lattice, State, Tumble, tumble
from lattice_planner.plan import Goal, Plan

MAX_STROKE_SCALE = 4.0 / 3.0


@dataclass(frozen=True)
class LandingCorrection:
    stroke_scale: float
    needed_m: float
    step_m: float
    #: factor on the side limbs' bend ceiling (1 = Table II)
    side_scale: float = 1.0
    #: steering: the right side's ceiling x (1 + bias), the left's x (1 - bias)
    side_bias: float = 0.0


@dataclass(frozen=True, kw_only=True)
class SideLever:
    """The side-bend lever of landing control: gain (1 / |sensitivity|), band, and the highest
    gait frequency it is used at."""

    gain: float = 0.0
    band: float = 0.0
    max_hz: float = 0.0


@dataclass(frozen=True, kw_only=True)
class SteerLever:
    """The steering lever of landing control: the side bias's band, the yaw one unit of bias
    turns a tumble by (measured: a bias b turns the landed footprint by -b x this about the
    start, so the landing moves sideways by the step x that angle), and the highest gait
    frequency it is used at. ``band`` 0 = off."""

    band: float = 0.0
    yaw_per_bias_rad: float = 0.0
    max_hz: float = 0.0
    yaw_weight: float = 1.0


def landing_stroke(
    *,
    gait: GaitConfig,
    obs: Observation | None,
    start: State,
    edge: int,
    lattice: Lattice,
    gain: float,
    band: float,
    side: SideLever | None = None,
    steer: SteerLever | None = None,
    frequency_hz: float | None = None,
    reference_step_m: float = 0.0,
) -> LandingCorrection | None:
    """The stroke, side bend and side bias for tumbling from ``start`` over ``edge``, or None
    to keep the gait's own. ``frequency_hz`` is the tumble's when it is not the gait's own."""
    if gain <= 0.0 or obs is None or not obs.ok or obs.centroid_xy_m is None:
        return None
    c0 = lattice.centroid(start.cell)
    c1 = lattice.centroid(tumble(start, edge).cell)
    dx, dy = c1[0] - c0[0], c1[1] - c0[1]
    step = math.hypot(dx, dy)
    ux, uy = dx / step, dy / step
    here = obs.centroid_xy_m
    needed = (c1[0] - here[0]) * ux + (c1[1] - here[1]) * uy
    f_hz = gait.tumble.frequency_hz if frequency_hz is None else frequency_hz
    own_frequency = f_hz == gait.tumble.frequency_hz
    reference = reference_step_m if reference_step_m > 0.0 and own_frequency else step
    s0 = gait.tumble.stroke_scale
    scale = s0 * (1.0 + gain * (needed / reference - 1.0))
    scale = max(min(max(scale, s0 * (1.0 - band)), s0 * (1.0 + band), MAX_STROKE_SCALE), 0.0)
    # what the stroke corrects: its relative change x its sensitivity (1 / gain)
    stroke_part = (scale / s0 - 1.0) / gain if s0 > 0.0 else 0.0
    side_scale = _side_scale(side, frequency_hz=f_hz, left=needed / reference - 1.0 - stroke_part)
    bias = _steer_bias(
        steer,
        frequency_hz=f_hz,
        here=here,
        target=c1,
        direction=(ux, uy),
        yaw_rad=obs.yaw_error_rad,
        step_m=step,
    )
    return LandingCorrection(
        stroke_scale=scale, needed_m=needed, step_m=step, side_scale=side_scale, side_bias=bias
    )


def _steer_bias(
    steer: SteerLever | None,
    *,
    frequency_hz: float,
    here: tuple[float, float],
    target: tuple[float, float],
    direction: tuple[float, float],
    yaw_rad: float,
    step_m: float,
) -> float:
    """The side bias that steers the tumble: the footprint stands ``yaw_rad`` off its cell, so
    the tumble would carry it along ``direction`` turned by that yaw and land ``lateral`` to
    the left of ``target``; the turn t that minimises what is left of both after the tumble,
    lateral'^2 + (step yaw')^2 with lateral' = lateral + step t and yaw' = yaw + t (a yaw
    error moves the tips by about step x yaw), is t = -(lateral / step + yaw) / 2."""
    if (
        steer is None
        or steer.band <= 0.0
        or steer.yaw_per_bias_rad <= 0.0
        or frequency_hz > steer.max_hz
        or not math.isfinite(yaw_rad)
    ):
        return 0.0
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    ux, uy = c * direction[0] - s * direction[1], s * direction[0] + c * direction[1]
    land_x, land_y = here[0] + step_m * ux, here[1] + step_m * uy
    lateral = (land_x - target[0]) * -uy + (land_y - target[1]) * ux
    w = steer.yaw_weight
    turn = -(lateral / step_m + w * yaw_rad) / (1.0 + w)
    bias = -turn / steer.yaw_per_bias_rad
    return max(-steer.band, min(steer.band, bias))


def _side_scale(side: SideLever | None, *, frequency_hz: float, left: float) -> float:
    """The side-bend factor that takes ``left``, what the stroke leaves of the relative step
    error."""
    if side is None or side.gain <= 0.0 or frequency_hz > side.max_hz:
        return 1.0
    return min(max(1.0 - side.gain * left, 1.0 - side.band), 1.0)


def with_stroke(gait: GaitConfig, stroke_scale: float) -> GaitConfig:
    return dataclasses.replace(
        gait, tumble=dataclasses.replace(gait.tumble, stroke_scale=stroke_scale)
    )


def with_landing(gait: GaitConfig, corr: LandingCorrection) -> GaitConfig:
    """The gait with a landing correction's stroke and side bend."""
    t = gait.tumble
    return dataclasses.replace(
        gait,
        tumble=dataclasses.replace(
            t,
            stroke_scale=corr.stroke_scale,
            side_phi_rad=t.side_phi_rad * corr.side_scale,
            side_bias=corr.side_bias,
        ),
    )


def shifted_states(
    lattice: Lattice, state: State, centroid_xy_m: tuple[float, float], *, within_m: float
) -> list[State]:
    """``state`` moved by a lattice translation (its parity, the limbs in the same slots) to
    each other cell whose centroid lies within ``within_m`` of the measured footprint centroid,
    nearest first."""
    x, y = centroid_xy_m
    found = []
    for dm in (-2, -1, 0, 1, 2):
        for dn in (-2, -1, 0, 1, 2):
            if dm == dn == 0:
                continue
            cell = (state.m + dm, state.n + dn, state.p)
            cx, cy = lattice.centroid(cell)
            d = math.hypot(cx - x, cy - y)
            if d <= within_m:
                found.append((d, dataclasses.replace(state, m=cell[0], n=cell[1])))
    return [s for _, s in sorted(found, key=lambda item: item[0])]


def shifted_plan(
    planner: PlannerPort,
    state: State,
    goal: Goal,
    *,
    lattice: Lattice,
    centroid_xy_m: tuple[float, float],
    within_m: float,
    moves: tuple[str, ...],
    objective: str,
    timeout_s: float,
) -> Plan | None:
    """A plan from the nearest other cell the measured footprint fits as well (see the module's
    Escape); None if no such cell has one."""
    for shifted in shifted_states(lattice, state, centroid_xy_m, within_m=within_m):
        try:
            return planner.plan(
                shifted, goal, moves=moves, objective=objective, timeout_s=timeout_s
            )
        except NoPlan:
            continue
    return None


def escape_plan(
    planner: PlannerPort,
    state: State,
    goal: Goal,
    *,
    moves: tuple[str, ...],
    objective: str,
    timeout_s: float,
) -> Plan | None:
    """A plan whose first move tumbles out of the (blocked) cell of ``state``; None if none exists.

    The three escapes cost the same tumble, so the one with the cheapest rest wins; the tumble
    itself is priced at the spec's flat-terrain defaults.
    """
    if "tumble" not in moves:
        return None
    best: tuple[int, Plan] | None = None
    for edge in range(3):
        try:
            rest = planner.plan(
                tumble(state, edge), goal, moves=moves, objective=objective, timeout_s=timeout_s
            )
        except NoPlan:
            continue
        if best is None or rest.cost < best[1].cost:
            best = (edge, rest)
    if best is None:
        return None
    edge, rest = best
    side = rest.lattice.side_m
    energy = move_costs(CostRates(), side_m=side, objective="energy").cheapest(TUMBLE)
    time_s = move_costs(CostRates(), side_m=side, objective="time").cheapest(TUMBLE)
    return Plan(
        lattice=rest.lattice,
        objective=rest.objective,
        states=(state,) + rest.states,
        moves=(Tumble(edge),) + rest.moves,
        energy_j=rest.energy_j + energy,
        time_s=rest.time_s + time_s,
        stats=rest.stats,
    )
