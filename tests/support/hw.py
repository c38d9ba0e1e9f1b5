"""Shared helpers of the hw tests and their own checks.

A fake clock, segments from eq. 1, an emulated rig.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from executor.robot.model import RobotModel
from executor.robot.pneumatic import PneumaticConfig
from executor.wire.protocol import LatticeMsg, Segment
from hw_backend.emulator import RigEmulator
from hw_backend.governor import Governor
from hw_backend.player import Notice, Player
from hw_backend.rig import RigConfig

ROBOT = RobotModel()


class FakeClock:
    """A monotonic clock the test moves by hand."""

    def __init__(self, t_s: float = 1000.0) -> None:
        self.t_s = t_s

    def __call__(self) -> float:
        return self.t_s

    def advance(self, dt_s: float) -> None:
        self.t_s += dt_s


def eq1_lengths(
    theta: np.ndarray, phi: np.ndarray, *, radius_m: float = ROBOT.limb_radius_m
) -> np.ndarray:
    """Paper eq. 1 written out: l_ij = -r phi_i cos(2 pi (j - 1) / 3 - theta_i).

    Index 3 i + (j - 1).
    """
    n = theta.shape[0]
    out = np.zeros((n, 12))
    for i in range(4):
        for j in range(1, 4):
            out[:, 3 * i + (j - 1)] = (
                -radius_m * phi[:, i] * np.cos(2 * math.pi * (j - 1) / 3 - theta[:, i])
            )
    return out


def make_segment(
    *,
    segment_id: str = "s-0",
    n: int = 131,
    duration_s: float = 1.3,
    theta_rad: float = 0.0,
    peak_phi_rad: float = math.pi / 2,
    limbs: Sequence[int] = (0, 1, 2, 3),
    settle_s: float = 0.2,
    l_m: list[list[float]] | None = None,
    robot: str = "r1",
    index: int = 0,
) -> Segment:
    """A segment whose limbs bend to ``peak_phi_rad`` and back (sine), l_m by eq. 1 unless given."""
    t = np.linspace(0.0, duration_s, n)
    phi = np.zeros((n, 4))
    for i in limbs:
        phi[:, i] = peak_phi_rad * np.sin(math.pi * t / duration_s)
    phi = np.clip(phi, 0.0, math.pi)
    theta = np.full((n, 4), theta_rad)
    lengths = eq1_lengths(theta, phi).tolist() if l_m is None else l_m
    return Segment(
        robot=robot,
        run_id="run-t",
        segment_id=segment_id,
        index=index,
        kind="tumble",
        move={},
        start_state=[0, 0, 0, 0, 1, 2, 3],
        end_state=[0, 0, 1, 3, 1, 2, 0],
        lattice=LatticeMsg(side=0.426, origin=[0.0, 0.0]),
        roles=["head", "tail", "right", "left"],
        gamma_rad=[0.0] * 4,
        frequency_hz=1.0 / (2 * duration_s),
        settle_s=settle_s,
        t_s=t.tolist(),
        theta_rad=theta.tolist(),
        phi_rad=phi.tolist(),
        l_m=lengths,
    )


def plan_segments(lattice_side_m: float = 0.426) -> list[Segment]:
    """A four-move plan (tumble, pivot, crawl, tumble) from the executor's own segment builder,
    with the robot file's gaits."""
    from executor.motion.config import load_gait
    from executor.motion.segments import build_segment
    from lattice_planner.lattice import Lattice, State, successors

    gait = load_gait()
    lattice = Lattice(side_m=lattice_side_m)
    state = State.of(0, 0, 0, 1, 0, 2, 3)
    segs = []
    for kind in ("tumble", "pivot", "crawl", "tumble"):
        move, nxt = next((m, n) for m, n in successors(state) if m.type == kind)
        segs.append(
            build_segment(
                run_id="plan",
                index=len(segs),
                start=state,
                move=move,
                lattice=lattice,
                robot=ROBOT,
                gait=gait,
            )
        )
        state = nxt
    return segs


class Rig:
    """An emulated rig on a fake clock: emulator + governor + player.

    ``run(s)`` ticks at the control rate.
    """

    def __init__(
        self,
        rig: RigConfig | None = None,
        *,
        t0: float = 1000.0,
        pneumatic: PneumaticConfig | None = None,
    ) -> None:
        self.rig = rig or RigConfig()
        self.clock = FakeClock(t0)
        self.emu = RigEmulator(
            rig=self.rig,
            robot=ROBOT,
            pneumatic=pneumatic,
            clock=self.clock,
            sleep=self.clock.advance,
        )
        self.governor = Governor(config=self.rig.governor, clock=self.clock)
        self.notices: list[Notice] = []
        self.player = Player(
            rig=self.rig,
            daq=self.emu,
            governor=self.governor,
            clock=self.clock,
            notify=self.notices.append,
        )
        self.peak_true_bar = 0.0
        self.peak_volts = 0.0

    def run(self, seconds: float, *, until=None) -> None:
        period = 1.0 / self.rig.control_rate_hz
        for _ in range(int(round(seconds / period))):
            self.clock.advance(period)
            self.player.tick()
            self.peak_true_bar = max(self.peak_true_bar, float(self.emu.true_pressures_bar().max()))
            self.peak_volts = max(self.peak_volts, max(self.emu.ao_volts))
            if until is not None and until():
                return

    def kinds(self) -> list[str]:
        return [n.kind for n in self.notices]


def test_eq1_helper_matches_the_executors_kinematics():
    from executor.robot.kinematics import muscle_lengths

    rng = np.random.default_rng(3)
    theta = rng.uniform(-math.pi, math.pi, (20, 4))
    phi = rng.uniform(0, math.pi, (20, 4))
    ours = eq1_lengths(theta, phi)
    theirs = muscle_lengths(theta, phi, radius_m=ROBOT.limb_radius_m).reshape(20, 12)
    assert np.allclose(ours, theirs, atol=1e-15)
    assert np.allclose(
        ours.reshape(20, 4, 3).sum(-1), 0.0, atol=1e-15
    )  # eq. 1: the three changes sum to 0


def test_fake_clock_drives_the_emulator():
    r = Rig()
    r.run(0.5)
    assert r.player.ticks == 50
    assert r.player.monitor.energy.energy_j == 0.0  # vented, nothing fills
    assert r.governor.latch_state is None
