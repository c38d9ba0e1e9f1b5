"""One Table II tumble up a slope, traced: where the hub and the tips go, which tips touch.

The robot spawns at the start of benchmarks/sim_terrain.py's ``slope_up`` strip (the slope
rises along +x) and tumbles over its uphill edge (edge 0) at the robot file's frequency; every
``--every`` state report prints the hub's and each tip's displacement along +x since the
start, the hub's rise and the tip contacts. ``--friction`` scales the floor's friction (the
experiments' perturbation), ``--stroke`` the right / left stroke. Not a fit: a trace to read.

    python benchmarks/sim_slope_tumble.py [--angle 7.5] [--friction 1.0] [--stroke 1.0]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import sim_terrain  # noqa: E402

from executor.experiments.trial import Perturbation, segment_run  # noqa: E402
from lattice_planner.lattice import Tumble  # noqa: E402


def trace(*, angle_deg: float, friction_scale: float, stroke: float | None) -> tuple[bool, list]:
    """(landed in the planned cell, every state report of the tumble, the first from rest)."""
    kit = sim_terrain.Kit.load()
    grid = sim_terrain.ground_grid("slope_up", angle_deg=angle_deg)
    gait = kit.setup.gait
    if stroke is not None:
        gait = replace(gait, tumble=replace(gait.tumble, stroke_scale=stroke))
    seen: list = []
    run = segment_run(
        Tumble(0),
        seed=1,
        grid=grid,
        start_xy_m=grid.start_xy_m,
        perturb=Perturbation(friction_scale=friction_scale),
        gait=gait,
        watch=seen.append,
        setup=kit.setup,
    )
    return run.landed, seen


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--angle", type=float, default=7.5, help="slope (deg)")
    ap.add_argument("--friction", type=float, default=1.0, help="floor friction scale")
    ap.add_argument("--stroke", type=float, default=None, help="[gait.tumble] stroke_scale")
    ap.add_argument("--every", type=int, default=8, help="print every N-th state report")
    a = ap.parse_args()
    landed, seen = trace(angle_deg=a.angle, friction_scale=a.friction, stroke=a.stroke)
    first = seen[0]  # the first report, one state period in: the robot still at rest
    hub0, tips0 = np.array(first.base_pos_m), np.array(first.tips_m)
    print(f"slope {a.angle:g} deg, friction x{a.friction:g}: landed in the planned cell: {landed}")
    print("| t (s) | hub dx (m) | hub rise (m) | tip dx, limbs 0-3 (m) | tips touching |")
    print("|---|---|---|---|---|")
    for s in seen[:: a.every]:
        tips = np.array(s.tips_m)
        dx = " ".join(f"{v:+.3f}" for v in tips[:, 0] - tips0[:, 0])
        touching = [k for k, c in enumerate(s.contacts or ()) if c]
        print(
            f"| {s.t_s - first.t_s:.2f} | {s.base_pos_m[0] - hub0[0]:+.3f} | "
            f"{s.base_pos_m[2] - hub0[2]:+.3f} | {dx} | {touching} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
