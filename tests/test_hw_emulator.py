"""The player, governor and monitor closed around the rig emulator on a fake clock.

A plan's segments (executor.motion.segments) end to end; the ceiling never exceeded,
even by hostile segments; each emulated fault seen and the rig vented.
"""

from __future__ import annotations

import dataclasses
import math

import msgspec
import numpy as np
import pytest

from executor.robot.pneumatic import PneumaticConfig, segment_energy
from executor.wire.backend import SegmentRefused
from hw_backend import emulator as E
from hw_backend.player import prepare
from hw_backend.rig import RigConfig
from support.hw import ROBOT, Rig, make_segment, plan_segments

CEILING_V = 3.0 / 0.9


def play(r: Rig, seg, extra_s: float = 0.5):
    r.player.start(prepare(seg, robot=ROBOT, rig=r.rig))
    r.run(seg.duration_s + seg.settle_s + extra_s, until=lambda: r.player.busy is None)


def test_a_plans_segments_play_end_to_end():
    r = Rig()
    for seg in plan_segments():
        play(r, seg)
        r.run(0.2)
    done = [n for n in r.notices if n.kind == "segment_done"]
    assert [n.segment.index for n in done] == [0, 1, 2, 3]
    assert r.governor.latch_state is None and r.kinds().count("segment_started") == 4
    for n in done:
        rec = n.record
        assert rec.outcome == "done" and rec.bend_error_frac < 1e-6 and not rec.clipped
        assert rec.duration_s == pytest.approx(n.segment.duration_s + n.segment.settle_s, abs=0.02)
        # the shared pneumatic model's eq. 9 figure for this segment; the emulator reads it
        # through the rig's sensors: the supply droops under flow (P_in = P_s - R Q) and the
        # PFM711 saturates near 100 L/min, so it reads less than the truth, never more
        model = segment_energy(n.segment, robot=ROBOT, pneumatic=PneumaticConfig())
        assert 0.6 * model.metered_j < rec.energy_j <= 1.02 * model.energy_j, (rec, model)
        assert rec.peak_measured_bar == pytest.approx(
            rec.peak_command_bar, abs=0.25
        )  # the ITVs track
    assert r.peak_true_bar <= 3.0 and r.peak_volts <= CEILING_V + 1e-9
    assert r.player.monitor.energy.energy_j == pytest.approx(
        sum(n.record.energy_j for n in done), rel=0.05
    )


def test_a_segment_asking_too_much_is_clamped_at_the_ceiling():
    seg = make_segment(theta_rad=math.pi + math.radians(30), peak_phi_rad=math.pi)  # needs 3.46 bar
    # eight muscles filling to 3 bar draw ~370 L/min: a 4 bar supply droops below ceiling + the
    # ITV's 1 bar margin (a monitor mismatch, rightly); this rig's supply is 5 bar
    r = Rig(pneumatic=dataclasses.replace(PneumaticConfig(), supply_bar=5.0))
    prog = prepare(seg, robot=ROBOT, rig=r.rig)
    assert prog.clipped and prog.setpoints_bar.max() > 3.4 and 0.1 < prog.bend_error_frac < 0.2
    play(r, seg)
    assert r.kinds()[-1] == "segment_done" and r.notices[-1].record.clipped
    assert r.peak_volts <= CEILING_V + 1e-9 and r.peak_true_bar <= 3.0
    assert r.notices[-1].record.peak_command_bar == pytest.approx(3.0)


