"""executor.world.bridge (map -> WorldSpec) and sim_backend.pybullet_world.

The built world, the spawn.
"""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from executor.robot.file import load_robot
from executor.robot.model import limb_mount_rotation
from executor.run.config import load_executor_config
from executor.run.observe import observe_state
from executor.world.bridge import merge_rectangles, planner_config, world_from_map
from lattice_planner.errors import OffMap, StartBlocked
from lattice_planner.lattice import State
from sim_backend.model import arc_point, bend_to_joints, load_sim_config, tip_offset_m
from sim_backend.pybullet_world import BulletWorld
from sim_backend.service import robot_state

ROBOT = load_robot()
SIM = load_sim_config()
DEFAULT_MAP = "maps/default.yaml"


@pytest.fixture(scope="module")
def default_world():
    spec = world_from_map(DEFAULT_MAP)
    w = BulletWorld(robot=ROBOT, sim=SIM, world=spec)
    w.spawn_from_world()
    yield spec, w
    w.close()


def test_merge_rectangles_covers_exactly_and_disjointly():
    rng = np.random.default_rng(3)
    for _ in range(20):
        mask = rng.random((17, 23)) < 0.4
        cover = np.zeros(mask.shape, dtype=int)
        for i0, j0, i1, j1 in merge_rectangles(mask):
            cover[j0:j1, i0:i1] += 1
        assert np.array_equal(cover, mask.astype(int))
    wall = np.zeros((10, 10), dtype=bool)
    wall[2:9, 4:6] = True
    assert merge_rectangles(wall) == [(4, 2, 6, 9)]


def test_world_spec_of_the_default_map(default_world):
    spec, _ = default_world
    assert len(spec.boxes) < 100  # merged, not one per pixel
    crate = [
        b for b in spec.boxes if b.x_min_m <= 2.35 <= b.x_max_m and b.y_min_m <= 1.6 <= b.y_max_m
    ]
    assert crate, "the crate of the default map has no box"
    assert any(
        r.x_min_m <= 6.8 <= r.x_max_m and r.y_min_m <= 3.0 <= r.y_max_m and r.friction == 0.8
        for r in spec.regions
    )
    cfg = planner_config()
    assert State.from_tuple(spec.spawn_state).cell == cfg.lattice.cell_at(0.7, 0.7)
    assert spec.spawn_state[3:] == [1, 2, 3, 0]
    np.testing.assert_allclose(
        spec.spawn_tips_xy_m, cfg.lattice.vertices(tuple(spec.spawn_state[:3]))
    )


def test_blocked_and_off_map_starts_are_clear_errors():
    with pytest.raises(StartBlocked, match=r"start .* lies in a blocked lattice cell.*--start"):
        world_from_map(DEFAULT_MAP, start_xy_m=(2.3, 1.6))
    with pytest.raises(OffMap, match="off the map"):
        world_from_map(DEFAULT_MAP, start_xy_m=(20.0, 1.0))


def test_the_world_has_a_box_where_the_map_has_an_obstacle(default_world):
    spec, w = default_world
    z, is_obstacle = w.height_at(2.35, 1.6)  # the crate
    assert is_obstacle and z == pytest.approx(0.3, abs=1e-3)
    z, is_obstacle = w.height_at(3.0, 2.5)  # open floor
    assert not is_obstacle and z == pytest.approx(0.0, abs=1e-3)
    assert w.body_count() <= len(spec.boxes) + len(spec.regions) + len(spec.slopes) + 3
    assert w._mu_at(6.8, 3.0) == 0.8 and w._mu_at(3.0, 2.5) == 0.6


def test_robot_spawns_at_rest_in_the_start_state_with_the_lattice_footprint(default_world):
    spec, w = default_world
    obs = w.observe()
    assert obs.contacts == (False, True, True, True)
    assert obs.max_joint_speed_rad_s < 0.05
    cfg = planner_config()
    o = observe_state(
        robot_state(obs, seq=1, moving=False, segment_id=None, faults=[]),
        lattice=cfg.lattice,
        config=load_executor_config(),
    )
    assert o.ok and o.state.as_tuple() == tuple(spec.spawn_state)
    g = obs.tips_m[1:]
    sides = [float(np.linalg.norm((g[i] - g[(i + 1) % 3])[:2])) for i in range(3)]
    assert max(abs(s - cfg.lattice.side_m) / cfg.lattice.side_m for s in sides) < 0.05


def test_slopes_become_the_floor_heightfield(tmp_path):
    """A slope is part of the floor (one heightfield); a spec without ground gets a ramp."""
    path = tmp_path / "ramp.yaml"
    path.write_text(
        "bounds: [0.0, 0.0, 4.0, 3.0]\nresolution: 0.05\n"
        "slopes:\n  - {box: [2.0, 1.0, 3.0, 2.0], angle_deg: 20, heading_deg: 0}\n"
    )
    spec = world_from_map(path)
    assert spec.ground is not None
    for world in (spec, msgspec.structs.replace(spec, ground=None)):
        w = BulletWorld(robot=ROBOT, sim=SIM, world=world)
        try:
            z, hit = w.height_at(2.5, 1.5)
            assert z == pytest.approx(0.5 * math.tan(math.radians(20)), abs=2e-3)
            assert hit == (world.ground is None)  # a ramp body, or the floor itself
            assert w.height_at(1.5, 1.5) == pytest.approx((0.0, False), abs=1.5e-3)
        finally:
            w.close()


def test_bullet_tip_matches_the_executor_limb_frames():
    """A (theta, phi) command puts the simulated tip where the executor's limb frame says."""
    w = BulletWorld(robot=ROBOT, sim=SIM)
    try:
        w.set_gravity(0.0)
        w.fix_hub(position_m=(0.0, 0.0, 1.0), rotation=np.eye(3))
        cmds = [(0.3, 2.0), (-1.2, 1.0), (2.5, 3.0), (0.0, 0.0)]
        q = np.concatenate([bend_to_joints(t, p, ROBOT.disks_per_limb) for t, p in cmds])
        w.set_joints(q)
        w.run(q, 1)
        tips = w.tips_world()
        s = ROBOT.limb_length_m - SIM.tip_radius_m
        for limb, (theta, phi) in enumerate(cmds):
            mount = limb_mount_rotation(limb)
            want = np.array([0, 0, 1.0]) + mount @ (
                np.array([0, 0, ROBOT.hub_radius_m]) + arc_point(theta, phi, s, ROBOT.limb_length_m)
            )
            assert np.linalg.norm(tips[limb] - want) < 6e-3, (limb, tips[limb], want)
        assert tip_offset_m(ROBOT, SIM) > 0
    finally:
        w.close()


def test_spawn_in_another_orientation_and_start_limbs():
    from lattice_planner.errors import InvalidOrientation

    spec = world_from_map(DEFAULT_MAP, start_xy_m=(3.0, 2.5), start_limbs=(2, 0, 3, 1))
    assert spec.spawn_state[3:] == [2, 0, 3, 1]
    with pytest.raises(InvalidOrientation, match="chirality"):
        world_from_map(DEFAULT_MAP, start_limbs=(2, 1, 3, 0))
    w = BulletWorld(robot=ROBOT, sim=SIM, world=spec)
    try:
        w.spawn_from_world()
        obs = w.observe()
        assert obs.contacts == (True, False, True, True)
        o = observe_state(
            robot_state(obs, seq=1, moving=False, segment_id=None, faults=[]),
            lattice=planner_config().lattice,
            config=load_executor_config(),
        )
        assert o.ok and o.state.as_tuple() == tuple(spec.spawn_state)
    finally:
        w.close()
