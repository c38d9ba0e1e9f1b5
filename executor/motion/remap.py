"""Roles and per-limb offsets (the paper's eq. 8 remap) for any orientation and move.

Roles of a tumble over edge k of state (m, n, p, A, B, C, U) (tumbling.md): head = U; tail =
the limb at slot k; travel direction d = unit vector from the cell centroid c to the
neighbour's centroid; each other ground limb at vertex v is right if (d x (v - c))_z < 0, else
left.

Offsets are body-fixed and computed from the limb frames of executor.robot, not tabulated. A
role frame shares the limb axis u_i; its x axis is, for a ground role, the component of -u_up
normal to u_i (down and inward), and for the head the component of u_tail normal to u_head
(toward the tail). gamma_i = the angle from limb i's x axis to the role's x axis about u_i, so
p_hat = Rz(gamma_i) p carries a role-frame point p into limb i's frame and the command is
theta_i = theta_role + gamma_i, phi_i = phi_role.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from executor.motion.circles import ANCHOR, LEAD, PIVOT, TRAIL, UP
from executor.motion.gait import HEAD, LEFT, RIGHT, TAIL
from executor.robot.model import TETRA_ANGLE_RAD, limb_mount_rotation
from lattice_planner.errors import BadInput, InvalidOrientation
from lattice_planner.lattice import Cell, Lattice, State, tumble_neighbour


def wrap_angle(a: float) -> float:
    """Angle in (-pi, pi]."""
    w = math.remainder(a, 2.0 * math.pi)
    return math.pi if w == -math.pi else w


def _frame(limb: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r = limb_mount_rotation(limb)
    return r[:, 0], r[:, 1], r[:, 2]


def role_offset_rad(limb: int, reference_in_hub: np.ndarray) -> float:
    """Angle about limb ``limb``'s axis from its x axis to ``reference`` projected normal to the
    axis."""
    x, y, u = _frame(limb)
    ref = np.asarray(reference_in_hub, dtype=float)
    v = ref - float(ref @ u) * u
    if np.linalg.norm(v) < 1e-9:
        raise BadInput(f"reference direction is parallel to limb {limb}'s axis: no role frame")
    return wrap_angle(math.atan2(float(v @ y), float(v @ x)))


def ground_offset_rad(limb: int, up_limb: int) -> float:
    """Offset of a ground role (x = down and inward, away from the up limb)."""
    return role_offset_rad(limb, -_frame(up_limb)[2])


def head_offset_rad(up_limb: int, tail_limb: int) -> float:
    """Offset of the head role (x = horizontal, toward the tail)."""
    return role_offset_rad(up_limb, _frame(tail_limb)[2])


@dataclass(frozen=True)
class LimbAssignment:
    """Role and offset of each physical limb 0..3 for one move."""

    roles: tuple[str, str, str, str]
    gamma_rad: tuple[float, float, float, float]
    travel_xy: tuple[float, float] = (0.0, 0.0)
    #: crawl only: +1 when the travel direction is 30 deg counter-clockwise of the anchor vertex
    turn_sign: int = 0

    def limb_of(self, role: str) -> int:
        return self.roles.index(role)


def travel_direction(cell: Cell, edge: int, lattice: Lattice) -> np.ndarray:
    """Unit vector from the centroid of ``cell`` to that of its neighbour over ``edge``."""
    c = np.array(lattice.centroid(cell))
    d = np.array(lattice.centroid(tumble_neighbour(cell, edge))) - c
    return d / np.linalg.norm(d)


def _cross_z(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def tumble_assignment(state: State, edge: int, lattice: Lattice) -> LimbAssignment:
    """Roles and gammas of a tumble over ``edge`` from ``state``."""
    if edge not in (0, 1, 2):
        raise BadInput(f"tumble edge must be 0, 1 or 2, got {edge!r}")
    d = travel_direction(state.cell, edge, lattice)
    c = np.array(lattice.centroid(state.cell))
    verts = lattice.vertices(state.cell)
    head = state.up
    tail = state.limbs[edge]
    roles: dict[int, str] = {head: HEAD, tail: TAIL}
    for slot in range(3):
        if slot == edge:
            continue
        side = _cross_z(d, np.array(verts[slot]) - c)
        roles[state.limbs[slot]] = RIGHT if side < 0 else LEFT
    if sorted(roles.values()) != sorted((HEAD, TAIL, RIGHT, LEFT)):
        raise InvalidOrientation(
            f"state {state.as_tuple()} edge {edge}: right/left are not one of each"
        )
    _check_body_handedness(head, tail, next(limb for limb, r in roles.items() if r == RIGHT))
    gamma = [0.0] * 4
    for limb, role in roles.items():
        gamma[limb] = head_offset_rad(head, tail) if role == HEAD else ground_offset_rad(limb, head)
    return LimbAssignment(
        tuple(roles[i] for i in range(4)),
        tuple(gamma),  # type: ignore[arg-type]
        (float(d[0]), float(d[1])),
    )


def _check_body_handedness(head: int, tail: int, right: int) -> None:
    """In the body frame (z = head, x toward the tail) the right limb sits at azimuth +120 deg."""
    z = _frame(head)[2]
    t = _frame(tail)[2]
    x = t - float(t @ z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    r = _frame(right)[2]
    azimuth = math.degrees(math.atan2(float(r @ y), float(r @ x)))
    if abs(azimuth - 120.0) > 1e-6:
        raise InvalidOrientation(
            f"limb {right} is not at +120 deg from tail {tail} about head {head}: "
            f"the state is mirrored"
        )


def pivot_assignment(state: State) -> LimbAssignment:
    """Pivot (and yaw trim): the up limb stays straight, the ground limbs circle in phase."""
    gamma = [0.0] * 4
    roles = [UP] * 4
    for limb in state.ground:
        roles[limb] = PIVOT
        gamma[limb] = ground_offset_rad(limb, state.up)
    return LimbAssignment(tuple(roles), tuple(gamma))  # type: ignore[arg-type]


def crawl_assignment(state: State, to: Cell, lattice: Lattice) -> LimbAssignment:
    """Crawl into ``to``: anchor = limb at the vertex 30 deg off the travel direction, lead = the
    next limb counter-clockwise (seen from above), trail = the third; the up role's x is the
    horizontal travel direction."""
    c = np.array(lattice.centroid(state.cell))
    d = np.array(lattice.centroid(to)) - c
    if np.linalg.norm(d) < 1e-12:
        raise BadInput(f"crawl from {state.cell} to {list(to)} does not move")
    d /= np.linalg.norm(d)
    verts = [np.array(v) - c for v in lattice.vertices(state.cell)]
    angles = [
        math.acos(max(-1.0, min(1.0, float(v @ d) / float(np.linalg.norm(v))))) for v in verts
    ]
    slot = int(np.argmin(angles))
    if abs(math.degrees(angles[slot]) - 30.0) > 1e-6:
        raise BadInput(f"crawl from {state.cell} to {list(to)} is not along a lattice vector")
    turn_sign = 1 if _cross_z(verts[slot], d) > 0 else -1
    roles = [UP] * 4
    gamma = [0.0] * 4
    for k, role in ((slot, ANCHOR), ((slot + 1) % 3, LEAD), ((slot + 2) % 3, TRAIL)):
        limb = state.limbs[k]
        roles[limb] = role
        gamma[limb] = ground_offset_rad(limb, state.up)
    travel_in_hub = world_from_hub(state, lattice).T @ np.array([d[0], d[1], 0.0])
    gamma[state.up] = role_offset_rad(state.up, travel_in_hub)
    return LimbAssignment(tuple(roles), tuple(gamma), (float(d[0]), float(d[1])), turn_sign)  # type: ignore[arg-type]


# --------------------------------------------------------------------------- world placement


def kabsch(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    """Proper rotation R minimising sum |R a_i - b_i|^2 over rows; returns (R, rms residual)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    u, _, vt = np.linalg.svd(a.T @ b)
    dsign = 1.0 if np.linalg.det(vt.T @ u.T) > 0 else -1.0
    r = vt.T @ np.diag([1.0, 1.0, dsign]) @ u.T
    rms = float(np.sqrt(np.mean(np.sum((a @ r.T - b) ** 2, axis=1))))
    return r, rms


