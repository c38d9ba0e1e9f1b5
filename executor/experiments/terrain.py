"""``tumble experiment terrain``: Fig. 9 A-D of the paper in the sim.

Five scenarios, N trials each (default 10, ``--quick`` 2):

- ``righting`` (Fig. 9A): the robot spawned at rest, then thrown into a random fallen pose: a
  segment bends every limb to a random (theta, phi in [pi/2, pi]) and holds it, redrawn until
  the observation says fallen (fewer than three tips down, or the up tip low); on the flat floor
  for even trials, on the pebbles preset for odd ones. Then a goal at the cell it lies in with a
  random up limb: the run loop rights it (executor.motion.righting: relax, then curls) and reaches
  that orientation by tumbling and pivoting. Success: on three tips within 3 manoeuvres;
  ``oriented_rate``: the goal's up limb reached as well.
- ``slope_up`` / ``slope_down`` (Fig. 9B): a 30-degree slope, the start on it near its foot
  (level floor below) / near its top (level floor past its foot), the goal 2 m up / down it.
  The planner's slope limits are lifted for these two (the sim, not the model, decides).
- ``cluttered`` (Fig. 9C): a 2 m patch of 3 cm bumps every 15 cm under a sheet, start and goal
  off it. ``irregular`` (Fig. 9D): a 2 m patch of the pebbles preset, seeded per trial.

Every run is the shared goal-run helper (executor.experiments.trial: the real Planner and
Runner, the in-process sim, the robot file's models, the trial's perturbations). Energy is the
backend's eq. 9 energy; speed and energy per metre are over the runs that reached the goal, per
metre of the first plan's lattice path (horizontal). The patch rows carry Table III's
natural-like figures beside ours.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from executor.experiments.base import Experiment, Trial, fmt, group, mean, ratio
from executor.experiments.trial import Perturbation, Setup, goal_run, open_sim
from executor.motion.righting import MANOEUVRES
from executor.robot.file import load_robot
from executor.robot.kinematics import muscle_lengths
from executor.run.log import NullLog
from executor.run.observe import observe_state
from executor.run.runner import RunConfig, Runner
from executor.wire import protocol as P
from lattice_planner.grid import TERRAIN_CLASSES, OccupancyGrid, Relief, Slope
from lattice_planner.plan import Goal

NAME = "terrain"
SCENARIOS = ("righting", "slope_up", "slope_down", "cluttered", "irregular")
TRIALS, QUICK_TRIALS = 10, 2
#: Table III, natural-like terrain at 0.75 Hz (the spec's default costs)
PAPER_NATURAL_TUMBLE_KJ_PER_M = 0.728
PAPER_NATURAL_CRAWL_KJ_PER_M = 2.284
PAPER_FLAT_TUMBLE_SPEED_CM_S = 12.5
TARGETS = {"righting": 0.95, "slope_up": 0.90, "cluttered": 0.90, "irregular": 0.90}
SLOPE_DEG = 30.0
MAX_FALL_DRAWS = 6


def plan(trials: int | None = None, quick: bool = False) -> list[Trial]:
    n = trials if trials is not None else (QUICK_TRIALS if quick else TRIALS)
    return [
        Trial(experiment=NAME, cell=(("scenario", s),), index=i, seed=0)
        for s in SCENARIOS
        for i in range(n)
    ]


# --------------------------------------------------------------------------- grounds


def _grid(width_m: float, *, slopes=(), relief=(), terrain_box=None, cls: str = "flat"):
    """An open strip 2 m wide at 0.05 m a pixel; ``terrain_box`` (m) painted ``cls``."""
    res = 0.05
    occ = np.zeros((40, int(round(width_m / res))), dtype=np.uint8)
    terrain = np.zeros_like(occ)
    if terrain_box is not None:
        x0, y0, x1, y1 = (int(round(v / res)) for v in terrain_box)
        terrain[y0:y1, x0:x1] = TERRAIN_CLASSES.index(cls)
    return OccupancyGrid(
        occ=occ,
        terrain=terrain,
        resolution_m=res,
        source=f"<terrain experiment {width_m:g} m strip>",
        slopes=tuple(slopes),
        relief=tuple(relief),
    )


def ground_of(scenario: str, seed: int) -> tuple[OccupancyGrid, tuple, tuple]:
    """(grid, start xy, goal xy) of a run scenario."""
    up = math.radians(SLOPE_DEG)
    if scenario == "slope_up":  # 0.8 m of level floor below the slope's foot
        grid = _grid(4.0, slopes=[Slope(0.8, 0.0, 4.0, 2.0, up, 0.0)])
        return grid, (1.1, 1.0), (3.1, 1.0)
    if scenario == "slope_down":  # the slope's foot at x = 2.8 m, 1.4 m of level floor past it
        grid = _grid(4.2, slopes=[Slope(0.0, 0.0, 2.8, 2.0, up, math.pi)])
        return grid, (0.6, 1.0), (2.6, 1.0)
    box = (0.9, 0.0, 2.9, 2.0)
    if scenario == "cluttered":
        relief = Relief("cluttered", *box, amplitude_m=0.03, grain_m=0.15, seed=seed, friction=0.6)
        grid = _grid(3.8, relief=[relief], terrain_box=box, cls="cluttered")
    else:
        relief = Relief(
            "irregular",
            *box,
            amplitude_m=0.02,
            grain_m=0.05,
            seed=seed,
            friction=0.7,
            preset="pebbles",
        )
        grid = _grid(3.8, relief=[relief], terrain_box=box, cls="natural")
    return grid, (0.55, 1.0), (3.3, 1.0)


# --------------------------------------------------------------------------- trials


def _setup() -> Setup:
    """The robot file's models; the run loop's wall-clock grace for a backend call raised to
    60 s: the in-process sim plays every segment to its end on its own clock (it cannot hang),
    and on a loaded machine it ran slower than real time, so the default 1 s grace ended 4 of
    30 trials as backend_timeout in a first sweep."""
    setup = Setup.load()
    return dataclasses.replace(
        setup, executor=dataclasses.replace(setup.executor, execute_grace_s=60.0)
    )


def run_trial(trial: Trial) -> dict[str, Any]:
    scenario = trial.get("scenario")
    if scenario == "righting":
        return _righting(trial)
    setup = _setup()
    if scenario in ("slope_up", "slope_down"):
        rates = setup.config.rates.without_slope_limits()
        setup = dataclasses.replace(setup, config=dataclasses.replace(setup.config, rates=rates))
    grid, start, goal = ground_of(scenario, trial.seed % 10_000)
    out = goal_run(
        grid=grid,
        start_xy_m=start,
        goal_xy_m=goal,
        seed=trial.seed,
        moves=("tumble", "pivot"),
        setup=setup,
    )
    out.pop("track", None)
    return out


def _fall_segment(rng: np.random.Generator, *, robot, lattice, state, index: int) -> P.Segment:
    """Every limb ramped to a random bend over 1 s and held 1 s (a robot caught mid-move)."""
    theta = rng.uniform(0.0, 2 * math.pi, size=4)
    phi = rng.uniform(math.pi / 2, robot.bend_limit_rad, size=4)
    t = np.linspace(0.0, 2.0, 101)
    ramp = np.clip(t / 1.0, 0.0, 1.0)[:, None]
    th = np.repeat(theta[None, :], len(t), axis=0)
    ph = ramp * phi[None, :]
    return P.Segment(
        robot=P.DEFAULT_ROBOT,
        run_id="fall",
        segment_id=f"fall-{index:04d}",
        index=index,
        kind="tumble",
        move={"type": "fall"},
        start_state=list(state.as_tuple()),
        end_state=list(state.as_tuple()),
        lattice=P.LatticeMsg(**lattice.to_json()),
        roles=["fall"] * 4,
        gamma_rad=[0.0] * 4,
        frequency_hz=0.5,
        settle_s=1.0,
        t_s=t.tolist(),
        theta_rad=th.tolist(),
        phi_rad=ph.tolist(),
        l_m=muscle_lengths(th, ph, radius_m=robot.limb_radius_m).reshape(len(t), 12).tolist(),
    )


def _righting(trial: Trial) -> dict[str, Any]:
    setup = _setup()
    rng = np.random.default_rng(trial.seed)
    lattice = setup.config.lattice
    robot = load_robot(setup.robot_file)
    grid, ground = _righting_ground(trial)
    backend = open_sim(
        grid, setup, start_xy_m=(1.2, 1.0), seed=trial.seed, perturb=Perturbation.draw(trial.seed)
    )
    with backend:
        start, obs, draws = _knock_over(backend, rng, setup=setup, robot=robot)
        fallen = obs.status in ("fallen", "mirrored")
        here = backend.latest_state().base_pos_m
        cell = lattice.cell_at(here[0], here[1])
        goal = Goal(*lattice.centroid(cell), up_limb=int(rng.integers(4)))
        log = NullLog(keep=10_000)
        runner = Runner(
            planner=_planner(grid, setup),
            backend=backend,
            robot=robot,
            gait=setup.gait,
            log=log,
            config=RunConfig(moves=("tumble", "pivot"), executor=setup.executor),
        )
        result = runner.run(start.state, goal, run_id=f"righting-{trial.seed}")
        after = observe_state(backend.latest_state(), lattice=lattice, config=setup.executor)
    rightings = [e for e in log.events if e["event"] == "righting"]
    stood = [e for e in log.events if e["event"] == "observed"]
    righted = bool(rightings) and any(
        _status(e["observation"]) not in ("fallen", "mirrored") for e in stood[: len(rightings)]
    )
    return {
        "success": fallen and righted and len(rightings) <= 3,
        "fallen": fallen,
        "fall_draws": draws,
        "fall_reason": obs.reason,
        "manoeuvres": len(rightings),
        "manoeuvre_kinds": [e["manoeuvre"] for e in rightings],
        "oriented": result.outcome == "reached",
        "outcome": result.outcome,
        "reason": result.reason,
        "moves_done": result.moves_done,
        "final_status": after.status,
        "ground": ground,
        "time_s": result.time_s,
        "energy_j": result.energy_j,
    }


def _righting_ground(trial: Trial) -> tuple[Any, str]:
    """The righting trial's floor: pebbles relief on odd trials, the flat floor on even ones."""
    box = (0.2, 0.2, 2.2, 2.2)
    if trial.index % 2 == 0:
        return _grid(2.4, relief=[], terrain_box=None, cls="natural"), "flat"
    relief = Relief(
        "irregular",
        *box,
        amplitude_m=0.02,
        grain_m=0.05,
        seed=trial.seed % 10_000,
        friction=0.7,
        preset="pebbles",
    )
    return _grid(2.4, relief=[relief], terrain_box=box, cls="natural"), "pebbles"


