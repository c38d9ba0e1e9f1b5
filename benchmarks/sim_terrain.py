"""The terrain cost model's measurements: runs over slopes and relief, and moves on slopes.

Part 1, runs (closed loop, the real Runner and Planner, the PyBullet sim in process): a strip
2 m wide, the robot 2 m along +x from its start (tumbles, pivots for yaw trims), on

- flat: the lab floor;
- slope_up / slope_down at ANGLES: the whole strip a slope rising along +x / -x;
- cluttered: a 2 m patch of bumps under a sheet (3 cm every 15 cm), start and goal off it;
- irregular: a 2 m patch of each natural preset (sand, pebbles, grass), seeded per trial.

Each run reports success (reached the goal cell), the centroid's horizontal travel, sim time,
the backend's eq. 9 energy (the sim's pneumatic plant); energy per metre and speed are taken
over the runs that reached. The planner's slope limits are lifted (90 deg) so that the sim,
not the model, decides.

Part 2, moves on slopes: one tumble and one crawl (up, down and across the slope) and one pivot
from a cell on a slope of each angle (the robot spawned and settled there), open loop (the
segment alone), classified by executor.run.observe: success = the planned state observed.

    python benchmarks/sim_terrain.py [--trials 2] [--angles 10,20,30] [--part runs,moves]
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import threading
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from executor.experiments.trial import Setup, goal_run, open_sim  # noqa: E402
from executor.motion.segments import build_segment  # noqa: E402
from executor.robot.file import load_robot  # noqa: E402
from executor.run.observe import observe_state  # noqa: E402
from executor.world.bridge import world_from_map  # noqa: E402
from lattice_planner.lattice import CRAWL_VECTORS, Crawl, Pivot, State, Tumble, apply  # noqa: E402
from lattice_planner.maps.loader import load_map  # noqa: E402

STRIP = "bounds: [0.0, 0.0, {x1}, 2.0]\nresolution: 0.05\nstart: {{xy: [{x0}, 1.0]}}\n"


@dataclass(frozen=True)
class Kit:
    """The experiments' setup with the planner's slope limits lifted, and the robot."""

    setup: Setup
    robot: object

    @property
    def exe(self):
        return self.setup.executor

    @classmethod
    def load(cls) -> Kit:
        base = Setup.load()
        rates = base.config.rates.without_slope_limits()
        return cls(
            setup=replace(base, config=replace(base.config, rates=rates)), robot=load_robot()
        )


def ground_yaml(name: str, *, angle_deg: float = 0.0, seed: int = 0) -> tuple[str, float, float]:
    """(world YAML, start x, goal x) of one ground."""
    if name == "flat":
        return STRIP.format(x1=3.0, x0=0.5), 0.5, 2.5
    if name == "slope_up":
        body = f"slopes:\n  - {{box: [0.2, 0.0, 3.2, 2.0], angle_deg: {angle_deg}}}\n"
        return STRIP.format(x1=3.2, x0=0.6) + body, 0.6, 2.6
    if name == "slope_down":
        body = (
            f"slopes:\n  - {{box: [0.0, 0.0, 3.0, 2.0], angle_deg: {angle_deg}, "
            "heading_deg: 180}\n"
        )
        return STRIP.format(x1=3.2, x0=0.6) + body, 0.6, 2.6
    if name == "cluttered":
        body = (
            "terrain:\n  - {class: cluttered, box: [0.9, 0.0, 2.9, 2.0], bump_height_m: 0.03, "
            f"spacing_m: 0.15, seed: {seed}}}\n"
        )
        return STRIP.format(x1=3.8, x0=0.55) + body, 0.55, 3.3
    preset = name.split(":")[1]
    body = (
        f"terrain:\n  - {{class: irregular, preset: {preset}, box: [0.9, 0.0, 2.9, 2.0], "
        f"seed: {seed}}}\n"
    )
    return STRIP.format(x1=3.8, x0=0.55) + body, 0.55, 3.3


def ground_grid(name: str, *, angle_deg: float = 0.0, seed: int = 0):
    """The occupancy grid of one ground (``ground_yaml`` written to a temporary file and
    loaded as the CLI would)."""
    yaml, _, _ = ground_yaml(name, angle_deg=angle_deg, seed=seed)
    path = Path(tempfile.mkdtemp()) / f"{name}.yaml"
    path.write_text(yaml, encoding="utf-8")
    return load_map(path)


def run_ground(
    path: Path,
    goal_x: float,
    *,
    seed: int,
    setup: Kit,
    frequency_hz: float | None = None,
) -> dict:
    """One closed-loop run to the goal cell (the experiments' goal-run helper, its seeded
    perturbations); the backend's energy and sim time."""
    grid = load_map(path)
    out = goal_run(
        grid=grid,
        start_xy_m=grid.start_xy_m,
        goal_xy_m=(goal_x, 1.0),
        seed=seed,
        moves=("tumble", "pivot"),
        frequency_hz=frequency_hz,
        setup=setup.setup,
        perturb=True,
    )
    return {
        "reached": out["success"],
        "reason": out["reason"],
        "moves": out["moves_done"],
        "distance_m": out["net_m"],
        "sim_s": out["time_s"],
        "energy_j": out["energy_j"],
        "wall_s": out["run_wall_s"],
    }


