"""The sim's tip contacts are geometry: a tip resting on a relief heightfield counts as touching
even when Bullet's contact cache of the last step holds no point for it."""

from __future__ import annotations

import numpy as np

from executor.experiments.trial import Setup, floor_grid, open_sim

START_XY = (1.0, 1.0)


def test_every_ground_tip_of_a_robot_at_rest_on_pebbles_touches():
    grid = floor_grid(
        size_m=(2.0, 2.0),
        start_xy_m=START_XY,
        ground={"class": "irregular", "preset": "pebbles", "seed": 3},
    )
    with open_sim(grid, Setup.load(), start_xy_m=START_XY, seed=3) as backend:
        world = backend.local.svc.world
        up = int(np.argmax(np.asarray(world.observe().tips_m)[:, 2]))
        seen = []
        for _ in range(50):  # 50 state periods at rest
            world.run(world.targets, 10)
            seen.append(world.contacts())
    touching = np.array(seen)
    ground = [limb for limb in range(4) if limb != up]
    assert touching[:, ground].all(), touching.mean(axis=0)
    assert not touching[:, up].any()  # the up tip is in the air
