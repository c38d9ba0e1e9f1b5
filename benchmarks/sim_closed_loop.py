"""Experiment 3: straight, curvilinear and cluttered runs of real plans, closed loop, in the sim.

One table, one row per (scenario, control, frequency), a few perturbed runs per row:

- straight: an open 4.5 m x 3 m floor, start = the cell holding (0.7, 1.3), goal = the centroid of
  the cell 5 lattice sides along e1 (10 tumbles, a straight zig-zag);
- curvilinear: a 4 m x 3 m floor with a round drum (r 0.5 m, a 16-gon) between the start
  (0.7, 1.5) and the goal (3.3, 1.5): the plan arcs around it (16 tumbles);
- cluttered: the embedded default map (lattice_planner.maps.loader.default_map_path()) from its
  start (0.7, 0.7) to (4.4, 2.6), between the crate, the rock and the table of the west room
  (22 tumbles; the whole room is run by `tumble demo`).

Every run: the executor's real Runner (executor.run.runner: plan from the observed state, one move,
observe, landing control and yaw trims, replan) and the real lattice_planner Planner with
executor.world.bridge.planner_config(None) (the robot file's lattice, 0.10 m inflation), moves
tumble/pivot/crawl and objective energy (what `tumble serve` uses by default; pivots allowed, so
yaw trims can run), driving the PyBullet sim through an in-process BackendPort (LocalSim) around
sim_backend.service.SimService (the process's code minus Zenoh). Control "landing" is the robot
file's [executor]; "no landing" sets landing_gain = 0; "open loop" follows the first plan blindly.
Perturbations per run (the same sequence in every row): spawn yaw +-3 deg, xy sigma 5 mm, floor
friction x U(0.9, 1.1), joint stiffness x U(0.95, 1.05).

    python benchmarks/sim_closed_loop.py [--runs 3] [--freqs 0.75] [--straight-freqs 0.45]
        [--scenarios straight,curvilinear,cluttered] [--landing-off straight,cluttered]
        [--open-loop] [--stroke-scale S]
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim_trial import quiet_stdout  # noqa: E402

from executor.experiments.backends import InProcessBackend  # noqa: E402
from executor.motion.config import load_gait  # noqa: E402
from executor.robot.file import load_robot  # noqa: E402
from executor.run.config import ExecutorConfig, load_executor_config  # noqa: E402
from executor.run.log import NullLog  # noqa: E402
from executor.run.observe import observe_state  # noqa: E402
from executor.run.runner import RunConfig, Runner  # noqa: E402
from executor.world.bridge import planner_config, world_from_map  # noqa: E402
from lattice_planner.lattice import Lattice, State  # noqa: E402
from lattice_planner.maps.loader import default_map_path, load_map  # noqa: E402
from lattice_planner.plan import Goal  # noqa: E402
from lattice_planner.search.planner import Planner  # noqa: E402
from sim_backend.local import LocalSim  # noqa: E402  (the tumble.backends entry point "sim")
from sim_backend.model import load_sim_config  # noqa: E402
from sim_backend.pybullet_world import BulletWorld  # noqa: E402

MOVES = ("tumble", "pivot", "crawl")
OBJECTIVE = "energy"
STRAIGHT_YAML = (
    "bounds: [0.0, 0.0, 4.5, 3.0]\nresolution: 0.05\nstart: {xy: [0.7, 1.3], limbs: [1, 2, 3, 0]}\n"
)


def _drum_yaml(cx: float = 2.0, cy: float = 1.5, r: float = 0.5, n: int = 16) -> str:
    ring = ", ".join(
        f"[{cx + r * math.cos(2 * math.pi * k / n):.3f}, "
        f"{cy + r * math.sin(2 * math.pi * k / n):.3f}]"
        for k in range(n)
    )
    return (
        "bounds: [0.0, 0.0, 4.0, 3.0]\nresolution: 0.05\n"
        f"obstacles:\n  - {{name: drum, polygon: [{ring}]}}\n"
        "start: {xy: [0.7, 1.5], limbs: [1, 2, 3, 0]}\ngoal: [3.3, 1.5]\n"
    )


@dataclass(frozen=True)
class Scenario:
    name: str
    map_yaml: str | None  # a world YAML written to a temporary file, or None for map_path
    map_path: Path | None
    #: the goal point from the lattice and the start state (the goal is the centroid of its cell)
    goal_xy: Callable[[Lattice, State], tuple[float, float]]


SCENARIOS = {
    "straight": Scenario(
        "straight", STRAIGHT_YAML, None, lambda lat, s: lat.centroid((s.m + 5, s.n, s.p))
    ),
    "curvilinear": Scenario("curvilinear", _drum_yaml(), None, lambda lat, s: (3.3, 1.5)),
    "cluttered": Scenario("cluttered", None, default_map_path(), lambda lat, s: (4.4, 2.6)),
}


def plan_path_m(plan, lattice: Lattice) -> float:
    """Length of the plan's centroid polyline (m)."""
    c = [lattice.centroid(s.cell) for s in plan.states]
    return float(sum(math.dist(a, b) for a, b in zip(c, c[1:], strict=False)))


