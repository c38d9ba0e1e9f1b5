"""Roles and per-limb offsets (eq. 8): the computed table and the world-frame property."""

from __future__ import annotations

import math

import numpy as np
import pytest

from executor.motion.circles import ANCHOR, LEAD, PIVOT, TRAIL, UP
from executor.motion.gait import HEAD, LEFT, RIGHT, TAIL
from executor.motion.remap import (
    crawl_assignment,
    ground_offset_rad,
    offset_table,
    pivot_assignment,
    travel_direction,
    tumble_assignment,
    world_from_hub,
)
from executor.robot.kinematics import tip_from_bend
from executor.robot.model import RobotModel, limb_mount_rotation
from lattice_planner.errors import BadInput
from lattice_planner.lattice import ORIENTATIONS, Lattice, State, crawl_targets

R = RobotModel()
LAT = Lattice(side_m=0.44, origin_x_m=0.3, origin_y_m=-0.2, psi_rad=0.2)
STATES = [State(m, n, p, o) for o in ORIENTATIONS for p in (0, 1) for m, n in ((0, 0), (3, -2))]
Z = np.array([0.0, 0.0, 1.0])

# tumbling.md, "Per-limb offsets", in degrees: up limb -> (ground limbs, head by tail limb)
TUMBLING_MD = {
    0: ({1: 0, 2: 0, 3: 0}, {1: 0, 2: 120, 3: -120}),
    1: ({0: 180, 2: 120, 3: -120}, {0: 180, 2: 60, 3: -60}),
    2: ({0: -60, 1: -120, 3: 120}, {0: 180, 1: -60, 3: 60}),
    3: ({0: 60, 1: 120, 2: -120}, {0: 180, 1: 60, 2: -60}),
}


def _same_angle(a_deg: float, b_deg: float) -> bool:
    return abs(math.remainder(a_deg - b_deg, 360.0)) < 1e-9


def test_offsets_reproduce_the_tumbling_notes_table():
    table = offset_table()
    for up, (ground, head) in TUMBLING_MD.items():
        for limb, deg in ground.items():
            assert _same_angle(table[up]["ground"][limb], deg), (up, limb)
        for tail, deg in head.items():
            assert _same_angle(table[up]["head"][tail], deg), (up, tail)


def _world_bend(state, limb, theta_limb_rad):
    """World direction of a bend toward theta (limb frame) with the robot at rest in ``state``."""
    r = world_from_hub(state, LAT) @ limb_mount_rotation(limb)
    return r @ np.array([math.cos(theta_limb_rad), math.sin(theta_limb_rad), 0.0])


@pytest.mark.parametrize("state", STATES, ids=lambda s: str(s.as_tuple()))
def test_commanded_bends_point_the_right_way_in_the_world(state):
    c = np.array(LAT.centroid(state.cell))
    verts = LAT.vertices(state.cell)
    for edge in range(3):
        a = tumble_assignment(state, edge, LAT)
        d2 = travel_direction(state.cell, edge, LAT)
        d = np.array([d2[0], d2[1], 0.0])
        n = np.cross(Z, d)  # left of the travel direction
        role_of = dict(enumerate(a.roles))
        head, tail = a.limb_of(HEAD), a.limb_of(TAIL)
        right, left = a.limb_of(RIGHT), a.limb_of(LEFT)
        assert head == state.up and tail == state.limbs[edge]
        assert sorted(role_of.values()) == sorted((HEAD, TAIL, RIGHT, LEFT))
        # the world rule: right is the edge vertex clockwise of the travel direction
        for limb, sign in ((right, -1), (left, 1)):
            v = np.array(verts[state.slot_of(limb)]) - c
            assert sign * (d2[0] * v[1] - d2[1] * v[0]) > 0
        g = a.gamma_rad
        # head, theta = -pi: horizontal, along the travel direction
        w = _world_bend(state, head, -math.pi + g[head])
        np.testing.assert_allclose(w, d, atol=1e-9)
        # tail, first half (theta = 0): down, in the vertical plane of travel, under the body
        # (forward: tumbling.md's "7.7 cm forward, 9.4 cm down"); second half (-pi): up and back
        w = _world_bend(state, tail, 0.0 + g[tail])
        assert w[2] < -0.9 and abs(w @ n) < 1e-9 and w @ d > 0.3
        w = _world_bend(state, tail, -math.pi + g[tail])
        assert w[2] > 0.9 and w @ d < -0.3
        # right and left mirror each other about the vertical plane through the travel axis
        mirror = np.eye(3) - 2.0 * np.outer(n, n)
        for sweep in (0.0, 0.4, 1.2, 3 * math.pi / 4):
            w_r = _world_bend(state, right, -sweep + g[right])
            w_l = _world_bend(state, left, sweep + g[left])
            np.testing.assert_allclose(mirror @ w_r, w_l, atol=1e-9)
        # every ground role's x axis points down and inward, toward the centroid
        for limb in (tail, right, left):
            w = _world_bend(state, limb, g[limb])
            v = np.array(verts[state.slot_of(limb)]) - c
            assert w[2] < 0 and w[:2] @ v < 0


