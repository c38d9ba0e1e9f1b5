"""Crawling gaits: eq. 7 heel circles of the ground limbs (pivots, crawls, yaw trims).

Role frames as in executor.motion.gait: a ground role's x points down and inward (away from the up
limb), so "in phase" means the same phase relative to each limb's own down-inward direction.
A circle of radius rho about the limb axis is a constant bend phi(rho) (eq. 3) whose direction
theta turns once per cycle; it is ramped in and out in bend-vector space, so every limb starts
and ends straight. "Counter-clockwise in its own frame" = theta increasing (right-handed about
the limb axis, which points from the hub to the tip).

Roles: pivot -> ``up`` and ``pivot`` (all three ground limbs); crawl -> ``up``, ``anchor``
(at the vertex 30 deg off the travel direction: straight, or circling in phase with the lead),
``lead`` (next counter-clockwise, seen from above) and ``trail``. The crawl's up role frame has
its x horizontal along the travel direction (executor.motion.remap), so its circle's phase is
the same in every direction.
"""

from __future__ import annotations

import math

import numpy as np

from executor.motion.config import CrawlGait, PivotGait
from executor.motion.gait import GaitSamples, check_frequency, ramp_envelope, sample_times
from executor.robot.kinematics import circle_phi
from executor.robot.model import RobotModel
from lattice_planner.errors import BadInput

UP = "up"
PIVOT = "pivot"
ANCHOR = "anchor"
LEAD = "lead"
TRAIL = "trail"


def circle_bend_vectors(
    t_s: np.ndarray,
    *,
    period_s: float,
    duration_s: float,
    ramp_s: float,
    phi_rad: float,
    sense: int,
    phase_cycles: float = 0.0,
) -> np.ndarray:
    """Bend vectors ``(N, 2)`` of an eq. 7 circle: theta = 2 pi (sense t / T + phase), ramped
    phi."""
    t = np.asarray(t_s, dtype=float)
    ang = 2.0 * math.pi * (sense * t / period_s + phase_cycles)
    mag = phi_rad * ramp_envelope(t, duration_s=duration_s, ramp_s=ramp_s)
    return np.stack([mag * np.cos(ang), mag * np.sin(ang)], axis=-1)


def _period(gait: PivotGait | CrawlGait, frequency_hz: float | None) -> float:
    return 1.0 / (gait.frequency_hz if frequency_hz is None else check_frequency(frequency_hz))


def pivot_samples(
    gait: PivotGait,
    *,
    robot: RobotModel,
    direction: int,
    frequency_hz: float | None = None,
    cycles: float | None = None,
) -> GaitSamples:
    """Pivot by +-120 deg (``direction`` +1 counter-clockwise): three ground limbs in phase.

    ``cycles`` overrides the gait's cycle count (a yaw trim runs a fraction of a pivot).
    """
    if direction not in (1, -1):
        raise BadInput(f"pivot direction must be +1 or -1, got {direction!r}")
    n_cycles = gait.cycles if cycles is None else float(cycles)
    if n_cycles < 2.0 * gait.ramp_cycles:
        raise BadInput(
            f"a pivot needs at least {2.0 * gait.ramp_cycles:g} cycles (two ramps), "
            f"got {n_cycles:g}"
        )
    period = _period(gait, frequency_hz)
    duration = n_cycles * period
    t = sample_times(duration, gait.rate_hz)
    phi = circle_phi(gait.rho_m, length_m=robot.limb_length_m)
    sense = direction * gait.limb_sense_for_ccw_turn
    ground = circle_bend_vectors(
        t,
        period_s=period,
        duration_s=duration,
        ramp_s=gait.ramp_cycles * period,
        phi_rad=phi,
        sense=sense,
    )
    return GaitSamples(
        "pivot", t, {UP: np.zeros_like(ground), PIVOT: ground}, period, gait.settle_s
    )


def trim_cycles(angle_rad: float, gait: PivotGait) -> float:
    """Cycles of a pivot that turns by ``angle_rad`` (each ramp counts half a ramp of turning)."""
    return max(abs(angle_rad) / gait.turn_rad_per_cycle + gait.ramp_cycles, 2.0 * gait.ramp_cycles)


def trim_samples(
    gait: PivotGait, *, robot: RobotModel, angle_rad: float, frequency_hz: float | None = None
) -> GaitSamples:
    """A short pivot that turns the footprint by ``angle_rad`` (counter-clockwise positive)."""
    if not math.isfinite(angle_rad) or angle_rad == 0.0 or abs(angle_rad) > math.pi / 3.0:
        raise BadInput(
            f"a yaw trim turns by 0 < |angle| <= 60 deg, got {math.degrees(angle_rad):.1f} deg"
        )
    direction = 1 if angle_rad > 0 else -1
    s = pivot_samples(
        gait,
        robot=robot,
        direction=direction,
        frequency_hz=frequency_hz,
        cycles=trim_cycles(angle_rad, gait),
    )
    return GaitSamples("trim", s.t_s, s.bend, s.period_s, s.settle_s)


def crawl_samples(
    gait: CrawlGait, *, robot: RobotModel, turn_sign: int, frequency_hz: float | None = None
) -> GaitSamples:
    """Crawl one lattice vector; ``turn_sign`` +1 when the travel direction lies 30 deg
    counter-clockwise of the anchor's vertex direction, -1 when clockwise."""
    if turn_sign not in (1, -1):
        raise BadInput(f"crawl turn sign must be +1 or -1, got {turn_sign!r}")
    period = _period(gait, frequency_hz)
    duration = gait.cycles_per_step * period
    t = sample_times(duration, gait.rate_hz)
    phi = circle_phi(gait.rho_m, length_m=robot.limb_length_m)
    ramp = gait.ramp_cycles * period

    def circle(phi_rad: float, sense: int, phase_cycles: float = 0.0) -> np.ndarray:
        if phi_rad == 0.0 or sense == 0:
            return np.zeros((len(t), 2))
        return circle_bend_vectors(
            t,
            period_s=period,
            duration_s=duration,
            ramp_s=ramp,
            phi_rad=phi_rad,
            sense=sense,
            phase_cycles=phase_cycles,
        )

    shift = gait.phase_sign_for_ccw * gait.phase_shift_cycles
    # the kind with turn sign -1 is the mirror image of the +1 kind, its roles lead and trail
    # swapped and its time shifted so that the lead keeps phase 0: the anchor's and the up
    # limb's circles then carry that shift too (docs/gait.md section 5)
    extra = 0.0 if turn_sign == 1 else gait.lead_sense * shift
    anchor_sense = gait.anchor_sense_for_ccw * turn_sign
    up_sense = gait.up_sense_for_ccw * turn_sign
    return GaitSamples(
        "crawl",
        t,
        {
            UP: circle(gait.up_phi_rad, up_sense, up_sense * (gait.up_phase_cycles + extra)),
            ANCHOR: circle(phi, anchor_sense, anchor_sense * extra),
            LEAD: circle(phi, gait.lead_sense),
            TRAIL: circle(phi, -gait.lead_sense, turn_sign * shift),
        },
        period,
        gait.settle_s,
    )