def one_run(
    *,
    scenario: Scenario,
    map_path: Path,
    f: float,
    closed: bool,
    rng,
    robot,
    sim,
    gait,
    exe: ExecutorConfig,
    cfg,
) -> dict:
    sim = _perturbed(sim, rng)
    spec = world_from_map(
        map_path,
        config=cfg,
        friction_flat=sim.floor_friction,
        friction_natural=sim.natural_friction,
    )
    lattice = cfg.lattice
    start = State.from_tuple(spec.spawn_state)
    gx, gy = lattice.centroid(lattice.cell_at(*scenario.goal_xy(lattice, start)))
    goal = Goal(gx, gy)
    planner = Planner.from_config(load_map(map_path), cfg)
    first = planner.plan(
        start, goal, moves=MOVES, objective=OBJECTIVE, timeout_s=exe.plan_timeout_s
    )
    with quiet_stdout():
        world = BulletWorld(robot=robot, sim=sim, world=spec, seed=int(rng.integers(1 << 30)))
    try:
        world.spawn_from_world()
        backend = InProcessBackend(LocalSim.around(world))
        log = NullLog(keep=100_000)
        runner = Runner(
            planner=planner,
            backend=backend,
            robot=robot,
            gait=gait,
            log=log,
            config=RunConfig(
                objective=OBJECTIVE, moves=MOVES, frequency_hz=f, closed_loop=closed, executor=exe
            ),
        )
        t0 = time.perf_counter()
        res = runner.run(start, goal, run_id=scenario.name)
        wall = time.perf_counter() - t0
        obs = observe_state(backend.latest_state(), lattice=lattice, config=exe)
        return _figures(res, obs, log=log, first=first, start=start, goal=goal, lattice=lattice) | {
            "sim_s": backend.sim_s,
            "wall_s": wall,
        }
    finally:
        world.close()


def _perturbed(sim, rng):
    """The run's perturbations: friction x U(0.9, 1.1) (flat and natural alike), stiffness x
    U(0.95, 1.05), spawn xy sigma 5 mm and yaw +-3 deg."""
    k_fric = float(rng.uniform(0.9, 1.1))
    return replace(
        sim,
        floor_friction=sim.floor_friction * k_fric,
        natural_friction=sim.natural_friction * k_fric,
        stiffness_scale=sim.stiffness_scale * float(rng.uniform(0.95, 1.05)),
        spawn_xy_jitter_m=0.005,
        spawn_yaw_jitter_rad=math.radians(3.0),
    )


def _figures(res, obs, *, log, first, start, goal, lattice) -> dict:
    """One run's outcome, moves, trims, escapes, path lengths and final centroid error."""
    c = obs.centroid_xy_m or (math.nan, math.nan)
    kinds = [e["event"] for e in log.events]
    return dict(
        reached=res.outcome == "reached",
        reason=res.reason,
        moves=res.moves_done,
        planned=res.moves_planned,
        trims=kinds.count("trim"),
        escapes=kinds.count("escape"),
        path_m=plan_path_m(first, lattice),
        line_m=math.dist(lattice.centroid(start.cell), (goal.x_m, goal.y_m)),
        err_m=float(math.hypot(c[0] - goal.x_m, c[1] - goal.y_m)),
    )


HEADER = (
    "| scenario | control | f (Hz) | runs | reached | moves used / planned | trims / escapes | "
    "plan path (m) | straight line (m) | sim time (s) | speed along plan (m/s) | (cm/s) | "
    "net speed (m/s) | final centroid error (m) | wall (s) | failures |"
)


