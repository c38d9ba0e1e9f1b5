"""Plays a Segment on sim time: validation, bend-space resampling, the pneumatic plant, joints.

A segment is refused (``SegmentRefused`` with the reason) when any value is
not finite, the arrays are not N x 4, a bend is
outside [0, the robot's bend limit], the times do not increase from >= 0,
settle_s is outside [0, 10] s, or it lasts longer than ``sim.max_segment_s``.
Accepted samples are interpolated in bend-vector space (phi cos theta,
phi sin theta: no theta wrap, no jump while bent) on a grid of
``sim.target_rate_hz``. When the first sample differs from the bend the limbs
were commanded to hold, an entry ramp at ``sim.entry_bend_rate_rad_s`` is
played first.

The pneumatic plant (executor.robot.pneumatic, the robot file's [pneumatic])
turns the commanded bends into set points (eq. 1 and the muscle model), runs
the ITVs, tubes and PMAs on the same grid from the pressures the last segment
left, and so gives the pressures the muscles reach, the supply's flow and the
eq. 9 energy. With ``limbs_follow = "reached"`` the limbs bend to the reached
pressures (eq. 5-6) and the joint targets are mapped from those; with
``"command"`` they follow the command as before (the plant still prices it).
Joint targets are interpolated linearly at every physics step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from executor.robot.model import RobotModel
from executor.robot.pneumatic import (
    PlantState,
    PneumaticConfig,
    PneumaticPlant,
    PneumaticTrace,
    bends_to_pressures_bar,
    pressures_to_bends,
)
from executor.robot.pneumatic.energy import power_w, trace_energy_j
from executor.wire.backend import SegmentRefused, busy_text
from executor.wire.protocol import Segment
from sim_backend.model import N_LIMBS, SimConfig, bend_to_joints_batch


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Commanded bend vectors (M x 4 x 2) and the joint targets the limbs follow (M x 4 * 2N) on
    increasing times (M,) from 0; the plant's run on its own grid from 0 (with its cumulative
    eq. 9 energy); ``command_s`` is when the command ends (the rest holds its last bend)."""

    times_s: np.ndarray
    bends: np.ndarray
    joints: np.ndarray | None = None  # None: a command not mapped to joints yet (with_plant maps)
    trace: PneumaticTrace | None = None
    energy_j: np.ndarray | None = None
    command_s: float | None = None

    @property
    def command_end_s(self) -> float:
        return self.duration_s if self.command_s is None else self.command_s

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1])

    def _locate(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = np.clip(t_s, 0.0, self.duration_s)
        i = np.clip(np.searchsorted(self.times_s, t, side="right") - 1, 0, len(self.times_s) - 2)
        span = self.times_s[i + 1] - self.times_s[i]
        w = np.where(span > 0, (t - self.times_s[i]) / np.where(span > 0, span, 1.0), 0.0)
        return i, w

    def joints_at(self, t_s: np.ndarray) -> np.ndarray:
        """Joint targets at the times t_s (K,) -> (K, J)."""
        assert self.joints is not None, "a command trajectory has no joints before with_plant"
        if len(self.times_s) == 1:
            return np.repeat(self.joints, len(t_s), axis=0)
        i, w = self._locate(np.asarray(t_s, dtype=float))
        return self.joints[i] * (1.0 - w)[:, None] + self.joints[i + 1] * w[:, None]

    def bend_at(self, t_s: float) -> np.ndarray:
        if len(self.times_s) == 1:
            return self.bends[0].copy()
        i, w = self._locate(np.array([t_s]))
        return self.bends[i[0]] * (1.0 - w[0]) + self.bends[i[0] + 1] * w[0]


def bends_to_joints(bends: np.ndarray, n_disks: int) -> np.ndarray:
    """(M, 4, 2) bend vectors -> (M, 4 * 2N) joint targets, limb 0 first."""
    m = bends.shape[0]
    phi = np.hypot(bends[:, :, 0], bends[:, :, 1])
    theta = np.arctan2(bends[:, :, 1], bends[:, :, 0])
    q = bend_to_joints_batch(theta.reshape(-1), phi.reshape(-1), n_disks)
    return q.reshape(m, N_LIMBS * 2 * n_disks)


def hold(bend: np.ndarray) -> Trajectory:
    """Command: hold one bend (4 x 2) forever."""
    bends = np.asarray(bend, dtype=float).reshape(1, N_LIMBS, 2)
    return Trajectory(times_s=np.zeros(1), bends=bends)


def ramp(start: np.ndarray, end: np.ndarray, *, rate_rad_s: float, grid_hz: float) -> Trajectory:
    """Command: move every limb from bend ``start`` to ``end`` (4 x 2) at most at ``rate_rad_s``."""
    dist = float(np.max(np.linalg.norm(end - start, axis=1)))
    duration = dist / rate_rad_s
    if duration < 1e-6:
        return hold(end)
    n = max(2, int(math.ceil(duration * grid_hz)) + 1)
    times = np.linspace(0.0, duration, n)
    u = 0.5 - 0.5 * np.cos(np.pi * times / duration)  # smooth start and stop
    bends = start[None] + (end - start)[None] * u[:, None, None]
    return Trajectory(times_s=times, bends=bends)


def check_segment(seg: Segment, *, robot: RobotModel, sim: SimConfig) -> None:
    """Raise :class:`SegmentRefused` naming the first problem of ``seg``."""
    try:
        t = np.asarray(seg.t_s, dtype=float)
        theta = np.asarray(seg.theta_rad, dtype=float)
        phi = np.asarray(seg.phi_rad, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SegmentRefused(f"segment arrays are not numeric: {exc}") from None
    n = t.shape[0] if t.ndim == 1 else -1
    if n < 2:
        raise SegmentRefused("segment needs t_s with at least 2 samples")
    if theta.shape != (n, N_LIMBS) or phi.shape != (n, N_LIMBS):
        raise SegmentRefused(
            f"theta_rad and phi_rad must be {n} x {N_LIMBS}, got {theta.shape} and {phi.shape}"
        )
    for name, arr in (("t_s", t), ("theta_rad", theta), ("phi_rad", phi)):
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            raise SegmentRefused(f"{name} has a non-finite value at index {bad[0].tolist()}")
    if not math.isfinite(seg.settle_s) or not (0.0 <= seg.settle_s <= 10.0):
        raise SegmentRefused(f"settle_s must be in [0, 10] s, got {seg.settle_s}")
    if t[0] < 0 or np.any(np.diff(t) <= 0):
        raise SegmentRefused("t_s must start at >= 0 and increase strictly")
    if t[-1] > sim.max_segment_s:
        raise SegmentRefused(
            f"segment lasts {t[-1]:.1f} s, more than sim.max_segment_s = {sim.max_segment_s:g}"
        )
    lim = robot.bend_limit_rad + 1e-9
    over = np.argwhere((phi < -1e-9) | (phi > lim))
    if over.size:
        i, limb = over[0]
        raise SegmentRefused(
            f"limb {limb} phi {phi[i, limb]:.4f} rad at sample {i} is outside "
            f"[0, {robot.bend_limit_rad:.4f}] (the bend limit)"
        )


def segment_trajectory(
    seg: Segment,
    *,
    robot: RobotModel,
    sim: SimConfig,
    current_bend: np.ndarray,
) -> Trajectory:
    """Check ``seg`` and build the command the player plays: entry ramp + resampled segment."""
    check_segment(seg, robot=robot, sim=sim)
    t = np.asarray(seg.t_s, dtype=float)
    phi = np.clip(np.asarray(seg.phi_rad, dtype=float), 0.0, robot.bend_limit_rad)
    theta = np.asarray(seg.theta_rad, dtype=float)
    samples = np.stack([phi * np.cos(theta), phi * np.sin(theta)], axis=2)  # (n, 4, 2)
    n_grid = max(2, int(math.ceil((t[-1] - t[0]) * sim.target_rate_hz)) + 1)
    grid = np.linspace(t[0], t[-1], n_grid)
    bends = np.empty((n_grid, N_LIMBS, 2))
    for limb in range(N_LIMBS):
        for c in range(2):
            bends[:, limb, c] = np.interp(grid, t, samples[:, limb, c])
    entry = ramp(
        np.asarray(current_bend, dtype=float),
        bends[0],
        rate_rad_s=sim.entry_bend_rate_rad_s,
        grid_hz=sim.target_rate_hz,
    )
    lead = entry.duration_s + t[0]  # t_s[0] > 0: the first sample is held until then
    times = grid - t[0] + lead
    if lead > 0:
        times = np.concatenate([entry.times_s, times])
        bends = np.concatenate([entry.bends, bends])
    keep = np.concatenate([[True], np.diff(times) > 1e-9])
    return Trajectory(times_s=times[keep], bends=bends[keep])


@dataclass(frozen=True)
class PneumaticReading:
    """The plant at one instant: muscle pressures, supply, its ANR flow, power, energy so far."""

    pressures_bar: tuple[float, ...]
    supply_bar: float
    flow_lpm: float
    power_w: float
    energy_j: float
    energy_convention: str


def _resample(traj: Trajectory, grid_s: np.ndarray) -> np.ndarray:
    """The commanded bend vectors (K, 4, 2) at ``grid_s`` (held after the end)."""
    if len(traj.times_s) == 1:
        return np.repeat(traj.bends, len(grid_s), axis=0)
    flat = traj.bends.reshape(len(traj.times_s), -1)
    t = np.clip(grid_s, 0.0, traj.duration_s)
    cols = [np.interp(t, traj.times_s, flat[:, c]) for c in range(flat.shape[1])]
    return np.stack(cols, axis=1).reshape(len(grid_s), N_LIMBS, 2)


def bend_vectors(theta_rad: np.ndarray, phi_rad: np.ndarray) -> np.ndarray:
    return np.stack([phi_rad * np.cos(theta_rad), phi_rad * np.sin(theta_rad)], axis=-1)


def with_plant(
    traj: Trajectory, *, plant: PneumaticPlant, start: PlantState, hold_s: float, dt_s: float
) -> Trajectory:
    """``traj`` priced by the plant (and, when the limbs follow it, bent to its pressures).

    The plant runs from ``start`` on a grid of ``dt_s`` over the command and ``hold_s`` more
    with the last bend held, so the pressures settle before the trajectory ends.
    """
    n = max(2, int(math.floor((traj.duration_s + hold_s) / dt_s)) + 1)
    grid = dt_s * np.arange(n)
    cmd = _resample(traj, grid)
    phi, theta = np.hypot(cmd[..., 0], cmd[..., 1]), np.arctan2(cmd[..., 1], cmd[..., 0])
    trace = plant.run(bends_to_pressures_bar(theta, phi, robot=plant.robot), dt_s=dt_s, start=start)
    cfg = plant.cfg
    energy = trace_energy_j(
        trace, convention=cfg.energy_convention, atmosphere_bar=cfg.atmosphere_bar
    )
    if not cfg.follows_reached:
        return Trajectory(
            times_s=traj.times_s,
            bends=traj.bends,
            joints=bends_to_joints(traj.bends, plant.robot.disks_per_limb),
            trace=trace,
            energy_j=energy,
            command_s=traj.duration_s,
        )
    reached = bend_vectors(*pressures_to_bends(trace.muscle_bar, robot=plant.robot))
    return Trajectory(
        times_s=grid,
        bends=cmd,
        joints=bends_to_joints(reached, plant.robot.disks_per_limb),
        trace=trace,
        energy_j=energy,
        command_s=traj.duration_s,
    )


class Player:
    """What the limbs are commanded to do, on sim time, and what the pneumatic plant makes of it."""

    def __init__(
        self, *, robot: RobotModel, sim: SimConfig, pneumatic: PneumaticConfig | None = None
    ) -> None:
        self.robot = robot
        self.sim = sim
        self.n_disks = robot.disks_per_limb
        self.pneumatic = pneumatic or PneumaticConfig()
        self.plant = PneumaticPlant.build(robot, self.pneumatic)
        cfg = self.pneumatic
        #: the plant runs this long past a command so its pressures settle (6 time constants)
        self.hold_s = 6.0 * (max(cfg.itv_tau_fill_s, cfg.itv_tau_exhaust_s) + self.plant.tube_tau_s)
        self._dt_s = 1.0 / sim.target_rate_hz
        self.segment: Segment | None = None
        self._t0 = 0.0
        self._energy0_j = 0.0
        self._traj = self._priced(hold(np.zeros((N_LIMBS, 2))), PlantState.vented())
        self._end_s = 0.0  # sim time when the segment (with settle) is done
        self.relaxed_at_s = 0.0  # sim time when the last stop's relax ramp ends

    # ------------------------------------------------------------------ plant

    def _priced(self, traj: Trajectory, start: PlantState, extra_s: float = 0.0) -> Trajectory:
        return with_plant(
            traj, plant=self.plant, start=start, hold_s=extra_s + self.hold_s, dt_s=self._dt_s
        )

    def _install(self, traj: Trajectory, *, t_s: float, extra_s: float = 0.0) -> None:
        """Play ``traj`` from sim time t_s, the plant continuing from its state now."""
        trace = self._traj.trace
        assert trace is not None
        start = trace.state_at(trace.index_at(t_s - self._t0))
        energy0 = self.energy_at(t_s)
        self._traj = self._priced(traj, start, extra_s)
        self._t0 = t_s
        self._energy0_j = energy0

    def energy_at(self, t_s: float) -> float:
        """Eq. 9 energy [J] the plant has drawn since the sim started, at sim time t_s."""
        traj = self._traj
        assert traj.trace is not None and traj.energy_j is not None
        return self._energy0_j + float(np.interp(t_s - self._t0, traj.trace.t_s, traj.energy_j))

    def reading(self, t_s: float) -> PneumaticReading:
        """The plant at sim time t_s (the step in progress gives the flow)."""
        trace = self._traj.trace
        assert trace is not None
        k = trace.index_at(t_s - self._t0)
        flow = float(trace.flow_lpm[k + 1]) if k + 1 < len(trace.t_s) else 0.0
        cfg = self.pneumatic
        return PneumaticReading(
            pressures_bar=tuple(float(p) for p in trace.muscle_bar[k]),
            supply_bar=cfg.supply_bar,
            flow_lpm=flow,
            power_w=float(
                power_w(
                    cfg.supply_bar,
                    flow,
                    convention=cfg.energy_convention,
                    atmosphere_bar=cfg.atmosphere_bar,
                )
            ),
            energy_j=self.energy_at(t_s),
            energy_convention=cfg.energy_convention,
        )

    def reached_bend_at(self, t_s: float) -> np.ndarray:
        """The bend (4 x 2) the muscles' pressures make at sim time t_s (eq. 5-6)."""
        trace = self._traj.trace
        assert trace is not None
        k = trace.index_at(t_s - self._t0)
        return bend_vectors(*pressures_to_bends(trace.muscle_bar[k], robot=self.robot))

    # ------------------------------------------------------------------ commands

    @property
    def busy(self) -> bool:
        return self.segment is not None

    def bend_at(self, t_s: float) -> np.ndarray:
        """The commanded bend (4 x 2) at sim time t_s."""
        return self._traj.bend_at(t_s - self._t0)

    def start(self, seg: Segment, *, t_s: float) -> float:
        """Accept ``seg`` at sim time t_s; the sim time its settle ends.

        Raises :class:`SegmentRefused` (busy, or a segment it cannot play).
        """
        if self.segment is not None:
            raise SegmentRefused(busy_text(self.segment.segment_id))
        traj = segment_trajectory(
            seg, robot=self.robot, sim=self.sim, current_bend=self.bend_at(t_s)
        )
        self._install(traj, t_s=t_s, extra_s=seg.settle_s)
        self.segment = seg
        self._end_s = t_s + traj.duration_s + seg.settle_s
        return self._end_s

    @property
    def end_s(self) -> float:
        """Sim time when the playing segment's command and settle hold are over."""
        return self._end_s

    def finished(self, t_s: float) -> bool:
        return self.segment is not None and t_s >= self._end_s - 1e-9

    def finish(self) -> Segment | None:
        """Close the current segment (its last bend stays held); the segment that was playing."""
        seg = self.segment
        self.segment = None
        return seg

    def stop(self, *, t_s: float) -> Segment | None:
        """Cut the segment and relax every limb to the rest pose (straight) at the entry ramp's
        rate; the segment that was cut, if any.

        Holding the bends instead froze the robot on one tip in 2 of 7 stops along a tumble
        (at 20 and 30 % of it); relaxed, a straight-limbed tetrahedron can only come to rest on
        three tips, before or after the edge it was rolling over (tests/test_newcomer.py). With
        the limbs following the plant, the regulators' set points ramp down and the muscles
        exhaust behind them.
        """
        now = self.bend_at(t_s)
        traj = ramp(
            now,
            np.zeros_like(now),
            rate_rad_s=self.sim.entry_bend_rate_rad_s,
            grid_hz=self.sim.target_rate_hz,
        )
        return self._relax_with(traj, t_s=t_s)

    def relax(self, *, t_s: float) -> Segment | None:
        """E-stop: cut any segment and straighten every limb (like venting).

        With the plant, every set point drops to 0 at once and the limbs straighten as the
        muscles exhaust; without, the bends ramp to straight at ``sim.estop_bend_rate_rad_s``.
        """
        now = self.bend_at(t_s)
        if self.pneumatic.follows_reached:
            traj = hold(np.zeros_like(now))
        else:
            traj = ramp(
                now,
                np.zeros_like(now),
                rate_rad_s=self.sim.estop_bend_rate_rad_s,
                grid_hz=self.sim.target_rate_hz,
            )
        return self._relax_with(traj, t_s=t_s)

    def _relax_with(self, traj: Trajectory, *, t_s: float) -> Segment | None:
        self._install(traj, t_s=t_s)
        self.relaxed_at_s = t_s + self._traj.duration_s
        return self.finish()

    def joints_for(self, t_s: np.ndarray) -> np.ndarray:
        """Joint targets at the sim times ``t_s`` (K,) -> (K, J)."""
        return self._traj.joints_at(np.asarray(t_s, dtype=float) - self._t0)
