"""``tumble demo`` end to end: serve + sim as child processes, a short goal, the run folder."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from executor.cli.demo import pick_port
from executor.viz import paths as P

REPO = Path(__file__).resolve().parents[1]
SHORT_GOAL = "1.6,0.7"  # a few tumbles east of the default room's start


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def demo(tmp_path: Path, *extra: str, port: int, sigint_ignored: bool = False) -> subprocess.Popen:
    """The demo as a child; ``sigint_ignored`` starts it as a script without job control would
    (a CI runner, ``cmd &``): with SIGINT ignored, which exec keeps."""
    env = dict(os.environ, PYTHONUNBUFFERED="1", RERUN_STRICT="1")
    env.pop("DISPLAY", None)
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "lattice_planner.cli.dispatch",
            "demo",
            "--runs-dir",
            str(tmp_path / "runs"),
            "--port",
            str(port),
            *extra,
        ],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        preexec_fn=ignore_sigint if sigint_ignored else None,
    )


def processes_with(text: str) -> list[int]:
    """pids whose command line mentions ``text`` (the demo's unique port)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmd = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if text in cmd and str(os.getpid()) != entry.name:
                found.append(int(entry.name))
    return found


def rows(path: Path) -> dict[str, int]:
    out: dict[str, int] = {}
    for chunk in RrdReader(str(path)).stream().collect().stream():
        if not chunk.is_static:
            out[chunk.entity_path] = out.get(chunk.entity_path, 0) + chunk.num_rows
    return out


@pytest.mark.timeout(150)
def test_demo_runs_a_short_goal_and_writes_the_run_folder(tmp_path):
    port = free_port()
    proc = demo(tmp_path, "--goal", SHORT_GOAL, "--timeout", "100", port=port)
    out, _ = proc.communicate(timeout=140)
    report_path = next((tmp_path / "runs").glob("*/report.json"), None)
    assert report_path is not None, out
    outcome = json.loads(report_path.read_text())["outcome"]
    # reached, or failed with a reason the executor gave (a starved sim on a loaded machine):
    # a Result came back
    assert (proc.returncode, outcome) in ((0, "reached"), (1, "failed")), out
    (folder,) = (tmp_path / "runs").iterdir()
    names = {p.name for p in folder.iterdir()}
    assert {
        "plan.json",
        "run.jsonl",
        "wire.jsonl",
        "run.rrd",
        "report.md",
        "report.json",
        "serve.log",
        "sim.log",
    } <= names
    plan = json.loads((folder / "plan.json").read_text())
    assert plan["states"] and len(plan["moves"]) == len(plan["states"]) - 1
    events = [json.loads(line)["event"] for line in (folder / "run.jsonl").read_text().splitlines()]
    assert events[-1] == "end" and "segment" in events
    report = json.loads((folder / "report.json").read_text())
    if outcome == "reached":
        assert report["moves_done"] >= len(plan["moves"]) and not report["reason"]
    else:
        assert report["reason"], report
    assert report["landing_error_m"]["moves"] == report["moves_done"] > 0
    # the sim's own eq. 9 energy (the pneumatic model), not "-"; the run's total is the backend's
    assert report["backend_energy_j"] > 0.0
    assert report["backend_energy_convention"] == "supply_gauge_anr"
    assert report["energy_j"] == pytest.approx(report["backend_energy_j"], rel=0.05)
    assert f"tumble demo: {outcome}" in out and f"tumble view {folder}" in out and "moves" in out
    counts = rows(folder / "run.rrd")
    assert counts["/" + P.WORLD_PATH] == 1 and counts["/" + P.SERIES_THETA] > 0
    assert counts["/" + P.WORLD_LIMBS] == counts["/" + P.WORLD_TIPS] > 10
    assert counts["/" + P.SERIES_GAMMA] >= report["moves_done"]
    assert not processes_with(f"127.0.0.1:{port}"), "a child of the demo outlived it"


@pytest.mark.timeout(60)
def test_demo_cleans_up_its_children_on_ctrl_c(tmp_path):
    port = free_port()
    # started with SIGINT ignored, as CI starts it: the demo must take the signal back
    proc = demo(tmp_path, "--timeout", "100", port=port, sigint_ignored=True)
    deadline = time.monotonic() + 40
    while time.monotonic() < deadline:
        logs = list((tmp_path / "runs").glob("*/sim.log"))
        if logs and "tumble sim: robot" in logs[0].read_text(errors="replace"):
            break
        time.sleep(0.2)
    else:
        proc.kill()
        pytest.fail("the sim did not come up: " + proc.communicate()[0])
    assert processes_with(f"127.0.0.1:{port}")
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 130, out
    assert "interrupted" in out
    assert not processes_with(f"127.0.0.1:{port}"), "a child of the demo outlived it"


def test_demo_rejects_a_missing_map_before_starting_anything(tmp_path, capsys):
    from lattice_planner.cli.dispatch import main

    assert (
        main(["demo", "--map", str(tmp_path / "nope.yaml"), "--runs-dir", str(tmp_path / "runs")])
        == 2
    )
    assert "nope.yaml" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()


def test_pick_port_prefers_7447_style_default_but_avoids_a_busy_one():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        taken = busy.getsockname()[1]
        assert pick_port(taken) != taken
    free = free_port()
    assert pick_port(free) == free
