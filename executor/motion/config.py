"""Gait parameters: the robot file's [gait.tumble], [gait.pivot] and [gait.crawl] (docs/gait.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from executor.robot.file import check_range, dataclass_from_section, read_robot_file
from executor.robot.model import RobotConfigError

ENVELOPES = ("sine", "tukey", "rise")
MIN_RATE_HZ = 100.0


def _check_common(where: str, *, frequency_hz: float, settle_s: float, rate_hz: float) -> None:
    check_range(f"{where}.frequency_hz", frequency_hz, 0.05, 5.0)
    check_range(f"{where}.settle_s", settle_s, 0.0, 10.0)
    if rate_hz < MIN_RATE_HZ or rate_hz > 2000.0:
        raise RobotConfigError(
            f"{where}.rate_hz must be in [{MIN_RATE_HZ:g}, 2000] Hz, got {rate_hz:g}"
        )


def _check_circles(
    where: str, *, rho_m: float, cycles_name: str, cycles: float, ramp_cycles: float
) -> None:
    """The eq. 7 circle gaits' shared ranges: radius, cycle count and its ramps."""
    check_range(f"{where}.rho_m", rho_m, 0.04, 0.10)
    check_range(f"{where}.{cycles_name}", cycles, 0.5, 20.0)
    check_range(f"{where}.ramp_cycles", ramp_cycles, 0.05, 1.0)
    if 2.0 * ramp_cycles > cycles:
        raise RobotConfigError(
            f"{where}.{cycles_name} ({cycles:g}) must be at least 2 x ramp_cycles"
        )


@dataclass(frozen=True, kw_only=True)
class TumbleGait:
    """Table II profile: ceilings (standard frame) and the envelopes that shape them."""

    frequency_hz: float = 0.75
    settle_s: float = 0.25
    rate_hz: float = 200.0
    head_phi_rad: float = 5.0 * math.pi / 12.0
    tail_phi_first_rad: float = math.pi / 3.0
    tail_phi_second_rad: float = math.pi / 4.0
    side_phi_rad: float = 7.0 * math.pi / 18.0
    side_sweep_rad: float = 3.0 * math.pi / 4.0
    ceiling_scale: float = 1.0
    stroke_scale: float = 1.0
    #: steering (landing control's yaw lever): the right limb's bend ceiling x (1 + bias), the
    #: left's x (1 - bias); 0 = Table II's symmetric sides
    side_bias: float = 0.0
    head_envelope: str = "rise"
    tail_envelope: str = "rise"
    side_envelope: str = "tukey"
    rise_peak: float = 0.8
    tukey_edge: float = 0.25

    def __post_init__(self) -> None:
        w = "gait.tumble"
        _check_common(
            w, frequency_hz=self.frequency_hz, settle_s=self.settle_s, rate_hz=self.rate_hz
        )
        for name in ("head_phi_rad", "tail_phi_first_rad", "tail_phi_second_rad", "side_phi_rad"):
            check_range(f"{w}.{name}", getattr(self, name), 0.0, math.pi)
        check_range(f"{w}.side_sweep_rad", self.side_sweep_rad, 0.0, math.pi)
        check_range(f"{w}.ceiling_scale", self.ceiling_scale, 0.0, 1.5)
        check_range(f"{w}.stroke_scale", self.stroke_scale, 0.0, 4.0 / 3.0)
        check_range(f"{w}.side_bias", self.side_bias, -0.5, 0.5)
        for name in ("head_envelope", "tail_envelope", "side_envelope"):
            if getattr(self, name) not in ENVELOPES:
                raise RobotConfigError(
                    f"{w}.{name} must be one of {', '.join(ENVELOPES)}, got {getattr(self, name)!r}"
                )
        check_range(f"{w}.rise_peak", self.rise_peak, 0.05, 0.95)
        check_range(f"{w}.tukey_edge", self.tukey_edge, 0.01, 0.5)
        worst = self.ceiling_scale * max(
            self.head_phi_rad,
            self.tail_phi_first_rad,
            self.tail_phi_second_rad,
            self.side_phi_rad * (1.0 + abs(self.side_bias)),
        )
        if worst > math.pi + 1e-12:
            raise RobotConfigError(
                f"{w}: ceiling_scale x the largest ceiling is {worst:.3f} rad > pi"
            )

    @property
    def period_s(self) -> float:
        return 1.0 / self.frequency_hz


