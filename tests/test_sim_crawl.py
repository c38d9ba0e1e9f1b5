"""Real PyBullet (DIRECT): the eq. 7 crawl of [gait.crawl] (anchor and up limb circling, the
pneumatic plant shaping the bends) moves the robot one lattice vector into the planned cell,
in both mirror kinds of crawl, without turning it past the executor's yaw stop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_sim_tumble import LATTICE, play

from executor.run.config import load_executor_config
from executor.run.observe import observe_state
from lattice_planner.lattice import STANDARD_LIMBS, Crawl, State

START = State(0, 0, 0, STANDARD_LIMBS)


@pytest.mark.parametrize("to", [(1, 0, 0), (0, 1, 0)])  # the two mirror kinds (turn sign +-1)
def test_a_crawl_lands_in_the_planned_cell(to):
    events, w = play(START, Crawl(to))
    try:
        done = events[-1]
        assert done.kind == "segment_done" and done.state is not None
        exe = load_executor_config()
        obs = observe_state(done.state, lattice=LATTICE, config=exe)
        assert obs.ok, obs.reason
        assert obs.state == State(*to, START.limbs), obs.state.as_tuple()
        assert abs(obs.yaw_error_rad) < exe.yaw_stop_rad
        travel = np.subtract(LATTICE.centroid(to), LATTICE.centroid(START.cell))
        moved = np.asarray(obs.centroid_xy_m) - np.asarray(LATTICE.centroid(START.cell))
        # measured 0.46-0.47 m along (benchmarks/sim_moves.py); the old crawl made 0.31-0.36 m
        assert moved @ travel / np.linalg.norm(travel) > 0.35
        assert math.isfinite(done.state.energy_j or 0.0)
    finally:
        w.close()
