"""The experiments framework (executor.experiments): real worker processes, real files.

A tiny probe experiment (tests/support/experiment_probe.py: a damped oscillator per trial, one
trial of each cell raising) runs through the real process pool and the real report writer, and
through ``tumble experiment`` itself; bad names and bad numbers are clear errors.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import pytest

from executor.experiments import registry
from executor.experiments.backends import BackendMissing, open_backend
from executor.experiments.base import ERROR_KEY, seeded
from executor.experiments.report import REPORT
from executor.experiments.runner import run_trials
from lattice_planner.cli.dispatch import main
from support import experiment_probe as probe


@pytest.fixture
def with_probe(monkeypatch):
    monkeypatch.setitem(registry.EXPERIMENTS, "probe", "support.experiment_probe:EXPERIMENT")


def test_trials_run_in_worker_processes_in_order_and_a_raising_trial_is_a_failed_result(
    tmp_path, monkeypatch
):
    monkeypatch.setenv("TUMBLE_PROBE_RENDEZVOUS", str(tmp_path))
    trials = seeded(probe.plan(trials=3), 11)
    stream = io.StringIO()
    results = run_trials(probe.EXPERIMENT, trials, workers=2, stream=stream)
    assert len(results) == len(trials)
    for t, r in zip(trials, results, strict=True):
        if t.index == 1:
            assert r["success"] is False and "planted failure of trial 1" in r[ERROR_KEY]
        else:
            assert r["success"] is True and r["seed"] == t.seed  # this trial's own result
            assert math.exp(-2.0 * t.get("damping")) == pytest.approx(r["energy_ratio"], rel=0.1)
    assert len({r["worker_pid"] for r in results}) == 2  # two processes did the work
    assert "6/6 trials, 2 failed" in stream.getvalue()


def test_the_seed_is_shared_across_cells_and_changes_with_the_base():
    a, b = seeded(probe.plan(trials=2), 1), seeded(probe.plan(trials=2), 2)
    by_index = {}
    for t in a:
        by_index.setdefault(t.index, set()).add(t.seed)
    assert all(len(s) == 1 for s in by_index.values())  # trial k: one seed in every cell
    assert [t.seed for t in a] != [t.seed for t in b]


def test_tumble_experiment_writes_rows_trials_plots_and_the_report(with_probe, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["experiment", "probe", "--out", str(out), "--quick", "--workers", "2"]) == 0
    rows = json.loads((out / "probe.json").read_text())
    assert [r["damping"] for r in rows] == [0.1, 0.5]
    assert all(r["trials"] == 2 and r["success_rate"] == 0.5 for r in rows)
    lines = (out / "probe.trials.jsonl").read_text().splitlines()
    assert len(lines) == 4 and ERROR_KEY in json.loads(lines[1])["result"]
    assert (out / "probe.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (out / REPORT).read_text()
    assert "## Probe: a damped oscillator" in report and "| 0.1 | 2 | 0.50 |" in report
    assert "4 trials (2 failed)" in report
    assert "probe [" in capsys.readouterr().err  # the progress bar


@pytest.mark.parametrize(
    "argv,message",
    [
        (["experiment", "nosuch", "--out", "x"], "unknown value 'nosuch'"),
        (["experiment", "probe", "--out", "x", "--trials", "0"], "--trials must be a whole"),
        (["experiment", "probe", "--out", "x", "--trials", "two"], "--trials must be a whole"),
        (["experiment", "probe", "--out", "x", "--workers", "-1"], "--workers must be a whole"),
        (["experiment", "probe", "--out", "x", "--seed", "1.5"], "--seed must be a whole"),
        (["experiment", "probe"], "--out"),
        (
            ["experiment", "probe", "--out", "x", "--workers", "2", "--cluster", "tcp://h:1"],
            "not with --cluster",
        ),
    ],
)
def test_bad_arguments_are_usage_errors_naming_the_problem(with_probe, argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_an_out_that_is_a_file_and_an_unreachable_cluster_are_clear_errors(
    with_probe, tmp_path, capsys
):
    afile = tmp_path / "afile"
    afile.write_text("")
    assert main(["experiment", "probe", "--out", str(afile)]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err
    from conftest import free_port

    port = free_port()
    code = main(["experiment", "probe", "--out", str(tmp_path / "o"), "--cluster",
                 f"tcp://127.0.0.1:{port}"])  # fmt: skip
    assert code == 1
    assert f"--cluster tcp://127.0.0.1:{port}: no Dask scheduler there" in capsys.readouterr().err


def test_a_backend_that_is_not_installed_is_unavailable_and_a_known_name_unknown_to_load():
    with pytest.raises(BackendMissing, match="no in-process backend 'rig'.*sim"):
        open_backend("rig", world=None)
    with pytest.raises(Exception, match="unknown experiment 'nosuch'"):
        registry.load("nosuch")


def test_the_same_sweep_runs_on_a_local_dask_cluster_of_two_workers(
    with_probe, tmp_path, monkeypatch
):
    import distributed

    meeting = tmp_path / "meeting"
    meeting.mkdir()
    monkeypatch.setenv("TUMBLE_PROBE_RENDEZVOUS", str(meeting))

    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        protocol="tcp",
    ) as cluster:
        out = tmp_path / "dask"
        argv = ["experiment", "probe", "--out", str(out), "--cluster", cluster.scheduler_address]
        assert main(argv) == 0
    lines = [json.loads(x) for x in (out / "probe.trials.jsonl").read_text().splitlines()]
    ok = [x["result"] for x in lines if x["index"] != 1]
    assert len(lines) == 6 and all(r["success"] for r in ok)
    assert all(ERROR_KEY in x["result"] for x in lines if x["index"] == 1)
    assert len({x["result"]["worker_pid"] for x in lines}) == 2  # both Dask workers ran trials
    assert "Dask cluster at tcp://127.0.0.1:" in (out / REPORT).read_text()


def test_window_quick_runs_real_tumbles_through_the_pool(tmp_path):
    out = tmp_path / "w"
    assert main(["experiment", "window", "--out", str(out), "--quick", "--trials", "1"]) == 0
    rows = json.loads((out / "window.json").read_text())
    assert {(r["f_hz"], r["pneumatic"]) for r in rows} == {
        (f, p)
        for f in (0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.85, 0.95, 1.05, 1.15, 1.25)
        for p in (1, 0)
    }
    at = {(r["f_hz"], r["pneumatic"]): r for r in rows}
    assert at[(0.75, True)]["trials"] == 1 and at[(0.75, True)]["success_rate"] == 1.0
    assert 0.15 < at[(0.75, True)]["step_m"] < 0.3  # a tumble's step (a / sqrt 3 = 0.254 m)
    assert at[(0.75, True)]["energy_j"] > 0  # the sim's eq. 9 energy
    assert (out / "window.png").stat().st_size > 10_000
    assert "| pneumatic | 0.75 |" in (out / REPORT).read_text()


def test_table_iii_rows_price_the_2p5_m_runs_and_the_saving_from_their_measurements():
    from executor.experiments import energy

    trials = [t for t in energy.plan(quick=True) if t.get("terrain") == "flat"]
    results = [
        {"success": True, "distance_m": 2.5, "time_s": 20.0, "energy_j": 1700.0}  # the paper's
        if t.get("gait") == "tumble"
        else {"success": True, "distance_m": 2.0, "time_s": 2.0 / 0.138, "energy_j": 3680.0}
        for t in trials
    ]
    rows = {r["gait"]: r for r in energy.summarise(trials, results)}
    tumble, crawl = rows["tumble"], rows["crawl"]
    assert tumble["energy_kj"] == pytest.approx(1.70) and tumble["energy_ratio"] == pytest.approx(1)
    assert crawl["energy_kj"] == pytest.approx(4.60)  # 1840 J/m over the 2 m it made, x 2.5 m
    assert tumble["saving_pct"] == pytest.approx(100 * (1 - 680 / 1840))
    assert tumble["paper_saving_pct"] == pytest.approx(tumble["saving_pct"])
    assert tumble["slower_pct"] == pytest.approx(10.4) and tumble["slower_target_met"]
    assert tumble["speed_cm_s"] == pytest.approx(12.5) and crawl["speed_cm_s"] == pytest.approx(
        13.8
    )


def test_the_window_edges_are_read_off_the_rows_as_the_issue_defines_them():
    from executor.experiments.window import edges

    rate = {0.35: 0.0, 0.45: 0.2, 0.55: 0.6, 0.65: 1.0, 0.75: 1.0, 0.85: 0.9, 0.95: 0.4, 1.05: 0.0}
    e = edges([{"f_hz": f, "success_rate": s} for f, s in rate.items()])
    assert (e["best_hz"], e["lower_edge_hz"], e["upper_edge_hz"]) == (0.75, 0.45, 0.95)
    assert e["core_met"] and e["upper_met"] and e["lower_met"]
    flat = edges([{"f_hz": f, "success_rate": 1.0} for f in rate])  # no edge at all
    assert flat["lower_edge_hz"] is None and not flat["lower_met"] and not flat["upper_met"]


def test_a_killed_sweep_leaves_no_worker_behind(with_probe, tmp_path):
    import signal
    import subprocess
    import sys
    import time

    code = (
        "import sys; sys.path.insert(0, 'tests')\n"
        "from executor.experiments import registry\n"
        "registry.EXPERIMENTS['probe'] = 'support.experiment_probe:EXPERIMENT'\n"
        "from executor.experiments.runner import run_trials\n"
        "from support import experiment_probe as p\n"
        "from dataclasses import replace\n"
        "ts = [replace(t, params=(('steps', 10**9), ('fail_index', -1))) for t in p.plan()]\n"
        "run_trials(p.EXPERIMENT, ts, workers=2)\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", code], cwd=Path(__file__).parents[1])
    workers: list[int] = []
    deadline = time.monotonic() + 30
    while len(workers) < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
        found = subprocess.run(["pgrep", "-P", str(parent.pid)], capture_output=True, text=True)
        workers = [int(x) for x in found.stdout.split()]
    assert len(workers) >= 2  # the pool's workers (and its resource tracker) are up
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(_alive(pid) for pid in workers):
        time.sleep(0.2)
    assert not [pid for pid in workers if _alive(pid)], "a worker outlived its sweep"


def _alive(pid: int) -> bool:
    import os

    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as fh:  # a zombie is gone but not yet reaped
        return fh.read().split(") ", 1)[1][0] != "Z"


def test_workers_fork_from_a_single_threaded_parent_and_spawn_beside_other_threads():
    import subprocess
    import sys
    import threading

    from executor.experiments.runner import start_method

    code = "from executor.experiments.runner import start_method; print(start_method())"
    alone = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True,
        cwd=Path(__file__).parents[1],
    )  # fmt: skip
    assert alone.stdout.strip() == "fork"  # the CLI: workers start with its modules imported
    stop = threading.Event()
    other = threading.Thread(target=stop.wait, daemon=True)
    other.start()
    try:
        assert start_method() == "spawn"  # a fork would copy locks that thread may hold
    finally:
        stop.set()
        other.join()
