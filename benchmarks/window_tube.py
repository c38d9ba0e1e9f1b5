"""Where the tumble window's upper edge falls against the supply tube's length.

The tube ITV -> muscle is the one plant constant the paper does not give ("long tubes"); the
robot file's 2.0 m is an estimate (docs/pneumatics.md). This prints, for each tube length,
the tumble success at each frequency (the window experiment's trial: one Table II tumble from
rest on an open floor, perturbed, edges 0, 1, 2 in turn, judged once the robot has come to
rest) and the upper edge (the first frequency above 0.75 Hz below 50 %), beside the rig's
0.90 Hz. Nothing here changes the robot file: it is a sensitivity, not a fit.

    python benchmarks/window_tube.py [--tubes 1,2,3,5] [--freqs 0.8,0.85,...] [--trials 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from executor.experiments import window  # noqa: E402
from executor.experiments.base import Trial, seeded  # noqa: E402
from executor.experiments.trial import Setup, floor_grid, segment_run  # noqa: E402
from executor.robot.file import load_robot  # noqa: E402
from executor.robot.pneumatic.plant import PneumaticPlant  # noqa: E402
from lattice_planner.lattice import Tumble  # noqa: E402

RIG_EDGE_HZ = 0.90


def success(setup: Setup, *, f_hz: float, trials: int, seed: int) -> float:
    """Share of ``trials`` window trials at ``f_hz`` that land in the planned cell."""
    grid = floor_grid(size_m=(2.4, 2.4), start_xy_m=window.START_XY)
    landed = 0
    # the window experiment's seeds: trial k of every cell sees the same perturbation
    for trial in seeded([Trial(window.NAME, (), i, 0) for i in range(trials)], seed):
        run = segment_run(
            Tumble(trial.index % 3),
            seed=trial.seed,
            grid=grid,
            start_xy_m=window.START_XY,
            frequency_hz=f_hz,
            pneumatic=setup.pneumatic,
            setup=setup,
        )
        landed += run.landed
    return landed / trials


def row(setup: Setup, *, freqs: list[float], trials: int, seed: int) -> tuple[list[float], str]:
    rates = [success(setup, f_hz=f, trials=trials, seed=seed) for f in freqs]
    above = [f for f, r in zip(freqs, rates, strict=True) if f > 0.75 and r < 0.5]
    return rates, f"{min(above):.2f}" if above else f"> {freqs[-1]:.2f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tubes", default="1,2,3,5", help="tube lengths (m)")
    ap.add_argument("--freqs", default="0.8,0.85,0.9,0.95,1.0,1.05,1.1,1.15,1.2")
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--seed", type=int, default=7)
    a = ap.parse_args(argv)
    tubes = [float(x) for x in a.tubes.split(",")]
    freqs = [float(x) for x in a.freqs.split(",")]
    base = Setup.load()
    t0 = time.monotonic()
    print(f"tumble success against frequency and tube length ({a.trials} trials a cell)\n")
    heads = " | ".join(f"{f:.2f} Hz" for f in freqs)
    print(f"| tube (m) | tau (ms) | {heads} | upper edge (Hz) | rig |")
    print("|---|---|" + "---|" * len(freqs) + "---|---|")
    for length in tubes:
        pneu = dataclasses.replace(base.pneumatic, tube_length_m=length)
        setup = dataclasses.replace(base, pneumatic=pneu)
        rates, edge = row(setup, freqs=freqs, trials=a.trials, seed=a.seed)
        cells = " | ".join(f"{r:.2f}" for r in rates)
        tau_ms = 1e3 * PneumaticPlant.build(load_robot(base.robot_file), pneu).tube_tau_s
        print(f"| {length:g} | {tau_ms:.0f} | {cells} | {edge} | {RIG_EDGE_HZ:.2f} |", flush=True)
    print(f"\n{time.monotonic() - t0:.0f} s wall")
    return 0


if __name__ == "__main__":
    sys.exit(main())
