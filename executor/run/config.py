"""Run-loop tolerances and budgets: the robot file's [executor] section."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from executor.robot.file import check_range, dataclass_from_section, read_robot_file
from executor.robot.model import RobotConfigError


@dataclass(frozen=True, kw_only=True)
class ExecutorConfig:
    """Run-loop tolerances and budgets ([executor])."""

    #: largest tip-to-vertex distance of an observed footprint, as a fraction of the side a. A
    #: rigid footprint is never more than a / sqrt(3) = 0.577 a from the nearest cell of its
    #: parity, and slip that adds up to that is normal (replanning absorbs it); yaw adds up to
    #: 0.25 a at 28 deg. The default flags what that cannot explain: a footprint torn out of
    #: shape or slid far.
    off_lattice_fraction: float = 0.75
    #: the up tip must stand this much above the highest ground tip, else the robot has fallen
    min_up_height_m: float = 0.10
    #: footprint yaw error that triggers a corrective trim (or a stop when trims are off)
    yaw_correct_rad: float = math.radians(10.0)
    #: footprint yaw error at which the run stops with yaw_drift (must stay below 30 deg)
    yaw_stop_rad: float = math.radians(28.0)
    #: "trim" (a short pivot when pivots are allowed) or "stop"
    yaw_correction: str = "trim"
    max_trims_per_move: int = 2
    move_budget_factor: float = 3.0
    move_budget_extra: int = 6
    #: added to segment duration + settle for the backend's timeout
    execute_margin_s: float = 2.0
    #: how long past its timeout (or a cancel) a silent backend call is awaited before giving up
    execute_grace_s: float = 1.0
    plan_timeout_s: float = 5.0
    #: a backend whose state stream stalls this long is lost (a frozen process whose socket
    #: stays open). At most 1 s, so that a frozen backend fails the run within about 1 s; 0.5 s
    #: fired falsely on a loaded 2-core machine. ``tumble serve --backend-timeout`` overrides it.
    backend_timeout_s: float = 0.8
    #: landing control (executor.run.recovery): stroke gain per relative step error (0 = off;
    #: 1 / the step's sensitivity to the stroke, 0.26 in the sim at 0.75 Hz) and band
    landing_gain: float = 3.8
    landing_band: float = 0.15
    #: the step the gait's own tumble makes at its own frequency (measured), the point the
    #: levers' sensitivities are taken about; 0 = the lattice step a / sqrt 3
    landing_reference_step_m: float = 0.0
    #: the side-bend lever: 1 / |the step's sensitivity to the side bend| (0.52 in the sim at
    #: 0.75 Hz, gain 1.9; 0 = off, the robot file's), its band, and the highest gait frequency
    #: it is used at (less side bend stops tumbles: at 0.9 of it at 1.0 Hz, docs/simulation.md)
    landing_side_gain: float = 0.0
    landing_side_band: float = 0.15
    landing_side_max_hz: float = 0.8
    #: the steering lever (executor.run.recovery.SteerLever): the side bias's band (0 = off),
    #: the yaw a unit of bias turns a tumble by (measured in the sim), the highest gait
    #: frequency it is used at
    landing_steer_band: float = 0.0
    landing_steer_yaw_per_bias_rad: float = 0.95
    landing_steer_max_hz: float = 0.8
    landing_steer_yaw_weight: float = 1.0
    #: tumbles out of a blocked cell the robot landed in, per run
    max_escapes: int = 3
    #: righting manoeuvres (executor.motion.righting) tried on a fallen robot before the run
    #: fails with ``fallen``, each time it is found fallen (0: a fallen robot fails the run and
    #: tumble serve refuses goals until it is stood up)
    max_rightings: int = 3

    def __post_init__(self) -> None:
        w = "executor"
        check_range(f"{w}.off_lattice_fraction", self.off_lattice_fraction, 0.05, 1.5)
        check_range(f"{w}.min_up_height_m", self.min_up_height_m, 0.0, 1.0)
        check_range(f"{w}.yaw_correct_rad", self.yaw_correct_rad, 0.0, math.radians(30.0))
        check_range(
            f"{w}.yaw_stop_rad", self.yaw_stop_rad, self.yaw_correct_rad, math.radians(30.0)
        )
        if self.yaw_correction not in ("trim", "stop"):
            raise RobotConfigError(
                f"{w}.yaw_correction must be 'trim' or 'stop', got {self.yaw_correction!r}"
            )
        check_range(f"{w}.max_trims_per_move", self.max_trims_per_move, 0, 10)
        check_range(f"{w}.move_budget_factor", self.move_budget_factor, 1.0, 100.0)
        check_range(f"{w}.move_budget_extra", self.move_budget_extra, 0, 1000)
        check_range(f"{w}.execute_margin_s", self.execute_margin_s, 0.0, 600.0)
        check_range(f"{w}.execute_grace_s", self.execute_grace_s, 0.0, 60.0)
        check_range(f"{w}.plan_timeout_s", self.plan_timeout_s, 0.01, 120.0)
        check_range(f"{w}.backend_timeout_s", self.backend_timeout_s, 0.1, 1.0)
        check_range(f"{w}.landing_gain", self.landing_gain, 0.0, 10.0)
        check_range(f"{w}.landing_band", self.landing_band, 0.0, 0.5)
        check_range(f"{w}.landing_reference_step_m", self.landing_reference_step_m, 0.0, 1.0)
        check_range(f"{w}.landing_side_gain", self.landing_side_gain, 0.0, 10.0)
        check_range(f"{w}.landing_side_band", self.landing_side_band, 0.0, 0.3)
        check_range(f"{w}.landing_side_max_hz", self.landing_side_max_hz, 0.0, 5.0)
        check_range(f"{w}.landing_steer_band", self.landing_steer_band, 0.0, 0.5)
        check_range(
            f"{w}.landing_steer_yaw_per_bias_rad", self.landing_steer_yaw_per_bias_rad, 0.0, 5.0
        )
        check_range(f"{w}.landing_steer_max_hz", self.landing_steer_max_hz, 0.0, 5.0)
        check_range(f"{w}.landing_steer_yaw_weight", self.landing_steer_yaw_weight, 0.0, 1000.0)
        check_range(f"{w}.max_escapes", self.max_escapes, 0, 100)
        check_range(f"{w}.max_rightings", self.max_rightings, 0, 10)


def load_executor_config(path: str | Path | None = None) -> ExecutorConfig:
    doc = read_robot_file(path)
    return dataclass_from_section(ExecutorConfig, doc.get("executor", {}), "executor")
