"""What a newcomer hit (issue 17, points 1-10), one test (or a few) per point.

Each test was written against the code before the fix and failed there; the point's number
is in the test's name. The whole help and doc contract is in tests/test_cli_contract.py.
"""

from __future__ import annotations

import io
import json
import re
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from executor.motion.config import GaitConfig
from executor.robot.model import RobotModel
from executor.run.config import ExecutorConfig
from executor.run.log import RunLog
from executor.run.runner import RunConfig, Runner
from executor.service.serve import Service
from executor.wire import protocol as P
from lattice_planner.cli.dispatch import build_parser, main
from lattice_planner.grid import OccupancyGrid
from lattice_planner.lattice import Lattice, State
from lattice_planner.plan import Goal
from lattice_planner.pose import Pose
from lattice_planner.search.planner import Planner
from support.fake_backend import FakeBackend, FakeBehaviour
from support.memory_service import AliveFake, MemoryLink

REPO = Path(__file__).resolve().parents[1]
ROS_MAP = REPO / "benchmarks" / "ros_maps" / "tb3_sandbox.yaml"


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    """``tumble ARGV`` in this process: (exit code, stdout, stderr); usage errors included."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


# --------------------------------------------------------------------------- 1. documented flags


def test_p1_demo_takes_a_start_so_a_shipped_ros_map_can_be_used(tmp_path, capsys):
    runs = tmp_path / "runs"
    code, out, err = run_cli(
        [
            "demo",
            "--map",
            str(ROS_MAP),
            "--start",
            "-1.5,0.5",
            "--goal",
            "1.9,-0.5",
            "--check",
            "--runs-dir",
            str(runs),
        ],
        capsys,
    )
    assert code == 0, err
    assert "tb3_sandbox" in out and "moves" in out
    assert not runs.exists()  # --check starts nothing and writes nothing


def test_p1_a_blocked_start_names_a_flag_the_command_has(tmp_path, capsys):
    code, _, err = run_cli(
        ["demo", "--start", "0.1,0.1", "--check", "--runs-dir", str(tmp_path / "runs")], capsys
    )
    assert code == 3, err
    assert "--start" in err
    assert "--start" in build_parser()._subparsers._group_actions[0].choices["demo"].format_help()


# --------------------------------------------------------------------------- 2. demo start-up


@pytest.mark.timeout(30)
def test_p2_demo_refuses_a_bad_port_at_once(tmp_path, capsys):
    t0 = time.monotonic()
    code, _, err = run_cli(["demo", "--port", "99999", "--runs-dir", str(tmp_path / "r")], capsys)
    assert code == 2 and "--port" in err and "usage: tumble demo" in err
    assert time.monotonic() - t0 < 5.0
    assert not (tmp_path / "r").exists()


@pytest.mark.timeout(30)
def test_p2_a_goal_off_the_map_is_refused_before_anything_starts(tmp_path, capsys):
    t0 = time.monotonic()
    code, _, err = run_cli(["demo", "--goal", "50,50", "--runs-dir", str(tmp_path / "r")], capsys)
    assert code == 3 and "off the map" in err, err
    assert time.monotonic() - t0 < 10.0
    assert not (tmp_path / "r").exists()


@pytest.mark.timeout(40)
def test_p2_a_child_that_dies_is_noticed_at_once_and_no_run_folder_is_left(
    tmp_path, capsys, monkeypatch
):
    from executor.cli import demo

    real = demo.child_argv

    def broken(role, *args, **kwargs):
        argv = real(role, *args, **kwargs)
        return argv + ["--no-such-flag"] if role == "serve" else argv

    monkeypatch.setattr(demo, "child_argv", broken)
    t0 = time.monotonic()
    code, out, err = run_cli(["demo", "--runs-dir", str(tmp_path / "runs")], capsys)
    took = time.monotonic() - t0
    assert code == 4, out + err
    assert "tumble serve" in err and "exited with code 2" in err and "--no-such-flag" in err
    assert took < 15.0, f"took {took:.1f} s to notice"
    assert not list((tmp_path / "runs").glob("*")) if (tmp_path / "runs").exists() else True


# --------------------------------------------------------------------------- 3. stuck after cancel


@pytest.mark.parametrize("fraction", [0.2, 0.3])
def test_p3_a_stop_mid_tumble_leaves_the_sim_robot_standing(fraction):
    """Holding the bends froze the robot on one tip at 20-30 % of a tumble; relaxed it stands."""
    from executor.motion.config import load_gait
    from executor.motion.segments import build_segment
    from executor.robot.file import load_robot
    from executor.run.config import load_executor_config
    from executor.run.observe import observe_state
    from executor.world.bridge import planner_config
    from lattice_planner.lattice import STANDARD_LIMBS, Tumble
    from sim_backend.model import load_sim_config
    from sim_backend.pybullet_world import BulletWorld
    from sim_backend.service import SimService

    robot, sim, lattice = load_robot(), load_sim_config(), planner_config().lattice
    start = State(0, 0, 0, STANDARD_LIMBS)
    world = BulletWorld(robot=robot, sim=sim)
    try:
        world.spawn(limbs=start.limbs, tips_xy=lattice.vertices(start.cell))
        out: list = []
        svc = SimService(world=world, robot_name="r1", publish=lambda k, m: out.append((k, m)))
        seg = build_segment(
            run_id="t",
            index=0,
            start=start,
            move=Tumble(0),
            lattice=lattice,
            robot=robot,
            gait=load_gait(),
        )
        svc.handle("segment", P.encode(seg))
        t_stop = world.t_s + fraction * (seg.t_s[-1] + seg.settle_s)
        while svc.player.busy and world.t_s < t_stop:
            svc.play_step()
        svc.handle("stop", P.Stop(reason="cancelled"))
        stopped = [m for k, m in out if k.endswith("/event") and m.kind == "stopped"]
        assert stopped and stopped[-1].state.moving  # still settling into the rest pose
        t0 = world.t_s
        while svc.settling and world.t_s - t0 < 8.0:  # what the run loop does after a stop
            svc.play_step()
        state = svc.state()
        assert not state.moving and world.t_s - t0 < 5.0
        obs = observe_state(state, lattice=lattice, config=load_executor_config())
        assert obs.status == "ok", obs.reason
    finally:
        world.close()


# --------------------------------------------------------------- a Service on in-memory ports


LAT = Lattice()
START = State.of(0, 0, 0, 1, 2, 3, 0)


def open_grid() -> OccupancyGrid:
    return OccupancyGrid(
        occ=np.zeros((40, 40), dtype=np.int8),
        terrain=np.zeros((40, 40), dtype=np.int8),
        resolution_m=0.1,
        origin_x_m=-2.0,
        origin_y_m=-2.0,
    )


def memory_service(
    runs_dir: Path, backend: AliveFake, *, start: State = START, executor=None, **kw
) -> tuple:
    link = MemoryLink()
    service = Service(
        link=link,  # type: ignore[arg-type]
        planner=Planner(open_grid(), lattice=LAT),
        lattice=LAT,
        backend=backend,
        robot=RobotModel(),
        gait=GaitConfig(),
        executor=executor or ExecutorConfig(execute_margin_s=0.1, execute_grace_s=0.3),
        start=start,
        runs_dir=runs_dir,
        **kw,
    )
    service.start()
    return service, link


def send_goal(link: MemoryLink, service: Service, xy, *, wait: bool = True):
    request = P.encode(P.GoalRequest(x_m=xy[0], y_m=xy[1], moves=["tumble"], frequency_hz=5.0))
    reply = link.handlers[link.keys.goal](request)
    if not getattr(reply, "answer", reply).ok:
        return reply
    n = len(service.results)
    reply.then()
    deadline = time.monotonic() + 60.0
    while wait and len(service.results) == n and time.monotonic() < deadline:
        time.sleep(0.02)
    return reply.answer


FALLEN = P.RobotState(
    backend="sim",
    t_s=1.0,
    tips_m=[[0.0, 0.0, 0.0], [0.4, 0.0, 0.0], [0.2, 0.3, 0.1], [0.2, 0.1, 0.3]],
    contacts=[True, True, False, False],
)


class FallenUntilRighted(AliveFake):
    """Reports a fallen robot until it plays a righting manoeuvre (then stands in its cell)."""

    def execute(self, segment, *, timeout_s, cancel):
        out = super().execute(segment, timeout_s=timeout_s, cancel=cancel)
        if segment.move.get("type") == "righting":
            self.report = None
        return out


def test_p3_a_fallen_robot_is_righted_by_the_next_goal(tmp_path):
    backend = FallenUntilRighted(lattice=LAT, start=START, report=FALLEN)
    service, link = memory_service(tmp_path, backend)
    reply = send_goal(link, service, (0.9, 0.3))
    assert reply.ok
    result = service.results[-1]
    assert result.outcome == "reached", result
    assert backend.segments[0].move == {"type": "righting", "manoeuvre": "relax"}


def test_p3_a_fallen_robots_refusal_says_what_to_do_when_righting_is_off(tmp_path):
    backend = AliveFake(lattice=LAT, start=START, report=FALLEN)
    off = ExecutorConfig(execute_margin_s=0.1, execute_grace_s=0.3, max_rightings=0)
    service, link = memory_service(tmp_path, backend, executor=off)
    reply = send_goal(link, service, (0.9, 0.3))
    assert not reply.ok and reply.error.code == "fallen"
    text = reply.error.message
    assert "stand" in text and "tumble sim" in text and "send the goal again" in text


# --------------------------------------------------------------- 4. a restarted serve forgets


def test_p4_a_restarted_serve_keeps_the_last_state_of_a_blind_robot(tmp_path):
    first, link = memory_service(tmp_path, AliveFake(lattice=LAT, start=START, blind=True))
    assert send_goal(link, first, (0.9, 0.3)).ok
    reached = first.results[-1].final_state
    assert reached != START
    first.close()
    again, _ = memory_service(tmp_path, AliveFake(lattice=LAT, start=START, blind=True))
    assert again.current_state() == (reached, "remembered")
    again.close()


def test_p4_after_an_interrupted_run_a_blind_robot_is_not_moved_until_a_start_is_given(
    tmp_path,
):
    log = RunLog(tmp_path / "r1-20260101T000000-abcdef.jsonl", run_id="r1-20260101T000000-abcdef")
    log.event("service", robot="r1", backend="hw", start_source="planned")
    log.event("status", move_index=2, moves_total=6, state=[1, 0, 0, 2, 3, 1, 0])
    log.close()  # no "end": serve was killed mid-run
    service, link = memory_service(tmp_path, AliveFake(lattice=LAT, start=START, blind=True))
    reply = send_goal(link, service, (0.9, 0.3))
    assert not reply.ok and reply.error.code == "unknown_state", reply
    assert "--start" in reply.error.message
    service.close()
    given, link = memory_service(
        tmp_path, AliveFake(lattice=LAT, start=START, blind=True), start_given=True
    )
    assert send_goal(link, given, (0.9, 0.3)).ok
    given.close()


# --------------------------------------------------------------------------- 5. formats


def parse(argv: list[str]):
    from lattice_planner.cli.dispatch import normalise_argv

    return build_parser().parse_args(normalise_argv(argv))


def test_p5_one_spelling_for_positions_maps_and_the_robot_file():
    args = parse(["plan", "--map", "default", "--goal", "2.0,0.7", "--robot-file", "r.toml"])
    assert args.map == "default" and args.goal == (2.0, 0.7) and args.robot_file == "r.toml"
    assert parse(["plan", "default", "--config", "r.toml"]).robot_file == "r.toml"  # aliases
    g = parse(["goal", "--goal", "3.0,1.2", "--wait"])
    assert (g.x, g.y) == (3.0, 1.2) and g.wait is True
    assert (lambda a: (a.x, a.y))(parse(["goal", "3.0", "1.2"])) == (3.0, 1.2)
    assert (lambda a: (a.x, a.y))(parse(["goal", "3.0,1.2"])) == (3.0, 1.2)
    assert parse(["sim", "--serve-wait", "5"]).serve_wait == 5.0
    assert parse(["sim", "--wait", "5"]).serve_wait == 5.0  # the old spelling
    assert parse(["demo", "--run-timeout", "100"]).run_timeout == 100.0


def test_p5_psi_is_in_degrees_unless_it_says_rad(capsys):
    code, out, _ = run_cli(["plan", "--goal", "2.0,0.7", "--psi", "30"], capsys)
    assert code == 0
    assert json.loads(out)["lattice"]["psi"] == pytest.approx(np.radians(30.0))
    code, out, _ = run_cli(["plan", "--goal", "2.0,0.7", "--psi-rad", "0.1"], capsys)
    assert code == 0 and json.loads(out)["lattice"]["psi"] == pytest.approx(0.1)


# --------------------------------------------------------------------------- 6. errors


def test_p6_an_unknown_flag_is_reported_in_the_subcommands_usage_with_a_hint(capsys):
    code, _, err = run_cli(["plan", "--up-limb", "2"], capsys)
    assert code == 2
    assert err.startswith("usage: tumble plan") and "did you mean --goal-up?" in err
    code, _, err = run_cli(["plan", "--objective", "enrgy"], capsys)
    assert code == 2 and "usage: tumble plan" in err and "did you mean energy?" in err
    code, _, err = run_cli(["plam"], capsys)
    assert code == 2 and "did you mean plan?" in err


def test_p6_negative_goals_parse_after_a_double_dash():
    args = parse(["goal", "--", "-1", "-1"])
    assert (args.x, args.y) == (-1.0, -1.0)
    assert (lambda a: (a.x, a.y))(parse(["goal", "-1,-1.5"])) == (-1.0, -1.5)


# --------------------------------------------------------------------------- 7. figures


def test_p7_replans_count_plans_that_changed_and_the_figures_name_their_bases():
    start = START
    clean = FakeBackend(lattice=LAT, start=start, name="sim")
    result = Runner(
        planner=Planner(open_grid(), lattice=LAT),
        backend=clean,
        robot=RobotModel(),
        gait=GaitConfig(),
        config=RunConfig(moves=("tumble",), frequency_hz=5.0),
    ).run(start, Goal(0.9, 0.3), run_id="t")
    assert result.outcome == "reached" and result.moves_done >= 3
    assert result.replans == 0  # every plan was the rest of the one before
    assert result.energy_source == "model" and result.time_base == "sim"
    measured = FakeBackend(
        lattice=LAT, start=start, name="hw", behaviour=FakeBehaviour(energy_j_per_move=7.0)
    )
    result = Runner(
        planner=Planner(open_grid(), lattice=LAT),
        backend=measured,
        robot=RobotModel(),
        gait=GaitConfig(),
        config=RunConfig(moves=("tumble",), frequency_hz=5.0),
    ).run(start, Goal(0.9, 0.3), run_id="t")
    assert result.energy_source == "backend" and result.time_base == "wall"
    assert result.energy_j == pytest.approx(7.0 * result.moves_done)


def test_p7_the_clients_result_line_names_time_base_and_energy_source():
    from executor.service.client import result_line

    line = result_line(
        P.Result(
            run_id="r",
            outcome="reached",
            energy_j=830.0,
            time_s=99.2,
            moves_done=54,
            moves_planned=51,
            replans=3,
            time_base="sim",
            energy_source="model",
            final_pose=P.PoseMsg(x_m=9.2, y_m=5.2, heading_deg=30.0, up_limb=0),
        )
    )
    assert "99.2 s sim time" in line and "830 J (model)" in line and "3 replans" in line


# --------------------------------------------------------------------------- 8. poses


def test_p8_user_facing_output_gives_poses_not_lattice_tuples():
    from executor.service.client import Progress, result_line

    status = P.Status(
        run_id="r1-x",
        move_index=2,
        moves_total=4,
        state=[0, 1, 1, 1, 2, 3, 0],
        xy_m=[1.0, 2.0],
        pose=P.PoseMsg(x_m=1.0, y_m=2.0, heading_deg=-90.0, up_limb=0),
    )
    out = io.StringIO()
    Progress(out, bar=False).status(status)
    text = out.getvalue()
    assert "x 1.00 m, y 2.00 m, heading -90 deg, up limb 0 (head)" in text
    assert "[0, 1, 1" not in text
    line = result_line(
        P.Result(
            run_id="r",
            outcome="reached",
            final_state=[5, 3, 0, 1, 0, 2, 3],
            final_pose=P.PoseMsg(x_m=2.4, y_m=1.3, heading_deg=150.0, up_limb=3),
        )
    )
    assert "heading 150 deg" in line and "up limb 3 (left)" in line and "[5, 3" not in line


def test_p8_goal_json_has_named_fields(monkeypatch, capsys):
    from executor.service import client

    result = P.Result(
        run_id="r",
        outcome="reached",
        final_state=[5, 3, 0, 1, 0, 2, 3],
        final_pose=P.PoseMsg(x_m=2.4, y_m=1.3, heading_deg=150.0, up_limb=3),
    )
    doc = client.result_json(result)
    assert doc["final_state"] == {
        "cell": [5, 3, 0],
        "limbs": [1, 0, 2, 3],
        "x_m": 2.4,
        "y_m": 1.3,
        "heading_deg": 150.0,
        "up_limb": 3,
    }


def test_p8_the_sim_banner_gives_the_start_pose():
    from executor.world.bridge import world_from_map
    from sim_backend.cli import banner

    spec = world_from_map("default")
    text = banner("r1", spec)
    assert re.search(r"at x \d+\.\d\d m, y \d+\.\d\d m, heading -?\d+ deg, up limb \d \(", text)
    assert str(spec.spawn_state) not in text


# --------------------------------------------------------------------------- 9. a map, looked at


def test_p9_map_info_says_what_was_read(capsys):
    code, out, err = run_cli(["map", "info", "default"], capsys)
    assert code == 0, err
    for text in (
        "200 x 120 px at 0.05 m",
        "bounds x 0 .. 10 m, y 0 .. 6 m",
        "free",
        "occupied",
        "unknown",
        "free lattice cells",
        "start " + Pose.of(State(*LAT.cell_at(0.7, 0.7), (1, 2, 3, 0)), LAT).text(),
    ):
        assert text in out, (text, out)


def test_p9_map_pictures_have_metre_axes_a_scale_bar_and_a_legend(tmp_path, capsys):
    png = tmp_path / "map.png"
    code, _, err = run_cli(["map", "info", "default", "--png", str(png)], capsys)
    assert code == 0, err
    from PIL import Image

    from lattice_planner.render import read_figure_notes

    notes = read_figure_notes(png)
    assert notes["x_axis_m"] == [0.0, 10.0] and notes["y_axis_m"] == [0.0, 6.0]
    assert notes["scale_bar_m"] > 0
    assert {"free", "occupied", "blocked cell", "natural terrain", "start"} <= set(notes["legend"])
    plan_png = tmp_path / "plan.png"
    code, _, err = run_cli(["plan", "--goal", "2.0,0.7", "--png", str(plan_png)], capsys)
    assert code == 0, err
    legend = set(read_figure_notes(plan_png)["legend"])
    assert {"start", "goal", "path", "up limb 0 (head)", "up limb 3 (left)"} <= legend
    assert Image.open(plan_png).size[0] > 1000


# --------------------------------------------------------------------------- 10. help gaps


def test_p10_version(capsys):
    code, out, _ = run_cli(["--version"], capsys)
    assert code == 0 and out.startswith("tumble ") and out.strip().split()[-1][0].isdigit()


def test_p10_pybullet_prints_nothing_on_start():
    import subprocess

    done = subprocess.run(
        [
            sys.executable,
            "-c",
            "from sim_backend.model import load_models\n"
            "from sim_backend.pybullet_world import BulletWorld\n"
            "robot, sim = load_models(None)\n"
            "BulletWorld(robot=robot, sim=sim).close()\n",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    assert "argv[0]" not in done.stdout + done.stderr
    assert "build time" not in done.stdout + done.stderr


def test_p10_serve_says_where_it_listens_and_refuses_a_second_serve_for_the_robot(
    new_endpoint, capsys, tmp_path
):
    import threading

    from executor.service.app import ServeOptions, serve

    a, b, c = new_endpoint(), new_endpoint(), new_endpoint()
    runs = str(tmp_path / "runs")
    stops = [threading.Event(), threading.Event()]
    threads = [
        threading.Thread(
            target=serve,
            args=(ServeOptions(listen=(a,), runs_dir=runs),),
            kwargs={"stop": stops[0]},
        ),
        threading.Thread(
            target=serve,
            args=(ServeOptions(robot="r2", listen=(b,), connect=(a,), runs_dir=runs),),
            kwargs={"stop": stops[1]},
        ),
    ]
    try:
        threads[0].start()
        time.sleep(1.5)
        threads[1].start()
        time.sleep(1.5)
        again = threading.Event()
        again.set()
        code = serve(ServeOptions(listen=(c,), connect=(a,), runs_dir=runs), stop=again)
        out = capsys.readouterr()
        assert code == 2, out
        assert "another tumble serve for robot r1" in out.err
        assert f"robot r1: listening on {a}" in out.out
        assert f"robot r2: listening on {b}, connected to {a}" in out.out
    finally:
        for stop, thread in zip(stops, threads, strict=True):
            stop.set()
            thread.join(10)
