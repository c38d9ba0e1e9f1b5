"""The experiments framework (executor.experiments): real worker processes, real files.

A tiny probe experiment (tests/support/experiment_probe.py: a damped oscillator per trial, one
trial of each cell raising) runs through the real process pool and the real report writer, and
through ``tumble experiment`` itself; bad names and bad numbers are clear errors.
"""

from __future__ import annotations

import io
import json
import math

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


def test_trials_run_in_worker_processes_in_order_and_a_raising_trial_is_a_failed_result():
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
