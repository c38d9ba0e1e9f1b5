"""ADAPTER: the only sim_backend module that imports pybullet.

:class:`BulletWorld` owns one BulletClient (DIRECT by default, GUI on request):
the floor, the map's obstacle boxes and slopes, the robot from the generated
URDF, and the actuator loop. Actuator: hidden velocity motors off; every step
tau = k (q* - q) - c qdot, clipped to the torque cap, applied as TORQUE_CONTROL
(it lasts one step). Terrain friction: every static body has friction 1 and
Bullet multiplies the two friction coefficients of a contact, so each limb's
links carry the friction of the terrain region under its tip (updated as the
tip moves); the combined coefficient is then the region's.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from executor.robot.model import RobotModel, limb_axis
from executor.wire.protocol import (
    BadInput,
    WorldBox,
    WorldGround,
    WorldRegion,
    WorldSlope,
    WorldSpec,
)
from sim_backend.model import (
    N_LIMBS,
    SimConfig,
    all_joint_names,
    disk_link_name,
    joint_damping_nms_per_rad,
    joint_stiffness_nm_per_rad,
    modal_matrices,
    quat_from_matrix,
    sim_robot,
    tip_link_name,
    tip_offset_m,
    write_urdf,
)


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Send what C code prints to the process's stdout and stderr to /dev/null meanwhile:
    pybullet prints its build time on import and ``argv[0]=`` on connecting, on every
    ``tumble sim`` start."""
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:  # no file descriptors 1 and 2 (an embedded interpreter): nothing to hide
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
        yield
    finally:
        _flush_c_stdio()  # C stdio buffers what it printed (a pipe is fully buffered): drop it
        for fd, copy in zip((1, 2), saved, strict=True):
            os.dup2(copy, fd)
            os.close(copy)


def _flush_c_stdio() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library to ask (not on Linux/macOS)
        pass


with quiet_stdout():
    import pybullet as pb
    from pybullet_utils import bullet_client

FRICTION_UPDATE_EVERY = 20  # steps between terrain-friction look-ups


class SimError(BadInput, RuntimeError):
    """The simulated world cannot be built or the robot cannot be placed as asked."""


@dataclass(frozen=True)
class Observation:
    """The robot as the sim sees it now (world frame, metres)."""

    t_s: float
    base_pos_m: tuple[float, float, float]
    base_quat_xyzw: tuple[float, float, float, float]
    tips_m: np.ndarray  # 4 x 3, tip sphere centres (the contact point is r below)
    contacts: tuple[bool, ...]  # per limb: its tip touches an environment body
    tracking_err_rad: float  # max |q* - q| over all joints
    max_joint_speed_rad_s: float


def spawn_orientation(limbs: Sequence[int], tips_xy: Sequence[Sequence[float]]) -> np.ndarray:
    """world_from_hub rotation that puts limb U up and limb A's tip toward its target.

    ``limbs`` = (A, B, C, U); ``tips_xy`` = the targets of A, B, C (slots 0, 1, 2).
    """
    a, _, _, u = limbs
    cx = sum(t[0] for t in tips_xy) / 3.0
    cy = sum(t[1] for t in tips_xy) / 3.0
    u_up = limb_axis(u)
    h = limb_axis(a) - float(limb_axis(a) @ u_up) * u_up
    h /= np.linalg.norm(h)
    body = np.column_stack([h, np.cross(u_up, h), u_up])
    ang = math.atan2(tips_xy[0][1] - cy, tips_xy[0][0] - cx)
    w1 = np.array([math.cos(ang), math.sin(ang), 0.0])
    world = np.column_stack([w1, np.cross([0.0, 0.0, 1.0], w1), [0.0, 0.0, 1.0]])
    return world @ body.T


