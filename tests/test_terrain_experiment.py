"""The terrain experiment: its grid, a real righting trial in the sim, its rows and report."""

from __future__ import annotations

import json

from executor.experiments import registry
from executor.experiments.terrain import (
    PAPER_NATURAL_TUMBLE_KJ_PER_M,
    SCENARIOS,
    plan,
    report,
    run_trial,
    summarise,
)


def test_the_grid_names_the_five_scenarios():
    trials = plan(quick=True)
    assert [t.get("scenario") for t in trials[::2]] == list(SCENARIOS)
    assert len(plan(trials=3)) == 15
    assert registry.load("terrain").run_trial is run_trial


def test_a_robot_thrown_into_a_fallen_pose_is_righted_and_turned_to_the_goal_up_limb():
    """Real sim: random held bends leave the robot fallen; the run loop rights it (relax)
    and reaches the goal's up limb in the cell it lies in."""
    (trial,) = [t for t in plan(trials=1) if t.get("scenario") == "righting"]
    result = run_trial(trial)
    assert result["fallen"] and "tips touch" in result["fall_reason"]
    assert result["success"] and 1 <= result["manoeuvres"] <= 3
    assert result["manoeuvre_kinds"][0] == "relax"
    assert result["oriented"] and result["final_status"] == "ok"


def test_rows_and_report_carry_units_targets_and_the_paper(tmp_path):
    trials = plan(trials=2)
    results = []
    for t in trials:
        if t.get("scenario") == "righting":
            results.append(
                {
                    "success": True,
                    "fallen": True,
                    "manoeuvres": 1,
                    "oriented": t.index == 0,
                    "reason": "" if t.index == 0 else "no_plan:unreachable",
                }
            )
        else:
            results.append(
                {
                    "success": t.index == 0,
                    "distance_m": 2.0,
                    "time_s": 20.0,
                    "energy_j": 6000.0,
                    "moves_done": 10,
                    "reason": "" if t.index == 0 else "move_budget",
                }
            )
    rows = summarise(trials, results)
    by = {r["scenario"]: r for r in rows}
    assert set(by) == set(SCENARIOS)
    assert by["righting"]["success_rate"] == 1.0 and by["righting"]["oriented_rate"] == 0.5
    assert by["cluttered"]["speed_cm_s"] == 10.0 and by["cluttered"]["energy_kj_per_m"] == 3.0
    assert by["irregular"]["paper_natural_tumble_kj_per_m"] == PAPER_NATURAL_TUMBLE_KJ_PER_M
    assert by["slope_up"]["success_rate"] == 0.5 and by["slope_up"]["reasons"] == ["move_budget"]
    json.dumps(rows)
    text = report(rows, tmp_path)
    assert "| slope_up | 2 | 50% | 90% |" in text and (tmp_path / "terrain.png").stat().st_size