@pytest.mark.parametrize(
    "mutate,match",
    [
        (lambda s: dict(l_m=[[1e6] * 12] * len(s.t_s)), "beyond physical"),
        (
            lambda s: dict(l_m=[[-0.5] + [0.0] * 11] * len(s.t_s)),
            r"l_m\[0\]\[0\] = -0.5 m is beyond physical",
        ),
        (
            lambda s: dict(l_m=[[0.06, -0.03, -0.03] + [0.0] * 9] * len(s.t_s)),
            "contradicts theta_rad/phi_rad",
        ),
        (
            lambda s: dict(
                t_s=[k * 0.01 for k in range(20001)],
                theta_rad=[[0.0] * 4] * 20001,
                phi_rad=[[0.0] * 4] * 20001,
                l_m=[[0.0] * 12] * 20001,
            ),
            "20001 samples",
        ),
        (
            lambda s: dict(
                t_s=[0.0, 500.0],
                theta_rad=[[0.0] * 4] * 2,
                phi_rad=[[0.0] * 4] * 2,
                l_m=[[0.0] * 12] * 2,
            ),
            "0..120 s",
        ),
        (lambda s: dict(settle_s=-1.0), "settle_s"),
    ],
)
def test_hostile_segments_are_refused_with_the_reason(mutate, match):
    base = make_segment(peak_phi_rad=0.0)
    seg = msgspec.structs.replace(base, **mutate(base))
    with pytest.raises(SegmentRefused, match=match):
        prepare(seg, robot=ROBOT, rig=RigConfig())


def test_stuck_loop_vents_within_100_ms_of_the_deadman_and_stays_latched():
    r = Rig(
        dataclasses.replace(
            RigConfig(), governor=dataclasses.replace(RigConfig().governor, deadman_s=0.05)
        )
    )
    r.player.start(prepare(make_segment(peak_phi_rad=1.5, duration_s=3.0), robot=ROBOT, rig=r.rig))
    r.run(1.0)
    assert max(r.emu.ao_volts) > 1.0
    cut = r.clock.t_s  # the control loop stops commanding here
    while r.clock.t_s - cut < 0.2:
        r.clock.advance(0.01)  # ... only the watchdog thread still runs
        r.player.watchdog()
        if max(r.emu.ao_volts) == 0.0:
            break
    assert max(r.emu.ao_volts) == 0.0 and r.clock.t_s - cut <= 0.1
    assert r.governor.latch_state.code == "deadman"
    r.run(0.5)  # the loop comes back: still vented, segment ended as a fault
    assert max(r.emu.ao_volts) == 0.0 and "fault" in r.kinds()
    assert r.emu.true_pressures_bar().max() < 0.15  # exhausting with tau 0.18 s
    with pytest.raises(SegmentRefused, match="deadman latched"):
        r.player.start(prepare(make_segment(), robot=ROBOT, rig=r.rig))
    assert r.player.reset().code == "deadman"
    play(r, make_segment(segment_id="after-reset"))
    assert r.kinds()[-1] == "segment_done"


def test_idle_never_trips_the_deadman():
    r = Rig()
    r.run(3.0)  # no segment: the loop commands 0 bar every tick
    assert r.governor.latch_state is None and max(r.emu.ao_volts) == 0.0


def run_with_fault(fault, *, seg=None, seconds=3.0, rig=None):
    r = Rig(rig)
    seg = seg or make_segment(peak_phi_rad=1.2, duration_s=4.0)
    r.player.start(prepare(seg, robot=ROBOT, rig=r.rig))
    r.run(1.0)
    assert r.governor.latch_state is None
    r.emu.inject(fault)
    r.run(seconds, until=lambda: r.governor.latch_state is not None)
    r.run(0.5)
    return r


def test_sensor_wire_break_is_seen_and_the_rig_vented():
    r = run_with_fault(E.WireBreak("ai0"), seconds=0.2)
    latch = r.governor.latch_state
    assert latch.code == "wire_break" and "ai0 (supply)" in latch.reason
    assert max(r.emu.ao_volts) == 0.0 and r.emu.true_pressures_bar().max() < 0.2
    fault = next(n for n in r.notices if n.kind == "fault")
    assert fault.segment is not None and fault.record.outcome == "fault"