class BulletWorld:
    """One simulated world with one robot; not thread-safe (drive it from one thread)."""

    def __init__(
        self,
        *,
        robot: RobotModel,
        sim: SimConfig,
        world: WorldSpec | None = None,
        gui: bool = False,
        urdf_dir: str | Path | None = None,
        seed: int = 0,
    ) -> None:
        self.robot = sim_robot(robot, sim)  # the sim's disk count: the player builds from this
        self.sim = sim
        self.world = world
        self.n_disks = self.robot.disks_per_limb
        self.rng = np.random.default_rng(seed)
        with quiet_stdout():
            self.bc = bullet_client.BulletClient(connection_mode=pb.GUI if gui else pb.DIRECT)
        self.box_bodies: dict[tuple[float, float, float, float], int] = {}  # floor rect -> body
        self._region_bodies: list[int] = []
        self.t_s = 0.0
        self.steps = 0
        try:
            self._setup_engine()
            self.env_bodies: list[int] = []
            self._build_world(world)
            self._load_robot(urdf_dir)
        except Exception:
            self.close()
            raise
        self.targets = np.zeros(len(self.joint_ids))
        self.tip_load: tuple[int, tuple[float, float, float]] | None = None

    # ------------------------------------------------------------------ build

    def _setup_engine(self) -> None:
        bc = self.bc
        sim = self.sim
        bc.setGravity(0.0, 0.0, -sim.gravity_m_s2)
        bc.setRealTimeSimulation(0)
        bc.setPhysicsEngineParameter(
            fixedTimeStep=sim.dt_s,
            numSolverIterations=sim.solver_iterations,
            numSubSteps=0,
            deterministicOverlappingPairs=1,
        )

    def _static(
        self,
        shape: int,
        pos: Sequence[float],
        quat: Sequence[float] = (0, 0, 0, 1),
        visual: int = -1,
    ) -> int:
        body = self.bc.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=shape,
            baseVisualShapeIndex=visual,
            basePosition=list(pos),
            baseOrientation=list(quat),
        )
        self.bc.changeDynamics(
            body,
            -1,
            lateralFriction=1.0,
            restitution=self.sim.restitution,
            rollingFriction=0.0,
            spinningFriction=0.0,
        )
        self.env_bodies.append(body)
        return body

    def _build_world(self, world: WorldSpec | None) -> None:
        bc = self.bc
        self.floor = self._static(bc.createCollisionShape(pb.GEOM_PLANE), (0.0, 0.0, 0.0))
        self.floor_friction = world.floor_friction if world is not None else self.sim.floor_friction
        self.regions: list[WorldRegion] = list(world.regions) if world is not None else []
        self.ground_body: int | None = None
        if world is None:
            return
        for b in world.boxes:
            self.add_box(b)
        if world.ground is not None:
            self._add_ground(world.ground)
        else:
            for s in world.slopes:
                self._add_slope(s)
        for r in self.regions:
            self._region_visual(r)

    def _add_ground(self, g: WorldGround) -> None:
        """The floor's heights as one heightfield (the plane stays 1 mm below, off the map).

        Bullet's heightfield data runs along x first (``numHeightfieldRows`` = samples in x),
        is centred on its body in x and y, and vertically on (min + max) / 2
        (docs/simulation.md, heightfields)."""
        heights = np.asarray(g.heights_m, dtype=float)
        shape = self.bc.createCollisionShape(
            pb.GEOM_HEIGHTFIELD,
            meshScale=[g.cell_m, g.cell_m, 1.0],
            heightfieldData=heights.tolist(),
            numHeightfieldRows=g.n_x,
            numHeightfieldColumns=g.n_y,
        )
        centre = (
            g.origin_x_m + (g.n_x - 1) * g.cell_m / 2,
            g.origin_y_m + (g.n_y - 1) * g.cell_m / 2,
            (float(heights.min()) + float(heights.max())) / 2,
        )
        self.ground_body = self._static(shape, centre)
        self.bc.resetBasePositionAndOrientation(self.floor, [0.0, 0.0, -1e-3], [0, 0, 0, 1])

    def _add_slope(self, s: WorldSlope) -> None:
        """A ramp: the slope's rectangle rising along its heading, as one convex wedge."""
        if not (0.0 <= s.angle_rad <= math.radians(30.0) + 1e-9):
            raise SimError(f"slope angle {math.degrees(s.angle_rad):.1f} deg must be in [0, 30]")
        if s.angle_rad < 1e-6 or s.x_max_m <= s.x_min_m or s.y_max_m <= s.y_min_m:
            return  # flat or empty: nothing to build
        corners = [
            (s.x_min_m, s.y_min_m),
            (s.x_max_m, s.y_min_m),
            (s.x_max_m, s.y_max_m),
            (s.x_min_m, s.y_max_m),
        ]
        hx, hy = math.cos(s.heading_rad), math.sin(s.heading_rad)
        s_min = min(x * hx + y * hy for x, y in corners)
        tan = math.tan(s.angle_rad)
        cx = (s.x_min_m + s.x_max_m) / 2
        cy = (s.y_min_m + s.y_max_m) / 2
        verts = []
        for x, y in corners:
            top = max(tan * (x * hx + y * hy - s_min), 0.0)
            verts += [[x - cx, y - cy, 0.0], [x - cx, y - cy, top + 1e-4]]
        shape = self.bc.createCollisionShape(pb.GEOM_MESH, vertices=verts)
        vis = self.bc.createVisualShape(
            pb.GEOM_MESH, vertices=verts, indices=_hull_faces(), rgbaColor=[0.6, 0.55, 0.45, 1]
        )
        self._static(shape, (cx, cy, 0.0), visual=vis)

    def _load_robot(self, urdf_dir: str | Path | None) -> None:
        bc = self.bc
        sim = self.sim
        path = write_urdf(self.robot, sim, urdf_dir)
        flags = (
            pb.URDF_USE_INERTIA_FROM_FILE | pb.URDF_USE_IMPLICIT_CYLINDER
        )  # without it inertia_scale is lost
        if sim.self_collision:
            flags |= pb.URDF_USE_SELF_COLLISION | pb.URDF_USE_SELF_COLLISION_EXCLUDE_ALL_PARENTS
        self.body = bc.loadURDF(str(path), basePosition=[0, 0, 1.0], flags=flags)
        by_name: dict[str, int] = {}
        self.limb_links: list[list[int]] = [[] for _ in range(N_LIMBS)]
        link_by_name: dict[str, int] = {}
        for j in range(bc.getNumJoints(self.body)):
            info = bc.getJointInfo(self.body, j)
            by_name[info[1].decode()] = j
            link_by_name[info[12].decode()] = j
        names = all_joint_names(self.n_disks)
        missing = [n for n in names if n not in by_name]
        if missing:
            raise SimError(f"URDF {path} lacks joints {missing[:3]}")
        self.joint_ids = [by_name[n] for n in names]
        for limb in range(N_LIMBS):
            self.limb_links[limb] = [
                link_by_name[disk_link_name(limb, k)] for k in range(self.n_disks)
            ]
        self.tip_links = [
            link_by_name[tip_link_name(limb, self.n_disks)] for limb in range(N_LIMBS)
        ]
        self.link_limb = {link: limb for limb in range(N_LIMBS) for link in self.limb_links[limb]}
        self.tip_limb = {link: limb for limb, link in enumerate(self.tip_links)}
        if sim.actuator != "position":
            bc.setJointMotorControlArray(
                self.body, self.joint_ids, pb.VELOCITY_CONTROL, forces=[0.0] * len(self.joint_ids)
            )
        for link in [-1] + list(range(bc.getNumJoints(self.body))):
            bc.changeDynamics(
                self.body,
                link,
                lateralFriction=self.floor_friction,
                restitution=sim.restitution,
                rollingFriction=0.0,
                spinningFriction=0.0,
                linearDamping=0.0,
                angularDamping=0.0,
                maxJointVelocity=sim.max_joint_velocity_rad_s,
            )
        self._limb_mu = [self.floor_friction] * N_LIMBS
        self._hub_mu = self.floor_friction
        self._k = joint_stiffness_nm_per_rad(self.robot, sim)
        self._c = joint_damping_nms_per_rad(self.robot, sim)
        self._modal = self._modal_matrices() if sim.actuator == "modal" else None

    def joint_mass_matrix(self, *, free_hub: bool = False) -> np.ndarray:
        """Joint-space inertia (J x J) of the straight limbs (Bullet's own): with the hub held,
        or (``free_hub``) with the hub free to move, the Schur complement of its 6 rows."""
        n = len(self.joint_ids)
        saved = [(s[0], s[1]) for s in self.bc.getJointStates(self.body, self.joint_ids)]
        for j in self.joint_ids:
            self.bc.resetJointState(self.body, j, 0.0, 0.0)
        try:
            full = np.array(self.bc.calculateMassMatrix(self.body, [0.0] * n))
        finally:
            for j, (q, qd) in zip(self.joint_ids, saved, strict=True):
                self.bc.resetJointState(self.body, j, q, qd)
        b = full.shape[0] - n  # the floating base's 6 rows come first
        m_qq = full[b:, b:]
        if not free_hub or b == 0:
            return m_qq
        return m_qq - full[b:, :b] @ np.linalg.solve(full[:b, :b], full[:b, b:])

    def _modal_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(K, D) over all joints for actuator "modal" (model.modal_matrices) from the modes of
        the free-floating robot: its effective joint inertia is the smallest (every contact
        or a held hub only lowers the top frequencies), so the caps hold on the ground too."""
        return modal_matrices(
            self.joint_mass_matrix(free_hub=True),
            stiffness_nm_per_rad=self._k,
            damping_nms_per_rad=self._c,
            max_omega_rad_s=self.sim.modal_omega_dt / self.sim.dt_s,
            max_rate_per_s=self.sim.modal_rate_dt / self.sim.dt_s,
        )

    # ------------------------------------------------------------------ world edits

    def add_box(self, b: WorldBox) -> int:
        """A static obstacle box standing on the floor; its body id."""
        if b.x_max_m <= b.x_min_m or b.y_max_m <= b.y_min_m or b.height_m <= 0:
            raise SimError(f"world box {b} has no volume")
        bc = self.bc
        half = [(b.x_max_m - b.x_min_m) / 2, (b.y_max_m - b.y_min_m) / 2, b.height_m / 2]
        centre = [(b.x_max_m + b.x_min_m) / 2, (b.y_max_m + b.y_min_m) / 2, b.height_m / 2]
        vis = bc.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=[0.45, 0.4, 0.35, 1])
        body = self._static(
            bc.createCollisionShape(pb.GEOM_BOX, halfExtents=half), centre, visual=vis
        )
        self.box_bodies[_rect_key(b)] = body
        return body

    def remove_box(self, b: WorldBox) -> bool:
        """Take away the obstacle box on the floor rectangle of ``b``; False: there was none."""
        body = self.box_bodies.pop(_rect_key(b), None)
        if body is None:
            return False
        self.bc.removeBody(body)
        self.env_bodies.remove(body)
        return True

    def set_regions(self, regions: Sequence[WorldRegion]) -> None:
        """Replace the friction regions (and their floor tint); the limbs take the new friction
        at once."""
        for body in self._region_bodies:
            self.bc.removeBody(body)
        self._region_bodies = []
        self.regions = list(regions)
        for r in self.regions:
            self._region_visual(r)
        self._update_friction(force=True)

    def edit_world(
        self,
        *,
        remove: Sequence[WorldBox] = (),
        add: Sequence[WorldBox] = (),
        regions: Sequence[WorldRegion] | None = None,
    ) -> tuple[int, int]:
        """A map revision in the running world: (boxes added, boxes removed)."""
        removed = sum(1 for b in remove if self.remove_box(b))
        for b in add:
            self.add_box(b)
        if regions is not None:
            self.set_regions(regions)
        return len(add), removed

    def _region_visual(self, r: WorldRegion) -> None:
        """A region's floor tint (visual only: friction comes from the limbs, module docstring)."""
        half = [(r.x_max_m - r.x_min_m) / 2, (r.y_max_m - r.y_min_m) / 2, 0.0005]
        vis = self.bc.createVisualShape(
            pb.GEOM_BOX, halfExtents=half, rgbaColor=[0.35, 0.6, 0.3, 1]
        )
        body = self.bc.createMultiBody(
            baseMass=0.0,
            baseVisualShapeIndex=vis,
            basePosition=[(r.x_max_m + r.x_min_m) / 2, (r.y_max_m + r.y_min_m) / 2, 0.0],
        )
        self._region_bodies.append(body)

    # ------------------------------------------------------------------ spawn

    def spawn(
        self,
        *,
        limbs: Sequence[int],
        tips_xy: Sequence[Sequence[float]],
        yaw_jitter_rad: float = 0.0,
        xy_jitter_m: float = 0.0,
    ) -> None:
        """Place the robot straight-limbed, limb U up, its ground tips over ``tips_xy``; settle."""
        if len(limbs) != 4 or sorted(limbs) != [0, 1, 2, 3] or len(tips_xy) != 3:
            raise SimError(
                f"spawn needs (A, B, C, U) = a permutation of 0..3 and three tips, got {limbs}"
            )
        rot = spawn_orientation(limbs, tips_xy)
        if yaw_jitter_rad:
            c, s = math.cos(yaw_jitter_rad), math.sin(yaw_jitter_rad)
            rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ rot
        cx = sum(t[0] for t in tips_xy) / 3.0 + xy_jitter_m * float(self.rng.standard_normal())
        cy = sum(t[1] for t in tips_xy) / 3.0 + xy_jitter_m * float(self.rng.standard_normal())
        reach = self.robot.hub_radius_m + self.robot.limb_length_m - self.sim.tip_radius_m
        lift = reach / 3.0 + self.sim.tip_radius_m + self.sim.spawn_clearance_m
        origin, normal = self._ground_plane(tips_xy, (cx, cy))
        rot = _tilt_onto(normal) @ rot
        pos = origin + lift * normal
        self.bc.resetBasePositionAndOrientation(self.body, pos.tolist(), quat_from_matrix(rot))
        self.bc.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0])
        for j in self.joint_ids:
            self.bc.resetJointState(self.body, j, 0.0, 0.0)
        self.targets = np.zeros(len(self.joint_ids))
        self._update_friction(force=True)
        self.run(self.targets, max(1, int(round(self.sim.settle_s / self.sim.dt_s))))

    def _ground_plane(
        self, tips_xy: Sequence[Sequence[float]], centre_xy: tuple[float, float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """(point above ``centre_xy`` on the plane through the ground under the three tips, its
        upward unit normal): the floor's own on flat ground; a slope's or the relief's elsewhere
        (the highest surface under each tip, so the robot is never placed inside a body)."""
        pts = []
        for x, y in tips_xy:
            z, _ = self.height_at(float(x), float(y))
            pts.append((float(x), float(y), max(z, 0.0) if math.isfinite(z) else 0.0))
        p = np.asarray(pts)
        normal = np.cross(p[1] - p[0], p[2] - p[0])
        if np.linalg.norm(normal) < 1e-12:
            normal = np.array([0.0, 0.0, 1.0])
        normal = normal / np.linalg.norm(normal)
        if normal[2] < 0:
            normal = -normal
        mean = p.mean(axis=0)
        x, y = centre_xy
        z = mean[2] - (normal[0] * (x - mean[0]) + normal[1] * (y - mean[1])) / normal[2]
        return np.array([x, y, z]), normal

    def spawn_from_world(self) -> None:
        """Spawn as the WorldSpec says (its start state and tips), with the [sim] perturbations."""
        if self.world is None:
            raise SimError("no WorldSpec to spawn from")
        yaw = self.sim.spawn_yaw_jitter_rad * float(self.rng.uniform(-1.0, 1.0))
        self.spawn(
            limbs=self.world.spawn_state[3:7],
            tips_xy=self.world.spawn_tips_xy_m,
            yaw_jitter_rad=yaw,
            xy_jitter_m=self.sim.spawn_xy_jitter_m,
        )

    # ------------------------------------------------------------------ stepping

    def run(self, targets: np.ndarray, n_steps: int = 1) -> None:
        """Hold one joint vector (J,) for ``n_steps`` steps (in :func:`model.all_joint_names`)."""
        row = np.asarray(targets, dtype=float).reshape(1, -1)
        self.run_table(np.repeat(row, n_steps, axis=0))

    def run_table(self, table: np.ndarray) -> None:
        """One physics step per row of joint targets (K, J)."""
        bc = self.bc
        body = self.body
        ids = self.joint_ids
        k = self._k
        c = self._c
        lim = self.sim.torque_limit_nm
        n = len(ids)
        position = self.sim.actuator == "position"
        if position:
            gains = dict(
                positionGains=[self.sim.position_gain] * n,
                velocityGains=[self.sim.velocity_gain] * n,
                forces=[lim] * n,
            )
        for targets in np.asarray(table, dtype=float):
            self.targets = targets
            if position:
                bc.setJointMotorControlArray(
                    body, ids, pb.POSITION_CONTROL, targetPositions=targets.tolist(), **gains
                )
            else:
                js = bc.getJointStates(body, ids)
                q = np.fromiter((s[0] for s in js), float, n)
                qd = np.fromiter((s[1] for s in js), float, n)
                if self._modal is None:
                    tau = k * (targets - q) - c * qd
                else:
                    tau = self._modal[0] @ (targets - q) - self._modal[1] @ qd
                tau = np.clip(tau, -lim, lim)
                bc.setJointMotorControlArray(body, ids, pb.TORQUE_CONTROL, forces=tau.tolist())
            if self.tip_load is not None:
                self._apply_tip_load()
            bc.stepSimulation()
            self.steps += 1
            self.t_s = self.steps * self.sim.dt_s
            if self.regions and self.steps % FRICTION_UPDATE_EVERY == 0:
                self._update_friction()

    # ------------------------------------------------------------------ experiment hooks

    def fix_hub(self, *, position_m: Sequence[float], rotation: np.ndarray) -> None:
        """Hold the hub still at a pose (actuator experiments: one limb, no ground)."""
        quat = quat_from_matrix(rotation)
        self.bc.resetBasePositionAndOrientation(self.body, list(position_m), quat)
        self.bc.createConstraint(
            self.body,
            -1,
            -1,
            -1,
            pb.JOINT_FIXED,
            [0, 0, 0],
            [0, 0, 0],
            list(position_m),
            childFrameOrientation=quat,
        )

    def set_joints(self, q: Sequence[float]) -> None:
        """Put every joint at ``q`` at rest and make it the target (kinematics checks)."""
        for j, v in zip(self.joint_ids, q, strict=True):
            self.bc.resetJointState(self.body, j, float(v), 0.0)
        self.targets = np.asarray(q, dtype=float)

    def height_at(self, x: float, y: float) -> tuple[float, bool]:
        """(z of the first environment surface below (x, y, 5 m), the robot passed through;
        whether it is a box or slope: not the floor, whether plane or heightfield)."""
        top = 5.0
        for _ in range(64):  # the robot itself is passed through: the ray goes on below it
            hit = self.bc.rayTest([x, y, top], [x, y, -1.0])[0]
            if hit[0] < 0:
                return -math.inf, False
            if hit[0] != self.body:
                return float(hit[3][2]), hit[0] not in (self.floor, self.ground_body)
            top = float(hit[3][2]) - 1e-4
        return -math.inf, False

    def set_gravity(self, g_m_s2: float) -> None:
        self.bc.setGravity(0.0, 0.0, -g_m_s2)

    def set_tip_load(self, limb: int | None, force_n: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """A world-frame force on a limb's tip sphere centre, every step (None: off)."""
        self.tip_load = (
            None
            if limb is None
            else (int(limb), (float(force_n[0]), float(force_n[1]), float(force_n[2])))
        )

    def _apply_tip_load(self) -> None:
        assert self.tip_load is not None
        limb, force = self.tip_load
        self.bc.applyExternalForce(
            self.body,
            self.tip_links[limb],
            list(force),
            self.tips_world()[limb].tolist(),
            pb.WORLD_FRAME,
        )

    def _mu_at(self, x: float, y: float) -> float:
        mu = self.floor_friction
        for r in self.regions:
            if r.x_min_m <= x <= r.x_max_m and r.y_min_m <= y <= r.y_max_m:
                mu = r.friction
        return mu

    def _update_friction(self, force: bool = False) -> None:
        if not self.regions and not force:
            return
        tips = self.tips_world()
        for limb in range(N_LIMBS):
            mu = self._mu_at(float(tips[limb, 0]), float(tips[limb, 1]))
            if force or mu != self._limb_mu[limb]:
                for link in self.limb_links[limb]:
                    self.bc.changeDynamics(self.body, link, lateralFriction=mu)
                self._limb_mu[limb] = mu
        pos, _ = self.bc.getBasePositionAndOrientation(self.body)
        mu = self._mu_at(pos[0], pos[1])
        if force or mu != self._hub_mu:
            self.bc.changeDynamics(self.body, -1, lateralFriction=mu)
            self._hub_mu = mu

    # ------------------------------------------------------------------ observation

    def tips_world(self) -> np.ndarray:
        off = tip_offset_m(self.robot, self.sim)
        out = np.empty((N_LIMBS, 3))
        for limb, st in enumerate(
            self.bc.getLinkStates(self.body, self.tip_links, computeForwardKinematics=1)
        ):
            pos, _ = self.bc.multiplyTransforms(st[4], st[5], [0.0, 0.0, off], [0, 0, 0, 1])
            out[limb] = pos
        return out

    def limb_points_world(self) -> np.ndarray:
        """4 x (n_disks + 1) x 3: each limb's disk centres (link origins) and tip, world frame."""
        out = np.empty((N_LIMBS, self.n_disks + 1, 3))
        tips = self.tips_world()
        for limb in range(N_LIMBS):
            states = self.bc.getLinkStates(
                self.body, self.limb_links[limb], computeForwardKinematics=1
            )
            out[limb, :-1] = [st[4] for st in states]
            out[limb, -1] = tips[limb]
        return out

    def contacts(self) -> tuple[bool, ...]:
        """Whether each limb's tip touches the environment: a contact point of the last step
        within ``contact_distance_m``, or the floor / ground surface within that distance.

        The second test is geometry (closest points), not Bullet's contact cache: on a relief
        heightfield the cache missed tips resting on the ground in 38 % of the state reports
        of a pebbles run (527 of 1400; the tips 0-4 mm from the surface), and runs ended
        ``fallen`` with the robot standing on its three tips.
        """
        touch = [False] * N_LIMBS
        lim = self.sim.contact_distance_m
        for cp in self.bc.getContactPoints(bodyA=self.body):
            if cp[2] != self.body and cp[8] <= lim:
                limb = self.tip_limb.get(cp[3])
                if limb is not None:
                    touch[limb] = True
        surfaces = [b for b in (self.floor, self.ground_body) if b is not None]
        for limb, link in enumerate(self.tip_links):
            if not touch[limb]:
                touch[limb] = any(
                    self.bc.getClosestPoints(self.body, b, lim, linkIndexA=link) for b in surfaces
                )
        return tuple(touch)

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        js = self.bc.getJointStates(self.body, self.joint_ids)
        return np.array([s[0] for s in js]), np.array([s[1] for s in js])

    def observe(self) -> Observation:
        pos, quat = self.bc.getBasePositionAndOrientation(self.body)
        q, qd = self.joint_state()
        return Observation(
            t_s=self.t_s,
            base_pos_m=tuple(pos),
            base_quat_xyzw=tuple(quat),
            tips_m=self.tips_world(),
            contacts=self.contacts(),
            tracking_err_rad=float(np.max(np.abs(self.targets - q))),
            max_joint_speed_rad_s=float(np.max(np.abs(qd))),
        )

    def mass_properties(self) -> tuple[float, np.ndarray, np.ndarray]:
        """(total mass kg, centre of mass (3,), inertia tensor about it (3 x 3), world frame)."""
        bc = self.bc
        masses, centres, tensors = [], [], []
        for link in [-1, *range(bc.getNumJoints(self.body))]:
            info = bc.getDynamicsInfo(self.body, link)
            if link == -1:
                pos, orn = bc.getBasePositionAndOrientation(self.body)
                pos, orn = bc.multiplyTransforms(pos, orn, info[3], info[4])
            else:
                pos, orn = bc.getLinkState(self.body, link, computeForwardKinematics=1)[:2]
            rot = np.array(bc.getMatrixFromQuaternion(orn)).reshape(3, 3)
            masses.append(info[0])
            centres.append(np.array(pos))
            tensors.append(rot @ np.diag(info[2]) @ rot.T)
        m = np.array(masses)
        com = (m[:, None] * np.array(centres)).sum(axis=0) / m.sum()
        inertia = np.zeros((3, 3))
        for mi, ci, ti in zip(m, centres, tensors, strict=True):
            d = ci - com
            inertia += ti + mi * (float(d @ d) * np.eye(3) - np.outer(d, d))
        return float(m.sum()), com, inertia

    def hub_from_world(self) -> np.ndarray:
        """Rotation world_from_hub of the hub now."""
        _, quat = self.bc.getBasePositionAndOrientation(self.body)
        return np.array(self.bc.getMatrixFromQuaternion(quat)).reshape(3, 3)

    def render_rgb(
        self,
        *,
        width: int,
        height: int,
        eye_m: Sequence[float],
        target_m: Sequence[float],
        up: Sequence[float] = (0, 0, 1),
        fov_deg: float = 40.0,
        light_dir=(0.5, -1.0, 4.0),
        floor_rgba: Sequence[float] | None = None,
        with_ids: bool = False,
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """H x W x 3 uint8 picture from a pinhole camera (TinyRenderer: headless, DIRECT works).

        ``floor_rgba`` repaints the floor first (visual only, it stays; default Bullet's checker);
        ``with_ids`` also returns the H x W body id seen at each pixel (-1: none; ``self.floor``,
        ``self.body``).
        """
        if floor_rgba is not None:
            self.bc.changeVisualShape(
                self.floor, -1, rgbaColor=list(floor_rgba), textureUniqueId=-1
            )
        view = self.bc.computeViewMatrix(list(eye_m), list(target_m), list(up))
        proj = self.bc.computeProjectionMatrixFOV(fov_deg, width / height, 0.02, 50.0)
        _, _, px, _, ids = self.bc.getCameraImage(
            width,
            height,
            view,
            proj,
            lightDirection=list(light_dir),
            lightDistance=10.0,
            shadow=1,
            renderer=pb.ER_TINY_RENDERER,
        )
        rgb = np.asarray(px, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()
        return (rgb, np.asarray(ids, dtype=np.int32).reshape(height, width)) if with_ids else rgb

    def body_count(self) -> int:
        return self.bc.getNumBodies()

    def close(self) -> None:
        bc = getattr(self, "bc", None)
        self.bc = None
        if bc is not None:
            try:
                bc.disconnect()
            except Exception:  # already disconnected (GUI closed by the user)
                pass


def _tilt_onto(normal: np.ndarray) -> np.ndarray:
    """The smallest rotation taking world z onto ``normal`` (a unit vector, z > 0)."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, normal)
    s = float(np.linalg.norm(axis))
    c = float(normal @ z)
    if s < 1e-12:
        return np.eye(3)
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1 - c) * (kx @ kx)


def _rect_key(b: WorldBox) -> tuple[float, float, float, float]:
    return (b.x_min_m, b.y_min_m, b.x_max_m, b.y_max_m)


def _hull_faces() -> list[int]:
    """Triangles of the 8-vertex wedge (vertex 2i = corner i at the floor, 2i + 1 = on top)."""
    bottom = [0, 2, 4, 6]
    top = [1, 3, 5, 7]
    faces = [
        bottom[0],
        bottom[2],
        bottom[1],
        bottom[0],
        bottom[3],
        bottom[2],
        top[0],
        top[1],
        top[2],
        top[0],
        top[2],
        top[3],
    ]
    for i in range(4):
        a, b = i, (i + 1) % 4
        faces += [bottom[a], bottom[b], top[b], bottom[a], top[b], top[a]]
    return faces