def test_table_ii_tips_move_as_the_tumbling_notes_measured():
    state = State.of(2, 1, 1, 3, 0, 1, 2)  # any orientation: the offsets make it the same motion
    a = tumble_assignment(state, 1, LAT)
    d2 = travel_direction(state.cell, 1, LAT)
    d = np.array([d2[0], d2[1], 0.0])

    def tip_shift(limb, theta_role, phi):
        r = world_from_hub(state, LAT) @ limb_mount_rotation(limb)
        bent = tip_from_bend(theta_role + a.gamma_rad[limb], phi, length_m=R.limb_length_m)
        return r @ (bent - np.array([0.0, 0.0, R.limb_length_m]))

    head = tip_shift(a.limb_of(HEAD), -math.pi, 5 * math.pi / 12)
    assert head @ d == pytest.approx(0.136, abs=0.001) and head[2] == pytest.approx(
        -0.06, abs=0.005
    )  # "6 cm down"
    tail = tip_shift(a.limb_of(TAIL), 0.0, math.pi / 3)
    assert tail @ d == pytest.approx(0.077, abs=0.001) and tail[2] == pytest.approx(
        -0.094, abs=0.001
    )


def test_offsets_are_body_fixed():
    # the same limbs in the same roles get the same gammas, in any cell and either parity
    seen: dict[tuple, tuple] = {}
    for state in STATES:
        for edge in range(3):
            a = tumble_assignment(state, edge, LAT)
            key = tuple(a.roles)
            if key in seen:
                np.testing.assert_allclose(a.gamma_rad, seen[key], atol=1e-12)
            seen[key] = a.gamma_rad
    assert len(seen) == 12  # 4 heads x 3 tails; chirality fixes which of the other two is right


def test_world_placement_puts_limbs_on_their_vertices():
    for state in STATES[:8]:
        r = world_from_hub(state, LAT)
        c = np.array(LAT.centroid(state.cell))
        np.testing.assert_allclose(r @ limb_mount_rotation(state.up)[:, 2], Z, atol=1e-9)
        for slot, limb in enumerate(state.ground):
            axis = r @ limb_mount_rotation(limb)[:, 2]
            v = np.array(LAT.vertices(state.cell)[slot]) - c
            assert axis[:2] @ v / np.linalg.norm(v) == pytest.approx(np.linalg.norm(axis[:2]))


@pytest.mark.parametrize("p", [0, 1])
def test_crawl_roles_in_all_six_directions(p):
    state = State(1, 1, p, (2, 0, 3, 1))
    c = np.array(LAT.centroid(state.cell))
    signs = []
    for to in crawl_targets(state.cell):
        a = crawl_assignment(state, to, LAT)
        d = np.array(a.travel_xy)
        anchor, lead, trail = a.limb_of(ANCHOR), a.limb_of(LEAD), a.limb_of(TRAIL)
        assert a.roles[state.up] == UP
        slot = state.slot_of(anchor)
        v = np.array(LAT.vertices(state.cell)[slot]) - c
        angle = math.degrees(math.atan2(v[0] * d[1] - v[1] * d[0], v @ d))
        assert abs(angle) == pytest.approx(30.0) and math.copysign(1, angle) == a.turn_sign
        assert state.slot_of(lead) == (slot + 1) % 3 and state.slot_of(trail) == (slot + 2) % 3
        for limb in state.ground:
            assert a.gamma_rad[limb] == pytest.approx(ground_offset_rad(limb, state.up))
        # the up role's x axis is the horizontal travel direction
        frame = limb_mount_rotation(state.up)
        g = a.gamma_rad[state.up]
        x_limb = math.cos(g) * frame[:, 0] + math.sin(g) * frame[:, 1]
        x_role = world_from_hub(state, LAT) @ x_limb
        np.testing.assert_allclose(x_role, [d[0], d[1], 0.0], atol=1e-9)
        signs.append(a.turn_sign)
    assert sorted(signs) == [-1, -1, -1, 1, 1, 1]  # the two mirror kinds, three directions each
    with pytest.raises(BadInput):
        crawl_assignment(state, state.cell, LAT)


def test_pivot_roles():
    state = State.of(0, 0, 1, 0, 3, 2, 1)
    a = pivot_assignment(state)
    assert a.roles[1] == UP and all(a.roles[x] == PIVOT for x in (0, 2, 3))
    assert a.gamma_rad[3] == pytest.approx(ground_offset_rad(3, 1))