def row(scenario: str, control: str, f: float, runs: list[dict]) -> str:
    ok = [r for r in runs if r["reached"]]  # time and speeds: the runs that reached
    mean = lambda key, rs=runs: float(np.mean([r[key] for r in rs])) if rs else math.nan  # noqa: E731
    speed = float(np.mean([r["path_m"] / r["sim_s"] for r in ok])) if ok else math.nan
    net = float(np.mean([r["line_m"] / r["sim_s"] for r in ok])) if ok else math.nan
    fails = sorted({r["reason"] for r in runs if not r["reached"]})
    err = [r["err_m"] for r in runs if math.isfinite(r["err_m"])]
    return (
        f"| {scenario} | {control} | {f:.2f} | {len(runs)} | {len(ok)}/{len(runs)} | "
        f"{mean('moves'):.1f} / {mean('planned'):.0f} | "
        f"{mean('trims'):.1f} / {mean('escapes'):.1f} | "
        f"{mean('path_m'):.2f} | {mean('line_m'):.2f} | {_num(mean('sim_s', ok), '.1f')} | "
        f"{_num(speed, '.3f')} | {_num(100 * speed, '.1f')} | {_num(net, '.3f')} | "
        f"{_num(float(np.mean(err)) if err else math.nan, '.3f')} | "
        f"{sum(r['wall_s'] for r in runs):.0f} | {', '.join(fails)} |"
    )


def _num(value: float, spec: str) -> str:
    return format(value, spec) if math.isfinite(value) else "-"


def _names(text: str) -> list[str]:
    names = [s.strip() for s in text.split(",") if s.strip()]
    bad = [n for n in names if n not in SCENARIOS]
    if bad:
        raise SystemExit(f"unknown scenario {bad[0]!r} (known: {', '.join(SCENARIOS)})")
    return names


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=3, help="perturbed runs (seeds) per row")
    ap.add_argument("--freqs", default="0.75", help="frequencies of every scenario (Hz)")
    ap.add_argument(
        "--straight-freqs",
        default="0.45",
        help="extra frequencies of the straight run ('' for none)",
    )
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument(
        "--landing-off",
        default="straight,cluttered",
        help="scenarios also run with [executor] landing_gain = 0 ('' for none)",
    )
    ap.add_argument(
        "--open-loop", action="store_true", help="also run the straight scenario open loop"
    )
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument(
        "--stroke-scale", type=float, default=None, help="override [gait.tumble] stroke_scale"
    )
    return ap


def _scenario_rows(name: str, map_path: Path, *, args, freqs, models: dict) -> None:
    """Print the rows of one scenario: every frequency x control variant, ``args.runs`` runs."""
    exe = models["exe"]
    variants = [("landing", exe, True)]
    if name in set(_names(args.landing_off)):
        variants.append(("no landing", replace(exe, landing_gain=0.0), True))
    if args.open_loop and name == "straight":
        variants.append(("open loop", exe, False))
    for f in freqs:
        for control, ex, closed in variants:
            rng = np.random.default_rng(args.seed)
            runs = [
                one_run(
                    scenario=SCENARIOS[name],
                    map_path=map_path,
                    f=f,
                    closed=closed,
                    rng=rng,
                    robot=models["robot"],
                    sim=models["sim"],
                    gait=models["gait"],
                    exe=ex,
                    cfg=models["cfg"],
                )
                for _ in range(args.runs)
            ]
            print(row(name, control, f, runs), flush=True)


def main() -> None:
    args = _parser().parse_args()
    gait, exe = load_gait(), load_executor_config()
    if args.stroke_scale is not None:
        gait = replace(gait, tumble=replace(gait.tumble, stroke_scale=args.stroke_scale))
    cfg = planner_config(None)
    models = dict(robot=load_robot(), sim=load_sim_config(), gait=gait, exe=exe, cfg=cfg)
    freqs = [float(x) for x in args.freqs.split(",") if x.strip()]
    straight_freqs = freqs + [float(x) for x in args.straight_freqs.split(",") if x.strip()]
    print(
        f"closed-loop runs, {args.runs} runs per row, stroke_scale {gait.tumble.stroke_scale:g}, "
        f"landing_gain {exe.landing_gain:g}, "
        f"yaw trims from {math.degrees(exe.yaw_correct_rad):.0f} deg, "
        f"inflation {cfg.inflation_m:g} m, moves {'/'.join(MOVES)}, objective {OBJECTIVE}"
    )
    print(HEADER)
    print("|" + "---|" * HEADER.count(" | ") + "---|")
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for name in _names(args.scenarios):
            scn = SCENARIOS[name]
            map_path = scn.map_path
            if scn.map_yaml is not None:
                map_path = Path(tmp) / f"{name}.yaml"
                map_path.write_text(scn.map_yaml)
            fs = straight_freqs if name == "straight" else freqs
            _scenario_rows(name, map_path, args=args, freqs=fs, models=models)
    print(f"total wall time {time.perf_counter() - t_all:.0f} s", flush=True)


if __name__ == "__main__":
    main()