def summary(name: str, runs: list[dict]) -> dict:
    ok = [r for r in runs if r["reached"]]
    dist = sum(r["distance_m"] for r in ok)
    return dict(
        ground=name,
        trials=len(runs),
        reached=len(ok),
        j_per_m=sum(r["energy_j"] for r in ok) / dist if dist > 0 else math.nan,
        s_per_m=sum(r["sim_s"] for r in ok) / dist if dist > 0 else math.nan,
        moves=float(np.mean([r["moves"] for r in runs])),
        reasons=sorted({r["reason"] for r in runs if not r["reached"]}),
        wall_s=sum(r["wall_s"] for r in runs),
    )


def part_runs(args, kit) -> None:
    grounds = [("flat", 0.0)]
    grounds += [("slope_up", a) for a in args.angles] + [("slope_down", a) for a in args.angles]
    grounds += [("cluttered", 0.0), ("irregular:sand", 0.0), ("irregular:pebbles", 0.0)]
    grounds += [("irregular:grass", 0.0)]
    print(
        "| ground | angle (deg) | reached | J/m | s/m | cm/s | J/m vs flat | s/m vs flat "
        "| moves | failures | wall (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    flat = None
    with tempfile.TemporaryDirectory() as tmp:
        for name, angle in grounds:
            runs = []
            for t in range(args.trials):
                text, _, goal_x = ground_yaml(name, angle_deg=angle, seed=t)
                path = Path(tmp) / f"g{t}.yaml"
                path.write_text(text)
                runs.append(run_ground(path, goal_x, seed=args.seed + t, setup=kit))
            s = summary(name, runs)
            flat = s if name == "flat" else flat
            rel_e = s["j_per_m"] / flat["j_per_m"] if flat else math.nan
            rel_t = s["s_per_m"] / flat["s_per_m"] if flat else math.nan
            print(
                f"| {name} | {angle:g} | {s['reached']}/{s['trials']} | {s['j_per_m']:.0f} | "
                f"{s['s_per_m']:.2f} | {100 / s['s_per_m']:.1f} | {rel_e:.3f} | {rel_t:.3f} | "
                f"{s['moves']:.1f} | {', '.join(s['reasons'])} | {s['wall_s']:.0f} |",
                flush=True,
            )


def one_move(path: Path, move, *, seed: int, setup: Kit, frequency_hz=None) -> bool:
    """One segment from the map's start; whether the planned state is observed after it."""
    grid = load_map(path)
    cfg = setup.setup.config
    backend = open_sim(grid, setup.setup, start_xy_m=grid.start_xy_m, seed=seed)
    with backend:
        start = observe_state(backend.latest_state(), lattice=cfg.lattice, config=setup.exe).state
        seg = build_segment(
            run_id="slope",
            index=0,
            start=start,
            move=move,
            lattice=cfg.lattice,
            robot=setup.robot,
            gait=setup.setup.gait,
            frequency_hz=frequency_hz,
        )
        out = backend.execute(seg, timeout_s=120.0, cancel=threading.Event())
        obs = observe_state(out.state, lattice=cfg.lattice, config=setup.exe)
        return bool(obs.ok and obs.state == apply(start, move))


def part_moves(args, kit) -> None:
    """Crawls up / down / across and pivots on slopes (the start cell on the slope)."""
    print("| move | angle (deg) | success |")
    print("|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for angle in [0.0, *args.angles]:
            text = STRIP.format(x1=3.2, x0=1.6) + (
                f"slopes:\n  - {{box: [0.0, 0.0, 3.2, 2.0], angle_deg: {angle}}}\n" if angle else ""
            )
            path = Path(tmp) / "s.yaml"
            path.write_text(text)
            spec = world_from_map(path, config=kit.setup.config)
            start = State.from_tuple(spec.spawn_state)
            moves = {"pivot +1": Pivot(1), "pivot -1": Pivot(-1)}
            lat = kit.setup.config.lattice
            for k in range(3):
                to = apply(start, Tumble(k)).cell
                dx = lat.centroid(to)[0] - lat.centroid(start.cell)[0]
                kind = "up" if dx > 0.05 else "down" if dx < -0.05 else "across"
                moves[f"tumble {kind} (edge {k})"] = Tumble(k)
            for dm, dn in CRAWL_VECTORS:
                to = (start.m + dm, start.n + dn, start.p)
                dx = lat.centroid(to)[0] - lat.centroid(start.cell)[0]
                kind = "up" if dx > 0.05 else "down" if dx < -0.05 else "across"
                moves[f"crawl {kind} {dm:+d},{dn:+d}"] = Crawl(to)
            for label, move in moves.items():
                ok = [
                    one_move(path, move, seed=args.seed + t, setup=kit) for t in range(args.trials)
                ]
                print(f"| {label} | {angle:g} | {sum(ok)}/{len(ok)} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--angles", default="10,20,30")
    ap.add_argument("--part", default="runs,moves")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    args.angles = [float(a) for a in args.angles.split(",") if a]
    kit = Kit.load()
    for part in args.part.split(","):
        {"runs": part_runs, "moves": part_moves}[part](args, kit)


if __name__ == "__main__":
    main()