def _knock_over(backend: Any, rng: np.random.Generator, *, setup: Any, robot: Any):
    """Throw the standing robot with random fall segments until it lies fallen (or the draws run
    out): (the first observation, the last one, how many segments were played)."""
    lattice = setup.config.lattice
    start = observe_state(backend.latest_state(), lattice=lattice, config=setup.executor)
    draws = 0
    obs = start
    while draws < MAX_FALL_DRAWS and obs.status not in ("fallen", "mirrored"):
        seg = _fall_segment(rng, robot=robot, lattice=lattice, state=start.state, index=draws)
        backend.execute(seg, timeout_s=60.0, cancel=None)
        draws += 1
        obs = observe_state(backend.latest_state(), lattice=lattice, config=setup.executor)
    return start, obs, draws


def _status(observation: Any) -> str:
    """The status of an observation as the run log holds it (the object or its JSON)."""
    return observation["status"] if isinstance(observation, dict) else observation.status


def _planner(grid: OccupancyGrid, setup: Setup):
    from lattice_planner.search.planner import Planner

    return Planner.from_config(grid, setup.config)


# --------------------------------------------------------------------------- summary


def summarise(trials: list[Trial], results: list[dict]) -> list[dict]:
    rows = []
    for cell, rs in group(trials, results).items():
        scenario = dict(cell)["scenario"]
        ok = [r for r in rs if r.get("success")]
        row: dict[str, Any] = {
            "scenario": scenario,
            "trials": len(rs),
            "success_rate": len(ok) / len(rs) if rs else None,
            "target_success_rate": TARGETS.get(scenario),
            "errors": sum(1 for r in rs if "error" in r),
        }
        if scenario == "righting":
            row.update(_righting_row(rs))
        else:
            dist = sum(r["distance_m"] for r in ok)
            time_s = sum(r["time_s"] for r in ok)
            energy = sum(r["energy_j"] for r in ok)
            row["speed_cm_s"] = 100.0 * dist / time_s if time_s > 0 else None
            row["energy_kj_per_m"] = energy / dist / 1000.0 if dist > 0 else None
            row["moves_mean"] = mean([r.get("moves_done") for r in rs])
            row["reasons"] = sorted({r.get("reason") or r.get("error", "") for r in rs} - {""})
        if scenario in ("cluttered", "irregular"):
            row["paper_natural_tumble_kj_per_m"] = PAPER_NATURAL_TUMBLE_KJ_PER_M
            row["energy_ratio_to_paper_natural"] = ratio(
                row.get("energy_kj_per_m"), PAPER_NATURAL_TUMBLE_KJ_PER_M
            )
            row["paper_flat_tumble_speed_cm_s"] = PAPER_FLAT_TUMBLE_SPEED_CM_S
        rows.append(row)
    return rows


