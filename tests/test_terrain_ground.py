"""Ground that is not flat: world-YAML relief, its heights, the WorldSpec, the sim's heightfield."""

from __future__ import annotations

import math

import numpy as np
import pytest

from executor.robot.file import load_robot
from executor.run.config import load_executor_config
from executor.run.observe import observe_state
from executor.wire import protocol as P
from executor.world.bridge import planner_config, world_from_map
from lattice_planner.grid import CLUTTERED, NATURAL
from lattice_planner.maps.ground import height_map
from lattice_planner.maps.loader import load_map
from sim_backend.model import load_sim_config
from sim_backend.pybullet_world import BulletWorld
from sim_backend.service import robot_state

PATCHES = """\
bounds: [0.0, 0.0, 3.0, 1.6]
resolution: 0.05
terrain:
  - {class: irregular, preset: pebbles, box: [0.2, 0.2, 1.4, 1.4], seed: 3}
  - {class: cluttered, box: [1.6, 0.2, 2.8, 1.4], bump_height_m: 0.03, spacing_m: 0.15}
start: {xy: [0.8, 0.8]}
"""


def write(tmp_path, text: str, name: str = "m.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_relief_regions_paint_their_class_and_keep_their_numbers(tmp_path):
    grid = load_map(write(tmp_path, PATCHES))
    irregular, cluttered = grid.relief
    assert (irregular.kind, irregular.preset, irregular.friction) == ("irregular", "pebbles", 0.7)
    assert (irregular.amplitude_m, irregular.grain_m, irregular.seed) == (0.02, 0.05, 3)
    assert (cluttered.amplitude_m, cluttered.grain_m, cluttered.preset) == (0.03, 0.15, "sheet")
    assert grid.terrain[10, 10] == NATURAL and grid.terrain[10, 40] == CLUTTERED
    assert grid.terrain[1, 1] == 0


def test_heights_are_seeded_bounded_and_fade_at_the_edges(tmp_path):
    grid = load_map(write(tmp_path, PATCHES))
    h = height_map(grid)
    again = height_map(load_map(write(tmp_path, PATCHES, "again.yaml")))
    assert np.array_equal(h.heights_m, again.heights_m)  # same seed, same ground
    other = load_map(write(tmp_path, PATCHES.replace("seed: 3", "seed: 4"), "other.yaml"))
    assert not np.array_equal(h.heights_m, height_map(other).heights_m)
    patch = h.heights_m[10:71, 10:71]  # the irregular box, 2 cm samples
    assert patch.max() == pytest.approx(0.02, abs=2e-3) and patch.min() >= 0.0
    assert float(h.at(0.2, 0.8)) == pytest.approx(0.0, abs=1e-9)  # tapered to the floor
    assert float(h.at(0.1, 0.1)) == 0.0 and float(h.at(1.5, 0.8)) == 0.0
    bumps = h.heights_m[10:71, 80:141]
    assert 0.025 < bumps.max() <= 0.0301


def test_flat_maps_have_no_ground(tmp_path):
    flat = write(tmp_path, "bounds: [0, 0, 2, 1]\nresolution: 0.1\n")
    assert height_map(load_map(flat)) is None
    assert world_from_map(flat, start_xy_m=(1.0, 0.5)).ground is None
    movingai = write(tmp_path, "height 8\nwidth 12\nmap\n" + ("." * 12 + "\n") * 8, "m.map")
    assert load_map(movingai).relief == () and height_map(load_map(movingai)) is None


def test_world_spec_carries_the_heights_and_checks_them(tmp_path):
    spec = world_from_map(write(tmp_path, PATCHES))
    g = spec.ground
    assert g is not None and len(g.heights_m) == g.n_x * g.n_y == 151 * 81
    assert [r.terrain for r in spec.regions][-2:] == ["irregular:pebbles", "cluttered:sheet"]
    back = P.decode(P.encode(spec), P.WorldSpec)
    assert back.ground == g
    bad = P.to_builtins(spec)
    bad["ground"]["heights_m"] = bad["ground"]["heights_m"][:-1]
    with pytest.raises(P.ProtocolError, match="heights_m holds"):
        P.decode(P.encode(bad), P.WorldSpec)


def test_the_sim_floor_is_the_height_map_and_the_robot_stands_on_it(tmp_path):
    """The heightfield meets the planner's samples, and a robot spawned on the pebbles stands
    on three tips in its lattice cell (the spawn follows the relief under the tips)."""
    path = write(tmp_path, PATCHES)
    spec = world_from_map(path)
    h = height_map(load_map(path))
    w = BulletWorld(robot=load_robot(), sim=load_sim_config(), world=spec)
    try:
        rng = np.random.default_rng(0)
        for x, y in rng.uniform((0.1, 0.1), (2.9, 1.5), size=(20, 2)):
            z, _ = w.height_at(float(x), float(y))
            assert z == pytest.approx(float(h.at(x, y)), abs=1.5e-3), (x, y)
        w.spawn_from_world()
        obs = observe_state(
            robot_state(w.observe(), seq=1, moving=False, segment_id=None, faults=[]),
            lattice=planner_config().lattice,
            config=load_executor_config(),
        )
        assert obs.ok and obs.state.as_tuple() == tuple(spec.spawn_state)
        assert math.isfinite(obs.snap_error_m) and obs.snap_error_m < 0.05
    finally:
        w.close()