def world_from_hub(state: State, lattice: Lattice) -> np.ndarray:
    """Hub orientation at rest in ``state``: ground limbs toward their vertices, up limb
    vertical."""
    c = np.array(lattice.centroid(state.cell))
    hub_dirs: list[np.ndarray] = []
    world_dirs: list[list[float]] = []
    s, z = math.sin(TETRA_ANGLE_RAD), math.cos(TETRA_ANGLE_RAD)
    for slot, (vx, vy) in enumerate(lattice.vertices(state.cell)):
        h = np.array([vx, vy]) - c
        h /= np.linalg.norm(h)
        hub_dirs.append(_frame(state.limbs[slot])[2])
        world_dirs.append([s * h[0], s * h[1], z])
    hub_dirs.append(_frame(state.up)[2])
    world_dirs.append([0.0, 0.0, 1.0])
    r, rms = kabsch(np.array(hub_dirs), np.array(world_dirs))
    if rms > 1e-6:
        raise InvalidOrientation(
            f"state {state.as_tuple()} cannot be placed without mirroring the robot"
        )
    return r


def offset_table() -> dict[int, dict[str, dict[int, float]]]:
    """Offsets in degrees by up limb: {"ground": {limb: deg}, "head": {tail: deg}} (tumbling.md)."""
    table: dict[int, dict[str, dict[int, float]]] = {}
    for up in range(4):
        others = [x for x in range(4) if x != up]
        table[up] = {
            "ground": {x: math.degrees(ground_offset_rad(x, up)) for x in others},
            "head": {x: math.degrees(head_offset_rad(up, x)) for x in others},
        }
    return table
