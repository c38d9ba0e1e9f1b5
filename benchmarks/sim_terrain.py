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
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from sim_trial import quiet_stdout  # noqa: E402

from executor.motion.config import load_gait  # noqa: E402
from executor.motion.segments import build_segment  # noqa: E402
from executor.robot.file import load_robot  # noqa: E402
from executor.run.config import load_executor_config  # noqa: E402
from executor.run.log import NullLog  # noqa: E402
from executor.run.observe import observe_state  # noqa: E402
from executor.run.runner import RunConfig, Runner  # noqa: E402
from executor.world.bridge import planner_config, world_from_map  # noqa: E402
from lattice_planner.lattice import CRAWL_VECTORS, Crawl, Pivot, State, Tumble, apply  # noqa: E402
from lattice_planner.maps.loader import load_map  # noqa: E402
from lattice_planner.plan import Goal  # noqa: E402
from lattice_planner.search.planner import Planner  # noqa: E402
from sim_backend.model import load_sim_config  # noqa: E402
from sim_backend.pybullet_world import BulletWorld  # noqa: E402
from support.local_sim import LocalSim  # noqa: E402

LIMITS_OFF = dict(
    tumble_up_max_deg=90.0, tumble_down_max_deg=90.0, crawl_max_deg=90.0, pivot_max_deg=90.0
)
STRIP = "bounds: [0.0, 0.0, {x1}, 2.0]\nresolution: 0.05\nstart: {{xy: [{x0}, 1.0]}}\n"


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


def run_ground(
    path: Path,
    goal_x: float,
    *,
    seed: int,
    robot,
    sim,
    gait,
    exe,
    cfg,
    friction: float | None = None,
    frequency_hz: float | None = None,
) -> dict:
    """One closed-loop run to the goal cell; the backend's energy and sim time (``friction``:
    the floor's, slopes included; default the bridge's 0.6)."""
    rng = np.random.default_rng(seed)
    sim = replace(
        sim,
        stiffness_scale=sim.stiffness_scale * float(rng.uniform(0.95, 1.05)),
        spawn_xy_jitter_m=0.005,
        spawn_yaw_jitter_rad=math.radians(3.0),
    )
    spec = world_from_map(path, config=cfg, **({"friction_flat": friction} if friction else {}))
    lattice = cfg.lattice
    start = State.from_tuple(spec.spawn_state)
    gx, gy = lattice.centroid(lattice.cell_at(goal_x, 1.0))
    planner = Planner.from_config(load_map(path), cfg)
    with quiet_stdout():
        world = BulletWorld(robot=robot, sim=sim, world=spec, seed=seed)
    try:
        world.spawn_from_world()
        backend = LocalSim.around(world)
        s0 = backend.svc.state()
        o0 = observe_state(s0, lattice=lattice, config=exe)
        runner = Runner(
            planner=planner,
            backend=backend,
            robot=robot,
            gait=gait,
            log=NullLog(),
            config=RunConfig(
                objective="energy",
                moves=("tumble", "pivot"),
                executor=exe,
                frequency_hz=frequency_hz,
            ),
        )
        t0 = time.perf_counter()
        res = runner.run(start, Goal(gx, gy), run_id="terrain")
        s1 = backend.svc.state()
        o1 = observe_state(s1, lattice=lattice, config=exe)
        c0 = o0.centroid_xy_m or lattice.centroid(start.cell)
        c1 = o1.centroid_xy_m or (math.nan, math.nan)
        return dict(
            reached=res.outcome == "reached",
            reason=res.reason,
            moves=res.moves_done,
            distance_m=float(math.dist(c0, c1)),
            sim_s=float(s1.t_s - s0.t_s),
            energy_j=float((s1.energy_j or 0.0) - (s0.energy_j or 0.0)),
            wall_s=time.perf_counter() - t0,
        )
    finally:
        world.close()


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
                runs.append(run_ground(path, goal_x, seed=args.seed + t, **kit))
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


def one_move(
    path: Path,
    move,
    *,
    seed: int,
    robot,
    sim,
    gait,
    exe,
    cfg,
    friction: float | None = None,
    frequency_hz: float | None = None,
) -> bool:
    """One segment from the map's start; whether the planned state is observed after it."""
    spec = world_from_map(path, config=cfg, **({"friction_flat": friction} if friction else {}))
    start = State.from_tuple(spec.spawn_state)
    with quiet_stdout():
        world = BulletWorld(robot=robot, sim=sim, world=spec, seed=seed)
    try:
        world.spawn_from_world()
        backend = LocalSim.around(world)
        seg = build_segment(
            run_id="slope",
            index=0,
            start=start,
            move=move,
            lattice=cfg.lattice,
            robot=robot,
            gait=gait,
            frequency_hz=frequency_hz,
        )
        out = backend.execute(seg, timeout_s=120.0, cancel=__import__("threading").Event())
        obs = observe_state(out.state, lattice=cfg.lattice, config=exe)
        return bool(obs.ok and obs.state == apply(start, move))
    finally:
        world.close()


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
            spec = world_from_map(path, config=kit["cfg"])
            start = State.from_tuple(spec.spawn_state)
            moves = {"pivot +1": Pivot(1), "pivot -1": Pivot(-1)}
            lat = kit["cfg"].lattice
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
                ok = [one_move(path, move, seed=args.seed + t, **kit) for t in range(args.trials)]
                print(f"| {label} | {angle:g} | {sum(ok)}/{len(ok)} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--angles", default="10,20,30")
    ap.add_argument("--part", default="runs,moves")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    args.angles = [float(a) for a in args.angles.split(",") if a]
    cfg = planner_config(None)
    cfg = replace(cfg, rates=replace(cfg.rates, **LIMITS_OFF))
    kit = dict(
        robot=load_robot(),
        sim=load_sim_config(),
        gait=load_gait(),
        exe=load_executor_config(),
        cfg=cfg,
    )
    for part in args.part.split(","):
        {"runs": part_runs, "moves": part_moves}[part](args, kit)


if __name__ == "__main__":
    main()
