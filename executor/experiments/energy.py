"""``tumble experiment energy``: Table III, tumbling against crawling a straight 2.5 m.

Cells: gait (tumble / crawl) x terrain (flat / natural) x 0.65 / 0.75 / 0.90 Hz, the pneumatic
model on (the robot file's [pneumatic]: the sim's eq. 9 energy, gauge supply pressure x ANR
flow). A **tumble** trial is a closed-loop goal run (executor.experiments.trial.goal_run: the
real Planner with moves tumble/pivot, the Runner with landing control and trims) from
(0.6, 1.2) to the cell 2.5 m along +x; a **crawl** trial is the paper's continuous crawl
(eq. 7 circles, [gait.crawl]) toward +e1 from the same start, stopped when the hub has come
2.5 m along (segments of 20 cycles chained, each from the observed state; at most 300 s sim).
Distance = the hub's measured displacement, time = sim time (the
tumbles' settle holds included), speed = distance / time, energy per metre = energy /
distance; ``energy_kj`` is the energy of the 2.5 m (energy per metre x 2.5 m).

"natural": the world's natural-like ground, ``irregular`` relief over the whole floor (a
PyBullet heightfield), presets pebbles / sand / grass in turn by trial (``NATURAL_GROUND``).
The paper's figures known to this project are the 0.75 Hz columns
(docs/lattice_spec.md "Default costs": 680 / 1840 J/m flat, 728 / 2284 J/m natural, from 2.5 m
runs) and the mean speeds (tumble 12.5, crawl 13.8 cm/s); of the other four columns only the
range of the savings (59-68 %) is known here.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from executor.experiments.base import Experiment, Trial, failed, fmt, group, mean, ratio
from executor.experiments.plots import pyplot, save
from executor.experiments.trial import (
    Perturbation,
    Setup,
    floor_grid,
    goal_run,
    open_sim,
    play_move,
    start_state,
)
from executor.run.observe import observe_state
from lattice_planner.lattice import Crawl, State

NAME = "energy"
COURSE_M = 2.5
START_XY = (0.6, 1.2)
FLOOR_M = (4.4, 2.4)
FREQS_HZ = (0.65, 0.75, 0.90)
TERRAINS = ("flat", "natural")
GAITS = ("tumble", "crawl")
TRIALS, QUICK_TRIALS = 3, 1
#: a crawl trial's time limit (s, sim)
CRAWL_LIMIT_S = 300.0
#: cycles of one crawl segment (the robot file's upper bound of cycles_per_step)
CRAWL_SEGMENT_CYCLES = 20.0
#: the world's natural-like ground: ``irregular`` relief (docs/maps.md), presets in turn
NATURAL_PRESETS = ("pebbles", "sand", "grass")
NATURAL_GROUND = (
    "the world's irregular relief over the whole floor (docs/maps.md: presets pebbles, sand, "
    "grass taken in turn by trial index, relief seeded by the trial)"
)
#: the paper's Table III as far as this project has it: J/m by (terrain, f_hz)
PAPER_J_PER_M = {
    ("flat", 0.75): {"tumble": 680.0, "crawl": 1840.0},
    ("natural", 0.75): {"tumble": 728.0, "crawl": 2284.0},
}
PAPER_SPEED_CM_S = {"tumble": 12.5, "crawl": 13.8}
PAPER_SAVING_RANGE_PCT = (59.0, 68.0)
PAPER_SLOWER_PCT = 10.4


def plan(*, trials: int | None = None, quick: bool = False) -> list[Trial]:
    n = trials or (QUICK_TRIALS if quick else TRIALS)
    freqs = (0.75,) if quick else FREQS_HZ
    return [
        Trial(NAME, (("gait", g), ("terrain", t), ("f_hz", f), ("pneumatic", True)), i, 0)
        for t in TERRAINS
        for f in freqs
        for g in GAITS
        for i in range(n)
    ]


def run_trial(trial: Trial) -> dict:
    setup = Setup.load()
    ground = natural_ground(trial) if trial.get("terrain") == "natural" else None
    grid = floor_grid(size_m=FLOOR_M, start_xy_m=START_XY, ground=ground)
    f = float(trial.get("f_hz"))
    run = _tumble if trial.get("gait") == "tumble" else _crawl
    return {**run(trial, setup, grid, f), "ground": ground}


def natural_ground(trial: Trial) -> dict:
    """The natural-like ground of a trial: the world's ``irregular`` relief, its preset taken
    in turn (pebbles, sand, grass: the paper's natural-like terrain), seeded by the trial."""
    preset = NATURAL_PRESETS[trial.index % len(NATURAL_PRESETS)]
    return {"class": "irregular", "preset": preset, "seed": trial.seed}


def _tumble(trial: Trial, setup: Setup, grid, f: float) -> dict:
    r = goal_run(
        grid=grid,
        start_xy_m=START_XY,
        goal_xy_m=(START_XY[0] + COURSE_M, START_XY[1]),
        seed=trial.seed,
        frequency_hz=f,
        moves=("tumble", "pivot"),
        setup=setup,
    )
    return {
        "success": r["success"],
        "reason": r["reason"],
        "distance_m": r["net_m"],
        "time_s": r["time_s"],
        "energy_j": r["energy_j"],
        "energy_source": r["energy_source"],
        "moves": r["moves_done"],
        "landing_error_m": r["landing_error_m"],
    }


def _crawl(trial: Trial, setup: Setup, grid, f: float) -> dict:
    """The continuous crawl toward +e1, chained segments of at most CRAWL_SEGMENT_CYCLES (the
    robot file's bound), each from the observed state, until the hub is 2.5 m along."""
    lattice = setup.config.lattice
    cycles = CRAWL_SEGMENT_CYCLES
    gait = replace(setup.gait, crawl=replace(setup.gait.crawl, cycles_per_step=cycles))
    backend = open_sim(
        grid, setup, start_xy_m=START_XY, seed=trial.seed, perturb=Perturbation.draw(trial.seed)
    )
    with backend:
        first = backend.latest_state()
        state = start_state(backend, lattice, setup.executor)
        (x0, y0), (x1, y1) = lattice.centroid(state.cell), lattice.centroid(_ahead(state))
        u = ((x1 - x0) / math.dist((x0, y0), (x1, y1)), (y1 - y0) / math.dist((x0, y0), (x1, y1)))
        here = [first.base_pos_m[0], first.base_pos_m[1]]

        def along(s) -> float:
            return (s.base_pos_m[0] - here[0]) * u[0] + (s.base_pos_m[1] - here[1]) * u[1]

        energy, segments, last, status = 0.0, 0, first, "done"
        while along(last) < COURSE_M and last.t_s - first.t_s < CRAWL_LIMIT_S:
            out, last = play_move(
                backend,
                Crawl(_ahead(state)),
                start=state,
                setup=setup,
                index=segments,
                frequency_hz=f,
                gait=gait,
                until=lambda s: along(s) >= COURSE_M,
            )
            energy, segments, status = energy + out.energy_j, segments + 1, out.status
            obs = observe_state(last, lattice=lattice, config=setup.executor)
            if out.status not in ("done", "stopped") or obs.state is None:
                break
            state = obs.state
    dx, dy = last.base_pos_m[0] - here[0], last.base_pos_m[1] - here[1]
    along_m = dx * u[0] + dy * u[1]
    made = along_m >= COURSE_M - 0.02
    return {
        "success": made,
        "reason": "" if made else f"crawled {along_m:.2f} m ({status}, {segments} segments)",
        "distance_m": along_m,
        "lateral_m": -dx * u[1] + dy * u[0],
        "time_s": last.t_s - first.t_s,
        "energy_j": energy,
        "energy_source": "backend",
        "segments": segments,
    }


def _ahead(state: State) -> tuple[int, int, int]:
    """The cell one crawl along +e1 from ``state`` (the same triangle kind)."""
    return (state.m + 1, state.n, state.p)


def summarise(trials: list[Trial], results: list[dict]) -> list[dict]:
    rows = [_row(dict(cell), rs) for cell, rs in group(trials, results).items()]
    by = {(r["gait"], r["terrain"], r["f_hz"]): r for r in rows}
    for r in rows:
        if r["gait"] != "tumble":
            continue
        crawl = by.get(("crawl", r["terrain"], r["f_hz"]))
        r.update(_saving(r, crawl))
    return rows


def _row(cell: dict, rs: list[dict]) -> dict:
    """One cell: distance, time, speed and energy from the runs that made the course; where
    none did, from the runs that moved (a fall ends them early: ``basis`` says which)."""
    moved = [r for r in rs if not failed(r) and r.get("distance_m", 0) > 0.05]
    ok = [r for r in moved if r.get("success")] or moved
    dist = mean([r["distance_m"] for r in ok])
    time_s = mean([r["time_s"] for r in ok])
    j_per_m = mean([r["energy_j"] / r["distance_m"] for r in ok])
    speed = mean([100 * r["distance_m"] / r["time_s"] for r in ok])
    paper = PAPER_J_PER_M.get((cell["terrain"], cell["f_hz"]), {}).get(cell["gait"])
    paper_speed = PAPER_SPEED_CM_S[cell["gait"]] if cell["f_hz"] == 0.75 else None
    paper_kj = paper * COURSE_M / 1000 if paper else None
    ours_kj = j_per_m * COURSE_M / 1000 if j_per_m is not None else None
    return {
        **cell,
        "trials": len(rs),
        "success_rate": sum(bool(r.get("success")) for r in rs) / len(rs),
        "basis": "made the course" if any(r.get("success") for r in ok) else "fell before it",
        "distance_m": dist,
        "time_s": time_s,
        "speed_cm_s": speed,
        "paper_speed_cm_s": paper_speed,
        "speed_ratio": ratio(speed, paper_speed),
        "energy_kj": ours_kj,
        "energy_kj_per_m": j_per_m / 1000 if j_per_m is not None else None,
        "paper_energy_kj": paper_kj,
        "energy_ratio": ratio(ours_kj, paper_kj),
        "time_2p5m_s": COURSE_M / (speed / 100) if speed else None,
        "paper_time_2p5m_s": COURSE_M / (paper_speed / 100) if paper_speed else None,
        "failures": sorted(
            {r.get("reason") or r.get("error", "") for r in rs if not r.get("success")}
        ),
    }


def _saving(tumble: dict, crawl: dict | None) -> dict:
    paper = PAPER_J_PER_M.get((tumble["terrain"], tumble["f_hz"]))
    paper_saving = 100 * (1 - paper["tumble"] / paper["crawl"]) if paper else None
    if crawl is None or tumble["energy_kj"] is None or not crawl["energy_kj"]:
        return {"saving_pct": None, "paper_saving_pct": paper_saving, "slower_pct": None}
    saving = 100 * (1 - tumble["energy_kj"] / crawl["energy_kj"])
    slower = (  # the paper's 10.4 %: 13.8 / 12.5 - 1
        100 * (crawl["speed_cm_s"] / tumble["speed_cm_s"] - 1)
        if tumble["speed_cm_s"] and crawl["speed_cm_s"]
        else None
    )
    lo, hi = PAPER_SAVING_RANGE_PCT
    target = (paper_saving - 10, paper_saving + 10) if paper_saving else (lo - 10, hi + 10)
    return {
        "saving_pct": saving,
        "paper_saving_pct": paper_saving,
        "saving_target_met": target[0] <= saving <= target[1],
        "slower_pct": slower,
        "paper_slower_pct": PAPER_SLOWER_PCT if tumble["f_hz"] == 0.75 else None,
        "slower_target_met": slower is not None and 0.0 <= slower <= 20.0,
    }


def report(rows: list[dict], out: Path) -> str:
    _plot(rows, out / "energy.png")
    by = {(r["gait"], r["terrain"], r["f_hz"]): r for r in rows}
    columns = sorted(
        {(r["terrain"], r["f_hz"]) for r in rows}, key=lambda c: (c[0] != "flat", c[1])
    )
    head = "| | " + " | ".join(f"{t} {f:.2f} Hz" for t, f in columns) + " |"
    lines = [
        "![energy and speed of the 2.5 m runs](energy.png)",
        "",
        f"Natural-like ground: {NATURAL_GROUND}. Paper figures: the 0.75 Hz columns of Table III "
        "(J/m x 2.5 m) and the mean speeds; the other columns' savings lie in 59-68 %.",
        "",
        head,
        "|---" * (len(columns) + 1) + "|",
    ]
    for label, key, gait, spec in (
        ("tumble energy (kJ / 2.5 m)", "energy_kj", "tumble", ".2f"),
        ("  paper", "paper_energy_kj", "tumble", ".2f"),
        ("  ratio", "energy_ratio", "tumble", ".2f"),
        ("crawl energy (kJ / 2.5 m)", "energy_kj", "crawl", ".2f"),
        ("  paper", "paper_energy_kj", "crawl", ".2f"),
        ("  ratio", "energy_ratio", "crawl", ".2f"),
        ("saving (%)", "saving_pct", "tumble", ".0f"),
        ("  paper", "paper_saving_pct", "tumble", ".0f"),
        ("  within 10 pp", "saving_target_met", "tumble", ""),
        ("tumble speed (cm/s)", "speed_cm_s", "tumble", ".1f"),
        ("  paper", "paper_speed_cm_s", "tumble", ".1f"),
        ("crawl speed (cm/s)", "speed_cm_s", "crawl", ".1f"),
        ("  paper", "paper_speed_cm_s", "crawl", ".1f"),
        ("tumbling slower by (%)", "slower_pct", "tumble", ".0f"),
        ("  paper", "paper_slower_pct", "tumble", ".1f"),
        ("tumble time (s / 2.5 m)", "time_2p5m_s", "tumble", ".1f"),
        ("crawl time (s / 2.5 m)", "time_2p5m_s", "crawl", ".1f"),
        ("  paper (tumble / crawl)", "paper_time_2p5m_s", None, ".1f"),
        ("tumble runs reached", "success_rate", "tumble", ".2f"),
        ("crawls that made 2.5 m", "success_rate", "crawl", ".2f"),
        ("tumble figures from runs that", "basis", "tumble", ""),
    ):
        cells = []
        for t, f in columns:
            if gait is None:
                a, b = by.get(("tumble", t, f), {}), by.get(("crawl", t, f), {})
                cells.append(f"{fmt(a.get(key), spec)} / {fmt(b.get(key), spec)}")
            else:
                cells.append(fmt(by.get((gait, t, f), {}).get(key), spec))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    fails = [
        f"{r['gait']} {r['terrain']} {r['f_hz']}: {'; '.join(r['failures'])}"
        for r in rows
        if r["failures"]
    ]
    if fails:
        lines += ["", "Failures: " + "; ".join(fails)]
    return "\n".join(lines)


def _plot(rows: list[dict], path: Path) -> None:
    plt = pyplot()
    columns = sorted(
        {(r["terrain"], r["f_hz"]) for r in rows}, key=lambda c: (c[0] != "flat", c[1])
    )
    by = {(r["gait"], r["terrain"], r["f_hz"]): r for r in rows}
    x = list(range(len(columns)))
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4))
    for k, (gait, color) in enumerate((("tumble", "tab:blue"), ("crawl", "tab:orange"))):
        xs = [i + (k - 0.5) * 0.38 for i in x]
        ours = [by.get((gait, t, f), {}).get("energy_kj") or 0.0 for t, f in columns]
        paper = [by.get((gait, t, f), {}).get("paper_energy_kj") for t, f in columns]
        speed = [by.get((gait, t, f), {}).get("speed_cm_s") or 0.0 for t, f in columns]
        ax.bar(xs, ours, width=0.36, color=color, label=f"{gait}, ours")
        px = [a for a, p in zip(xs, paper, strict=True) if p]
        ax.plot(
            px,
            [p for p in paper if p],
            "k_",
            ms=22,
            mew=3,
            label="paper (Table III)" if k == 0 else None,
        )
        bx.bar(xs, speed, width=0.36, color=color, label=f"{gait}, ours")
        bx.axhline(PAPER_SPEED_CM_S[gait], color=color, ls="--", lw=1, label=f"{gait}, paper")
    labels = [f"{t}\n{f:.2f} Hz" for t, f in columns]
    for a, title, unit in ((ax, "Energy of 2.5 m", "kJ"), (bx, "Speed", "cm/s")):
        a.set_xticks(x, labels)
        a.set_title(title)
        a.set_ylabel(unit)
        a.legend(fontsize=7, loc="best", framealpha=0.6)
    save(fig, path, dpi=110)


EXPERIMENT = Experiment(
    name=NAME,
    title="Energy: Table III, tumbling against crawling 2.5 m",
    plan=plan,
    run_trial=run_trial,
    summarise=summarise,
    report=report,
)