def _righting_row(rs: list[dict]) -> dict[str, Any]:
    good = [r for r in rs if "error" not in r]
    return {
        "speed_cm_s": None,
        "energy_kj_per_m": None,
        "fallen_rate": mean([1.0 if r["fallen"] else 0.0 for r in good]),
        "manoeuvres_mean": mean([r["manoeuvres"] for r in good if r["fallen"]]),
        "within_3_rate": mean([1.0 if r["success"] else 0.0 for r in good]),
        "oriented_rate": mean([1.0 if r["oriented"] else 0.0 for r in good]),
        "reasons": sorted({r["reason"] for r in good if not r["oriented"]} - {""}),
        "manoeuvre_kinds": list(MANOEUVRES),
    }


# --------------------------------------------------------------------------- report


def report(rows: list[dict], out: Path) -> str:
    _plot(rows, out)
    lines = [
        "Fig. 9 A-D in the sim (executor/experiments/terrain.py). Targets: righting >= 95 % "
        "within 3 manoeuvres, slope up >= 90 %, patches crossed >= 90 %. Energy: the sim's "
        "eq. 9 pneumatic energy per metre of lattice path; paper: Table III natural-like "
        "(tumbling 0.728 kJ/m at 0.75 Hz).",
        "",
        "| scenario | trials | success | target | speed (cm/s) | energy (kJ/m) | paper "
        "natural-like (kJ/m) | ratio | notes |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        notes = ", ".join(r.get("reasons", []))
        if r["scenario"] == "righting":
            notes = (
                f"fallen {fmt(r['fallen_rate'], '.0%')} of draws, "
                f"{fmt(r['manoeuvres_mean'], '.1f')} manoeuvres, "
                f"up limb reached {fmt(r['oriented_rate'], '.0%')}"
                + (f"; {notes}" if notes else "")
            )
        lines.append(
            f"| {r['scenario']} | {r['trials']} | {fmt(r['success_rate'], '.0%')} | "
            f"{fmt(r.get('target_success_rate'), '.0%')} | {fmt(r.get('speed_cm_s'), '.1f')} | "
            f"{fmt(r.get('energy_kj_per_m'), '.2f')} | "
            f"{fmt(r.get('paper_natural_tumble_kj_per_m'), '.3f')} | "
            f"{fmt(r.get('energy_ratio_to_paper_natural'), '.2f')} | {notes} |"
        )
    lines += ["", "![terrain](terrain.png)", ""]
    return "\n".join(lines)


def _plot(rows: list[dict], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [r["scenario"] for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    a.bar(names, [100 * (r["success_rate"] or 0) for r in rows], color="tab:blue")
    for i, r in enumerate(rows):
        if r.get("target_success_rate") is not None:
            a.hlines(100 * r["target_success_rate"], i - 0.4, i + 0.4, colors="k", linestyles="--")
    a.set_ylabel("success (%)")
    a.set_title("success (dashed: target)")
    a.tick_params(axis="x", rotation=30)
    moving = [r for r in rows if r.get("energy_kj_per_m") is not None]
    b.bar([r["scenario"] for r in moving], [r["energy_kj_per_m"] for r in moving], color="tab:red")
    b.axhline(PAPER_NATURAL_TUMBLE_KJ_PER_M, color="k", linestyle="--", label="Table III natural")
    b.set_ylabel("energy (kJ/m)")
    b.set_title("energy per metre (sim eq. 9)")
    b.legend()
    b.tick_params(axis="x", rotation=30)
    fig.tight_layout()
    fig.savefig(out / "terrain.png", dpi=110)
    plt.close(fig)


EXPERIMENT = Experiment(
    name=NAME,
    title="Terrain: righting, 30-degree slopes, cluttered and irregular ground (Fig. 9)",
    plan=plan,
    run_trial=run_trial,
    summarise=summarise,
    report=report,
)
