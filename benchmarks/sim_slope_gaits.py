"""Can any tumble of the Table II family climb a slope? A random search of its parameters.

One tumble over the uphill edge (benchmarks/sim_terrain.py's ``slope_up`` strip, the robot
spawned and settled on the slope, the real sim with the pneumatic plant), for the robot file's
gait and for ``--samples`` gaits drawn at random: frequency, the head's, the tail's two and the
sides' bend ceilings, the sides' sweep and the rise envelope's peak, each uniform over the
range below (the Table II shape kept: which limb bends where and when). Success = the planned
cell observed after the move; ``hub dx`` = the hub's travel up the slope (negative: it slid
down). Per slope and friction: how many gaits climbed, and the best few. Not a tuning: a map
of where the gait family can go (docs/terrain.md).

    python benchmarks/sim_slope_gaits.py [--angles 10,15,30] [--samples 100] [--friction 1.0]
"""

from __future__ import annotations

import argparse
import random
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import sim_terrain  # noqa: E402

from executor.experiments.trial import Perturbation, segment_run  # noqa: E402
from lattice_planner.lattice import Tumble  # noqa: E402

#: each drawn parameter's range (the robot file's value for the first row of every table)
RANGES = {
    "frequency_hz": (0.25, 1.0),
    "head_phi_rad": (0.5, 2.6),
    "tail_phi_first_rad": (0.0, 1.8),
    "tail_phi_second_rad": (0.0, 1.6),
    "side_phi_rad": (0.3, 2.2),
    "side_sweep_rad": (0.3, 3.1),
    "rise_peak": (0.3, 0.9),
}

_KIT: sim_terrain.Kit | None = None
_GRIDS: dict[float, object] = {}


def _grid(angle_deg: float):
    if angle_deg not in _GRIDS:
        _GRIDS[angle_deg] = sim_terrain.ground_grid("slope_up", angle_deg=angle_deg)
    return _GRIDS[angle_deg]


def climb(job: tuple[dict, float, float]) -> dict:
    """One uphill tumble with the tumble parameters ``params`` on a slope of ``angle`` deg at
    ``friction`` x the floor's friction: landed, hub travel up the slope, energy."""
    global _KIT
    params, angle, friction = job
    if _KIT is None:
        _KIT = sim_terrain.Kit.load()
    gait = _KIT.setup.gait
    gait = replace(gait, tumble=replace(gait.tumble, **params))
    grid = _grid(angle)
    run = segment_run(
        Tumble(0),
        seed=1,
        grid=grid,
        start_xy_m=grid.start_xy_m,
        perturb=Perturbation(friction_scale=friction),
        gait=gait,
        setup=_KIT.setup,
    )
    return {
        "params": params,
        "landed": bool(run.landed),
        "hub_dx_m": run.end_xy_m[0] - run.start_xy_m[0],
        "energy_j": run.energy_j,
    }


def draw(rng: random.Random) -> dict:
    return {k: round(rng.uniform(lo, hi), 3) for k, (lo, hi) in RANGES.items()}


def table(angle: float, friction: float, results: list[dict], *, best: int) -> None:
    climbed = sum(r["landed"] for r in results[1:])
    own = results[0]
    print(
        f"\n### {angle:g} deg, friction x{friction:g}: {climbed}/{len(results) - 1} drawn gaits "
        f"climbed; the robot file's gait: {'climbed' if own['landed'] else 'failed'}, "
        f"hub dx {own['hub_dx_m']:+.3f} m"
    )
    print("| climbed | hub dx (m) | energy (J) | " + " | ".join(RANGES) + " |")
    print("|---" * (3 + len(RANGES)) + "|")
    for r in sorted(results[1:], key=lambda r: -r["hub_dx_m"])[:best]:
        cells = " | ".join(f"{r['params'][k]:g}" for k in RANGES)
        print(f"| {r['landed']} | {r['hub_dx_m']:+.3f} | {r['energy_j']:.0f} | {cells} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--angles", default="10,15,30", help="slopes (deg), comma separated")
    ap.add_argument("--samples", type=int, default=100, help="gaits drawn per slope")
    ap.add_argument("--friction", type=float, default=1.0, help="floor friction scale")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--best", type=int, default=5, help="rows shown per slope")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    rng = random.Random(a.seed)
    print(f"ranges: {RANGES}")
    with ProcessPoolExecutor(a.workers) as pool:
        for angle in (float(x) for x in a.angles.split(",")):
            jobs = [({}, angle, a.friction)] + [
                (draw(rng), angle, a.friction) for _ in range(a.samples)
            ]
            table(angle, a.friction, list(pool.map(climb, jobs)), best=a.best)
    return 0


if __name__ == "__main__":
    sys.exit(main())