def test_a_leak_at_a_held_pressure_is_detected():
    t = np.linspace(0, 4.0, 401)
    phi = np.clip(t / 0.5, 0, 1) * 1.0  # bend to 1 rad in 0.5 s, then hold
    base = make_segment(n=401, duration_s=4.0, peak_phi_rad=0.0)
    seg = msgspec.structs.replace(
        base,
        phi_rad=[[float(p)] * 4 for p in phi],
        l_m=[
            [-0.02 * float(p) * math.cos(2 * math.pi * j / 3) for _ in range(4) for j in range(3)]
            for p in phi
        ],
    )
    r = run_with_fault(E.Leak(channel=1, lpm_per_bar=4.0), seg=seg)
    assert r.governor.latch_state.code == "leak" and "steady" in r.governor.latch_state.reason
    assert max(r.emu.ao_volts) == 0.0


def test_an_upstream_leak_is_detected_while_idle():
    r = Rig()
    r.run(0.5)
    r.emu.inject(E.Leak(lpm=6.0))
    r.run(2.0, until=lambda: r.governor.latch_state is not None)
    assert r.governor.latch_state.code == "leak"
    assert "fault" in r.kinds()


def test_a_stuck_regulator_is_a_monitor_mismatch():
    r = run_with_fault(E.StuckRegulator(channel=4))
    latch = r.governor.latch_state
    assert latch.code == "monitor_mismatch" and "muscle 4" in latch.reason


def test_supply_loss_and_burst_latch():
    assert run_with_fault(E.SupplyLoss()).governor.latch_state.code == "monitor_mismatch"
    # a burst muscle empties its channel: the ITV monitor sees it first (0.5 s of mismatch);
    # without monitors the flow check does (above 90 L/min for burst_s = 1.5 s)
    burst = run_with_fault(E.Burst(channel=2))
    assert burst.governor.latch_state.code == "monitor_mismatch" and max(burst.emu.ao_volts) == 0
    blind = dataclasses.replace(
        RigConfig(), channels=dataclasses.replace(RigConfig().channels, monitors_wired=False)
    )
    assert run_with_fault(E.Burst(channel=2), rig=blind).governor.latch_state.code == "burst"


def test_an_ao_write_error_latches_daq_and_vents():
    r = run_with_fault(E.AoWriteError(daq_code=-200561, count=1), seconds=0.1)
    assert r.governor.latch_state.code == "daq" and "-200561" in r.governor.latch_state.reason
    assert max(r.emu.ao_volts) == 0.0


def test_stop_returns_to_zero_at_the_slew_limit():
    r = Rig()
    r.player.start(prepare(make_segment(peak_phi_rad=1.5, duration_s=3.0), robot=ROBOT, rig=r.rig))
    r.run(1.4)
    r.player.stop("operator")
    assert r.kinds()[-1] == "stopped" and r.notices[-1].segment.segment_id == "s-0"
    r.run(0.2)
    assert max(r.emu.ao_volts) == 0.0 and r.governor.latch_state is None


def test_the_emulators_plant_is_the_shared_pneumatic_model():
    """A 1 bar step on every channel: the emulated muscles follow PneumaticPlant.run exactly."""
    from executor.robot.pneumatic import PneumaticPlant

    r = Rig()
    r.emu.write_volts([1.0 / 0.9] * 12)  # 1 bar set points
    t0 = r.clock()
    seen = []
    for _ in range(300):
        r.clock.advance(0.001)
        p = r.emu.true_pressures_bar()
        seen.append((round(r.emu._t_sim / 0.001), p))  # the plant's own step count
    assert r.clock() - t0 == pytest.approx(0.3)
    plant = PneumaticPlant.build(ROBOT, PneumaticConfig(), r.rig.muscle)
    trace = plant.run(np.ones((302, 12)), dt_s=0.001)
    assert seen[-1][0] >= 299
    for k, p in seen:
        assert np.allclose(p, trace.muscle_bar[k], atol=1e-9)
    seen = [p for _, p in seen]
    assert 0.5 < seen[-1][0] < 1.0  # ITV lag + tube low-pass: not there yet after 0.3 s
