"""Pivot and crawl gaits in the simulator: does one segment land in the planned state?

From the standard pose (0, 0, 0, 1, 2, 3, 0) with the perturbations of sim_tumble_sweep.py,
one segment per trial ([gait.pivot] / [gait.crawl] of the robot file, open loop: a fixed
cycle count), classified by executor.run.observe. Footprint turn = mean change of the ground
tips' angles about their centroid (target +-120 deg for a pivot); residual yaw = the observed
yaw error change (modulo the lattice); centroid travel / along = translation of the footprint
centroid (and along the crawl direction; target a). Centroid error = distance from
the planned cell's centroid.

    python benchmarks/sim_moves.py [--trials 3] [--seed 2]
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim_trial import START, play_perturbed  # noqa: E402

from executor.motion.config import GaitConfig, load_gait  # noqa: E402
from executor.robot.file import load_robot  # noqa: E402
from executor.run.config import load_executor_config  # noqa: E402
from executor.world.bridge import planner_config  # noqa: E402
from lattice_planner.lattice import CRAWL_VECTORS, Crawl, Pivot  # noqa: E402
from sim_backend.model import load_sim_config  # noqa: E402


def play(move, *, rng, robot, sim, gait, lattice, exe) -> dict:
    t = play_perturbed(
        move, rng=rng, robot=robot, sim=sim, gait=gait, lattice=lattice, exe=exe, run_id="moves"
    )
    start = START
    planned = t.planned
    first = t.first
    last = t.last
    o0 = t.before
    o1 = t.after
    out = dict(
        ok=t.ok,
        got=o1.state.as_tuple() if o1.state else o1.status,
        seconds=t.segment.duration_s + t.segment.settle_s,
        wall=t.wall_s,
    )
    ground = [i for i in range(4) if i != start.up]
    c0 = first.tips_m[ground, :2].mean(axis=0)
    c1 = np.asarray(last.tips_m)[ground, :2].mean(axis=0)
    a0 = [math.atan2(*(first.tips_m[i, :2] - c0)[::-1]) for i in ground]
    a1 = [math.atan2(*(np.asarray(last.tips_m)[i, :2] - c1)[::-1]) for i in ground]
    out["turn_deg"] = math.degrees(
        float(np.angle(np.mean(np.exp(1j * (np.array(a1) - np.array(a0))))))
    )
    if isinstance(move, Crawl):
        d = np.subtract(lattice.centroid(planned.cell), lattice.centroid(start.cell))
        out["along_m"] = float((c1 - c0) @ d / np.linalg.norm(d))
    if o1.centroid_xy_m and o0.centroid_xy_m:
        out["err_m"] = float(
            np.linalg.norm(np.subtract(o1.centroid_xy_m, lattice.centroid(planned.cell)))
        )
        out["drift_m"] = float(np.linalg.norm(np.subtract(o1.centroid_xy_m, o0.centroid_xy_m)))
        out["yaw_res_deg"] = math.degrees(o1.yaw_error_rad - o0.yaw_error_rad)
    return out


def gait_of(args: argparse.Namespace) -> GaitConfig:
    """The robot file's gaits with the command line's cycle overrides."""
    gait = load_gait()
    if args.pivot_cycles is not None:
        gait = replace(gait, pivot=replace(gait.pivot, cycles=args.pivot_cycles))
    if args.crawl_cycles is not None:
        gait = replace(gait, crawl=replace(gait.crawl, cycles_per_step=args.crawl_cycles))
    return gait


def move_row(name: str, rows: list[dict]) -> str:
    """One move's trials as a table row."""
    ok = sum(r["ok"] for r in rows)
    err = np.array([r.get("err_m", np.nan) for r in rows])
    drift = np.array([r.get("drift_m", np.nan) for r in rows])
    yaw = np.array([r.get("yaw_res_deg", np.nan) for r in rows])
    turn = np.array([r.get("turn_deg", np.nan) for r in rows])
    along = np.array([r.get("along_m", np.nan) for r in rows])
    bad = sorted({str(r["got"]) for r in rows if not r["ok"]})
    along_mean = np.nanmean(along) if np.isfinite(along).any() else float("nan")
    return (
        f"| {name} | {ok}/{len(rows)} | {np.nanmean(err):.3f} (max {np.nanmax(err):.3f}) | "
        f"{np.nanmean(drift):.3f} | {along_mean:.3f} | "
        f"{np.nanmean(turn):+.1f} +- {np.nanstd(turn):.1f} | "
        f"{np.nanmean(yaw):+.1f} +- {np.nanstd(yaw):.1f} | "
        f"{rows[0]['seconds']:.1f} | "
        f"{np.mean([r['wall'] for r in rows]):.1f} |" + (f" got {', '.join(bad)}" if bad else "")
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--pivot-cycles", type=float, default=None, help="override [gait.pivot] cycles")
    ap.add_argument(
        "--crawl-cycles", type=float, default=None, help="override [gait.crawl] cycles_per_step"
    )
    ap.add_argument("--only", choices=("pivot", "crawl"), default=None)
    args = ap.parse_args()
    robot, sim, exe = load_robot(), load_sim_config(), load_executor_config()
    gait = gait_of(args)
    lattice = planner_config().lattice
    rng = np.random.default_rng(args.seed)
    moves = [] if args.only == "crawl" else [("pivot +1", Pivot(1)), ("pivot -1", Pivot(-1))]
    if args.only != "pivot":
        moves += [(f"crawl {dm:+d},{dn:+d}", Crawl((dm, dn, 0))) for dm, dn in CRAWL_VECTORS]
    print(
        f"{args.trials} trials per move, lattice side {lattice.side_m} m; "
        f"pivot cycles {gait.pivot.cycles:g}, "
        f"crawl cycles/step {gait.crawl.cycles_per_step:g}"
    )
    print(
        "| move | success | centroid error vs planned (m) | centroid travel (m) | along (m) "
        "| footprint turn (deg) | "
        "residual yaw (deg) | segment s | wall s |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name, move in moves:
        rows = [
            play(move, rng=rng, robot=robot, sim=sim, gait=gait, lattice=lattice, exe=exe)
            for _ in range(args.trials)
        ]
        print(move_row(name, rows), flush=True)


if __name__ == "__main__":
    main()