@dataclass(frozen=True, kw_only=True)
class PivotGait:
    """Turn in place: the three ground limbs run eq. 7 circles in phase, same sense."""

    frequency_hz: float = 0.75
    settle_s: float = 0.5
    rate_hz: float = 200.0
    rho_m: float = 0.10
    cycles: float = 7.0
    ramp_cycles: float = 0.25
    #: limb circling sense (+1 = theta increasing) that turns the robot +120 deg (counter-clockwise)
    limb_sense_for_ccw_turn: int = -1
    #: turn per full circle at rho_m (tumbling.md: about 41 deg at 10 cm); sizes the yaw trims
    turn_rad_per_cycle: float = 0.309

    def __post_init__(self) -> None:
        w = "gait.pivot"
        _check_common(
            w, frequency_hz=self.frequency_hz, settle_s=self.settle_s, rate_hz=self.rate_hz
        )
        _check_circles(
            w,
            rho_m=self.rho_m,
            cycles_name="cycles",
            cycles=self.cycles,
            ramp_cycles=self.ramp_cycles,
        )
        if self.limb_sense_for_ccw_turn not in (1, -1):
            raise RobotConfigError(
                f"{w}.limb_sense_for_ccw_turn must be +1 or -1, got {self.limb_sense_for_ccw_turn}"
            )
        check_range(f"{w}.turn_rad_per_cycle", self.turn_rad_per_cycle, 0.01, math.pi)


@dataclass(frozen=True, kw_only=True)
class CrawlGait:
    """Translate one lattice vector: the lead and trailing limbs circle in opposite senses; the
    anchor stays straight or circles too, and the up limb may circle for balance
    (docs/gait.md section 5)."""

    frequency_hz: float = 0.75
    settle_s: float = 0.5
    rate_hz: float = 200.0
    rho_m: float = 0.10
    cycles_per_step: float = 6.0
    ramp_cycles: float = 0.25
    #: phase of the third (trailing) limb, in cycles, that turns the base direction by 30 deg
    phase_shift_cycles: float = 0.09
    #: sign of that shift for a travel direction 30 deg counter-clockwise of the anchor vertex
    phase_sign_for_ccw: int = -1
    #: circling sense of the limb next counter-clockwise of the anchor (the trailing limb runs
    #: the other way)
    lead_sense: int = 1
    #: 0: the anchor stays straight; +-1: it circles too (same radius, in phase with the lead),
    #: in the sense this x the turn sign (+1 when the travel lies 30 deg counter-clockwise of
    #: the anchor's vertex; the two kinds of crawl are mirror images)
    anchor_sense_for_ccw: int = -1
    #: the up limb circles at this bend (0: straight), theta = 2 pi s (t / T + up_phase_cycles)
    #: from the horizontal travel direction, s = up_sense_for_ccw x the turn sign
    up_phi_rad: float = 1.0
    up_phase_cycles: float = 0.25
    up_sense_for_ccw: int = 1

    def __post_init__(self) -> None:
        w = "gait.crawl"
        _check_common(
            w, frequency_hz=self.frequency_hz, settle_s=self.settle_s, rate_hz=self.rate_hz
        )
        _check_circles(
            w,
            rho_m=self.rho_m,
            cycles_name="cycles_per_step",
            cycles=self.cycles_per_step,
            ramp_cycles=self.ramp_cycles,
        )
        check_range(f"{w}.phase_shift_cycles", self.phase_shift_cycles, 0.0, 0.5)
        check_range(f"{w}.up_phi_rad", self.up_phi_rad, 0.0, 0.5 * math.pi)
        check_range(f"{w}.up_phase_cycles", self.up_phase_cycles, -1.0, 1.0)
        if self.anchor_sense_for_ccw not in (-1, 0, 1):
            raise RobotConfigError(
                f"{w}.anchor_sense_for_ccw must be -1, 0 or +1, got {self.anchor_sense_for_ccw}"
            )
        for name in ("phase_sign_for_ccw", "lead_sense", "up_sense_for_ccw"):
            if getattr(self, name) not in (1, -1):
                raise RobotConfigError(f"{w}.{name} must be +1 or -1, got {getattr(self, name)}")


@dataclass(frozen=True, kw_only=True)
class GaitConfig:
    tumble: TumbleGait = TumbleGait()
    pivot: PivotGait = PivotGait()
    crawl: CrawlGait = CrawlGait()


def gait_from_doc(doc: dict[str, Any]) -> GaitConfig:
    """[gait.tumble], [gait.pivot], [gait.crawl] of a parsed robot file (each optional)."""
    gait = doc.get("gait", {})
    if not isinstance(gait, dict):
        raise RobotConfigError("gait must be a table with sub-tables tumble, pivot, crawl")
    unknown = [k for k in gait if k not in ("tumble", "pivot", "crawl")]
    if unknown:
        raise RobotConfigError(f"gait.{unknown[0]}: unknown table (known: tumble, pivot, crawl)")
    return GaitConfig(
        tumble=dataclass_from_section(TumbleGait, gait.get("tumble", {}), "gait.tumble"),
        pivot=dataclass_from_section(PivotGait, gait.get("pivot", {}), "gait.pivot"),
        crawl=dataclass_from_section(CrawlGait, gait.get("crawl", {}), "gait.crawl"),
    )


def load_gait(path: str | Path | None = None) -> GaitConfig:
    return gait_from_doc(read_robot_file(path))
