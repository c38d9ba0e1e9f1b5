"""Moves -> protocol.Segment, plans -> segment lists, and ``tumble segments``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from executor.cli.segments import run as cli_run
from executor.motion.config import GaitConfig
from executor.motion.gait import bend_vectors_to_angles, tumble_samples
from executor.motion.remap import tumble_assignment
from executor.motion.segments import (
    build_segment,
    build_trim_segment,
    plan_segments,
    segment_arrays,
    segment_tips,
    timeout_for,
)
from executor.robot.kinematics import muscle_lengths, pressures_for_bend
from executor.robot.model import RobotModel
from executor.wire import protocol
from lattice_planner.errors import BadInput
from lattice_planner.lattice import ORIENTATIONS, Crawl, Lattice, Pivot, State, Tumble, apply
from lattice_planner.plan import Plan

R = RobotModel()
G = GaitConfig()
LAT = Lattice()
START = State.of(0, 0, 0, 1, 2, 3, 0)


def _plan(moves, start=START) -> Plan:
    states = [start]
    for m in moves:
        states.append(apply(states[-1], m))
    return Plan(
        lattice=LAT,
        objective="energy",
        states=tuple(states),
        moves=tuple(moves),
        energy_j=100.0 * len(moves),
        time_s=2.0 * len(moves),
    )


@pytest.mark.parametrize(
    "move", [Tumble(0), Tumble(2), Pivot(1), Pivot(-1), Crawl((1, 0, 0)), Crawl((0, 1, 0))]
)
def test_segment_contents(move):
    seg = build_segment(
        run_id="run-1", index=3, start=START, move=move, lattice=LAT, robot=R, gait=G
    )
    assert isinstance(seg, protocol.Segment)
    assert seg.kind == move.type and seg.move == move.to_json() and seg.index == 3
    assert seg.start_state == list(START.as_tuple()) and seg.end_state == list(
        apply(START, move).as_tuple()
    )
    t, theta, phi, lengths = segment_arrays(seg)
    assert np.max(np.diff(t)) <= 0.01 + 1e-12  # >= 100 Hz
    assert theta.shape == phi.shape == (len(t), 4) and lengths.shape == (len(t), 12)
    assert np.all(phi[0] == 0.0) and np.all(phi[-1] == 0.0)
    np.testing.assert_allclose(
        lengths, muscle_lengths(theta, phi, radius_m=R.limb_radius_m).reshape(-1, 12)
    )
    np.testing.assert_allclose(lengths.reshape(-1, 4, 3).sum(axis=-1), 0.0, atol=1e-15)
    assert pressures_for_bend(theta, phi, robot=R).max() <= R.pressure_ceiling_bar
    tips = segment_tips(seg, robot=R)
    assert np.linalg.norm(np.diff(tips, axis=0), axis=-1).max() < 0.015  # no steps at 200 Hz
    # survives the wire
    back = protocol.decode(protocol.encode(seg), protocol.Segment)
    assert back == seg


def test_limb_commands_are_role_profiles_plus_gamma():
    start = State.of(4, -3, 1, 3, 2, 0, 1)
    seg = build_segment(
        run_id="r",
        index=0,
        start=start,
        move=Tumble(1),
        lattice=LAT,
        robot=R,
        gait=G,
        frequency_hz=0.6,
    )
    a = tumble_assignment(start, 1, LAT)
    assert seg.roles == list(a.roles) and seg.gamma_rad == pytest.approx(list(a.gamma_rad))
    samples = tumble_samples(G.tumble, frequency_hz=0.6)
    _, theta, phi, _ = segment_arrays(seg)
    for limb, role in enumerate(seg.roles):
        th, ph = bend_vectors_to_angles(samples.bend[role])
        np.testing.assert_allclose(phi[:, limb], ph)
        np.testing.assert_allclose(theta[:, limb], th + a.gamma_rad[limb])
    assert seg.frequency_hz == pytest.approx(0.6) and seg.duration_s == pytest.approx(1 / 0.6)
    assert seg.settle_s == G.tumble.settle_s
    assert timeout_for(seg, margin_s=1.0) == pytest.approx(1 / 0.6 + G.tumble.settle_s + 1.0)


def test_every_orientation_builds():
    for limbs in ORIENTATIONS:
        for p in (0, 1):
            for k in range(3):
                seg = build_segment(
                    run_id="r",
                    index=0,
                    start=State(0, 0, p, limbs),
                    move=Tumble(k),
                    lattice=LAT,
                    robot=R,
                    gait=G,
                )
                assert sorted(seg.roles) == ["head", "left", "right", "tail"]


def test_plan_segments_chain_the_plan():
    plan = _plan([Tumble(0), Tumble(1), Pivot(-1), Crawl((0, 1, 0)), Tumble(0)])
    segs = plan_segments(plan, robot=R, gait=G, run_id="p")
    assert [s.index for s in segs] == list(range(5))
    assert len({s.segment_id for s in segs}) == 5
    for i, s in enumerate(segs):
        assert s.start_state == list(plan.states[i].as_tuple())
        assert s.end_state == list(plan.states[i + 1].as_tuple())
    slow = plan_segments(plan, robot=R, gait=G, run_id="p", frequency_hz=0.5)
    assert slow[0].duration_s == pytest.approx(2.0) and slow[2].duration_s == pytest.approx(
        G.pivot.cycles * 2.0
    )


def test_trim_segment_keeps_the_state():
    seg = build_trim_segment(
        run_id="r", index=7, state=START, angle_rad=-0.3, lattice=LAT, robot=R, gait=G
    )
    assert seg.kind == "pivot" and seg.move == {"type": "trim", "angle_rad": -0.3}
    assert seg.start_state == seg.end_state
    assert seg.roles[START.up] == "up"


def test_bad_arguments():
    with pytest.raises(BadInput, match="run_id"):
        build_segment(run_id="", index=0, start=START, move=Tumble(0), lattice=LAT, robot=R, gait=G)
    with pytest.raises(BadInput, match="frequency"):
        build_segment(
            run_id="r",
            index=0,
            start=START,
            move=Tumble(0),
            lattice=LAT,
            robot=R,
            gait=G,
            frequency_hz=12.0,
        )
    with pytest.raises(BadInput, match="lattice vector"):
        build_segment(
            run_id="r", index=0, start=START, move=Crawl((2, 0, 0)), lattice=LAT, robot=R, gait=G
        )


def _args(plan, **kw):
    import argparse

    return argparse.Namespace(
        plan=str(plan),
        frequency=kw.get("frequency"),
        out=kw.get("out"),
        robot_file=kw.get("robot_file"),
        run_id=kw.get("run_id"),
    )


def test_cli_writes_the_segments(tmp_path, capsys):
    plan_file = tmp_path / "walk.json"
    plan_file.write_text(json.dumps(_plan([Tumble(0), Pivot(1)]).to_json()))
    out = tmp_path / "segs.json"
    assert cli_run(_args(plan_file, out=str(out), frequency=0.9)) == 0
    segs = json.loads(out.read_text())
    assert [s["kind"] for s in segs] == ["tumble", "pivot"] and segs[0]["run_id"] == "walk"
    assert segs[0]["frequency_hz"] == pytest.approx(0.9)
    assert cli_run(_args(plan_file)) == 0
    assert json.loads(capsys.readouterr().out)[1]["segment_id"] == "walk-0001"


@pytest.mark.parametrize(
    "content, match",
    [
        ("{not json", "not JSON"),
        ("[1, 2]", "JSON object"),
        (
            '{"error": {"code": "unreachable", "message": "walled in"}}',
            "planner error (unreachable",
        ),
        (
            '{"lattice": {"side": 0.44}, "states": [{"cell": [0, 0, 0], "limbs": [1, 2, 3, 0]}], '
            '"moves": [{"type": "tumble", "edge": 0}]}',
            "one more state",
        ),
        (
            '{"lattice": {"side": 0.44}, '
            '"states": [{"cell": [0, 0, 0], "limbs": [2, 1, 3, 0]}], "moves": []}',
            "chirality",
        ),
    ],
)
def test_cli_bad_plan_exits_2_with_one_line(tmp_path, capsys, content, match):
    bad = tmp_path / "bad.json"
    bad.write_text(content)
    assert cli_run(_args(bad)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err and str(bad) in err


def test_cli_missing_files(tmp_path, capsys):
    assert cli_run(_args(tmp_path / "none.json")) == 2
    assert "not found" in capsys.readouterr().err
    plan_file = tmp_path / "p.json"
    plan_file.write_text(json.dumps(_plan([Tumble(0)]).to_json()))
    assert cli_run(_args(plan_file, robot_file=str(tmp_path / "robot.toml"))) == 2
    assert "robot file not found" in capsys.readouterr().err
    bad_robot = tmp_path / "r.toml"
    bad_robot.write_text("[gait.tumble]\nrate_hz = 20.0\n")
    assert cli_run(_args(plan_file, robot_file=str(bad_robot))) == 2
    assert "gait.tumble.rate_hz" in capsys.readouterr().err
