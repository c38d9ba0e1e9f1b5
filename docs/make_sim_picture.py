"""Draw docs/sim_run.png: the first tumbles of a real closed-loop run in the simulator.

The embedded default room (lattice_planner.maps.loader.default_map_path) becomes a PyBullet world
(executor.world.bridge.world_from_map); the robot spawns at the map's start and the lattice_planner
Planner plans to the map's goal. Like the executor's run loop (executor/runner.py): plan from
the observed state, build the first move with executor.motion.segments.build_segment (with the
closed-loop landing stroke of executor.run.recovery), play it on sim_backend.service.SimService
around sim_backend.pybullet_world.BulletWorld, observe the landing (executor.run.observe) and
replan. Frames come from PyBullet's TinyRenderer (DIRECT mode, no display needed). On the
floor, drawn with Pillow from the lattice geometry: the triangular lattice (thin lines), the
cells the robot was observed in (blue) and the rest of the current plan (orange).
Not a test: ``python docs/make_sim_picture.py`` (a few seconds; the sim is deterministic).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from executor.motion.config import load_gait  # noqa: E402
from executor.motion.segments import build_segment  # noqa: E402
from executor.robot.file import load_robot  # noqa: E402
from executor.run.config import load_executor_config  # noqa: E402
from executor.run.observe import observe_state  # noqa: E402
from executor.run.recovery import landing_stroke, with_stroke  # noqa: E402
from executor.wire import protocol as P  # noqa: E402
from executor.world.bridge import planner_config, world_from_map  # noqa: E402
from lattice_planner.lattice import Pivot, Tumble, apply  # noqa: E402
from lattice_planner.maps.loader import default_map_path, load_map  # noqa: E402
from lattice_planner.plan import Goal  # noqa: E402
from lattice_planner.search.planner import Planner  # noqa: E402
from sim_backend.model import load_sim_config  # noqa: E402
from sim_backend.pybullet_world import BulletWorld  # noqa: E402
from sim_backend.service import SimService  # noqa: E402

OUT = Path(__file__).resolve().parent / "sim_run.png"
MOVES = 6  # moves played (all frames fall in these)
# frames: (move index, fraction of the move's gait period; None = after it landed and settled);
# move -1 = the settled start pose
FRAMES = [(-1, None), (0, 0.35), (0, 0.55), (0, None), (2, None), (5, None)]
PANEL_W, PANEL_H, STRIP_H = 400, 220, 60
EYE_M, TARGET_M, FOV_DEG = (
    (2.1, -0.3, 1.2),
    (1.1, 1.2, 0.05),
    38.0,
)  # one fixed camera, south-east of the path
FLOOR_RGBA = (0.93, 0.93, 0.91, 1.0)


def project(points: np.ndarray, w: int, h: int) -> np.ndarray:
    """Pixel (x, y) of world points for the camera of BulletWorld.render_rgb.

    The camera is gluLookAt + gluPerspective, as TinyRenderer has it.
    """
    eye, target = np.asarray(EYE_M, float), np.asarray(TARGET_M, float)
    f = (target - eye) / np.linalg.norm(target - eye)
    s = np.cross(f, (0.0, 0.0, 1.0))
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    d = np.asarray(points, float).reshape(-1, 3) - eye
    t = np.tan(np.radians(FOV_DEG) / 2.0)
    z = d @ f
    return np.column_stack(
        [(1 + (d @ s) / (z * t * w / h)) * w / 2, (1 - (d @ u) / (z * t)) * h / 2]
    )


def floor_overlay(
    rgb: np.ndarray, ids: np.ndarray, floor_id: int, lattice, *, visited: list, ahead: list
) -> Image.Image:
    """The frame with lattice lines and cell fills painted on its floor pixels only.

    The robot and the boxes stay on top.
    """
    h, w = ids.shape
    layer = Image.new("RGBA", (w, h), (0, 0, 0, 0))
    d = ImageDraw.Draw(layer)

    def poly(cell):
        return [
            tuple(p)
            for p in project(np.array([[x, y, 0.0] for x, y in lattice.vertices(cell)]), w, h)
        ]

    for m in range(-3, 9):
        for n in range(-2, 12):
            for p in (0, 1):
                cx, cy = lattice.centroid((m, n, p))
                if (
                    0.0 < cx < 3.5 and 0.0 < cy < 4.0
                ):  # the room's corner (all in front of the camera)
                    d.polygon(poly((m, n, p)), outline=(120, 120, 120, 110))
    for cell in ahead:
        d.polygon(poly(cell), fill=(245, 150, 40, 70), outline=(220, 110, 10, 200))
    for cell in visited:
        d.polygon(poly(cell), fill=(60, 120, 220, 80), outline=(30, 80, 190, 220))
    if ahead:
        pts = project(np.array([[*lattice.centroid(c), 0.0] for c in ahead]), w, h)
        d.line([tuple(p) for p in pts], fill=(200, 90, 0, 230), width=2)
    base = Image.fromarray(rgb).convert("RGBA")
    painted = Image.alpha_composite(base, layer)
    mask = Image.fromarray(((ids == floor_id) * 255).astype(np.uint8))
    return Image.composite(painted, base, mask).convert("RGB")


def label(img: Image.Image, text: str, font) -> None:
    d = ImageDraw.Draw(img, "RGBA")
    box = d.textbbox((6, 5), text, font=font)
    d.rectangle((box[0] - 4, box[1] - 3, box[2] + 4, box[3] + 3), fill=(255, 255, 255, 215))
    d.text((6, 5), text, fill=(20, 20, 20), font=font)


def move_name(move) -> str:
    if isinstance(move, Tumble):
        return f"tumble over edge {move.edge}"
    return f"pivot {move.dir:+d}" if isinstance(move, Pivot) else f"crawl to {list(move.to)}"


def load_font():
    try:
        return ImageFont.load_default(size=13)
    except (TypeError, ImportError, OSError):  # Pillow < 10.1 or without FreeType: bitmap font
        return ImageFont.load_default()


class PictureRun:
    """The closed-loop run the picture shows: the world, the planner and the panels so far."""

    def __init__(self, font) -> None:
        self.cfg = planner_config(None)  # [lattice] and inflation of the packaged robot file
        self.lattice = self.cfg.lattice
        map_path = default_map_path()
        self.grid = load_map(map_path)
        spec = world_from_map(map_path, config=self.cfg)
        self.robot, self.gait = load_robot(), load_gait()
        self.exe, sim = load_executor_config(), load_sim_config()
        self.planner = Planner.from_config(self.grid, self.cfg)
        self.goal = Goal(*self.grid.goal_xy_m)
        self.font = font
        self.panels: list[Image.Image] = []
        self.log: list[str] = []
        self.on_plan = 0
        self.world = BulletWorld(robot=self.robot, sim=sim, world=spec)
        self.world.spawn_from_world()
        self.events: list = []
        self.svc = SimService(
            world=self.world,
            robot_name="r1",
            publish=lambda key, msg: self.events.append(msg) if key.endswith("/event") else None,
        )
        self.t_run0 = self.world.t_s
        self.obs = observe_state(self.svc.state(), lattice=self.lattice, config=self.exe)
        if not self.obs.ok:
            raise SystemExit(
                f"the spawned robot is not on the lattice: {self.obs.status} {self.obs.reason}"
            )
        self.state = self.obs.state
        self.visited = [self.state.cell]
        self.plan = self.planner.plan(self.state, self.goal)

    def snap(self, text: str) -> None:
        """A panel of the world now, the floor painted, labelled with ``text``."""
        rgb, ids = self.world.render_rgb(
            width=PANEL_W,
            height=PANEL_H,
            eye_m=EYE_M,
            target_m=TARGET_M,
            fov_deg=FOV_DEG,
            floor_rgba=FLOOR_RGBA,
            with_ids=True,
        )
        img = floor_overlay(
            rgb,
            ids,
            self.world.floor,
            self.lattice,
            visited=self.visited,
            ahead=[s.cell for s in self.plan.states[1:]],
        )
        t = self.world.t_s - self.t_run0
        label(img, f"{len(self.panels) + 1}   t = {t:.2f} s   {text}", self.font)
        self.panels.append(img)

    def segment_for(self, i: int, move):
        """Move ``i`` as the executor would build it (with the closed-loop landing stroke)."""
        g = self.gait
        if isinstance(move, Tumble):
            corr = landing_stroke(
                gait=self.gait,
                obs=self.obs,
                start=self.state,
                edge=move.edge,
                lattice=self.lattice,
                gain=self.exe.landing_gain,
                band=self.exe.landing_band,
            )
            g = with_stroke(self.gait, corr.stroke_scale) if corr is not None else self.gait
        return build_segment(
            run_id="picture",
            index=i,
            start=self.state,
            move=move,
            lattice=self.lattice,
            robot=self.robot,
            gait=g,
        )

    def play(self, i: int) -> None:
        """Play the plan's first move (panels at its due fractions), observe, replan."""
        move = self.plan.moves[0]
        seg = self.segment_for(i, move)
        due = sorted(f for k, f in FRAMES if k == i and f is not None)
        n_events = len(self.events)
        self.svc.handle("segment", P.encode(seg))
        t_seg = self.world.t_s
        while self.svc.player.busy:
            self.svc.play_step()
            if due and self.world.t_s - t_seg >= due[0] * seg.duration_s:
                self.snap(f"move {i + 1}: {move_name(move)}, {self.world.t_s - t_seg:.2f} s in")
                due.pop(0)
        self.observe(i, move, self.events[-1] if len(self.events) > n_events else None)

    def observe(self, i: int, move, last) -> None:
        if last is None or last.kind != "segment_done":
            raise SystemExit(f"move {i + 1}: the sim answered {last.kind if last else 'nothing'}")
        self.obs = observe_state(last.state, lattice=self.lattice, config=self.exe)
        planned = apply(self.state, move)
        if not self.obs.ok:
            raise SystemExit(f"move {i + 1}: observed {self.obs.status}: {self.obs.reason}")
        self.on_plan += self.obs.state == planned
        self.state = self.obs.state
        self.visited.append(self.state.cell)
        self.log.append(
            f"move {i + 1}: {move_name(move)}, planned {list(planned.as_tuple())}, observed "
            f"{list(self.state.as_tuple())}, t = {self.world.t_s - self.t_run0:.2f} s"
        )
        self.plan = self.planner.plan(self.state, self.goal)  # closed loop: replan

    def run(self) -> float:
        """The start panel, MOVES moves with their panels; the sim time of the run."""
        try:
            if (-1, None) in FRAMES:
                s = self.state
                self.snap(f"start {list(s.as_tuple())}, {len(self.plan.moves)} moves planned")
            for i in range(MOVES):
                self.play(i)
                if (i, None) in FRAMES:
                    self.snap(f"move {i + 1} landed: {list(self.state.as_tuple())}")
            return self.world.t_s - self.t_run0
        finally:
            self.world.close()


def contact_sheet(run: PictureRun, *, sim_s: float) -> Image.Image:
    """The panels three a row, with the caption strip below."""
    cols = 3
    rows = (len(run.panels) + cols - 1) // cols
    sheet = Image.new("RGB", (cols * PANEL_W, rows * PANEL_H + STRIP_H), (255, 255, 255))
    for k, img in enumerate(run.panels):
        sheet.paste(img, ((k % cols) * PANEL_W, (k // cols) * PANEL_H))
    d = ImageDraw.Draw(sheet)
    for k in range(1, cols):
        d.line((k * PANEL_W, 0, k * PANEL_W, rows * PANEL_H), fill=(255, 255, 255), width=2)
    for k in range(1, rows):
        d.line((0, k * PANEL_H, cols * PANEL_W, k * PANEL_H), fill=(255, 255, 255), width=2)
    sx, sy = run.lattice.centroid(run.visited[0])
    goal = run.goal
    lines = [
        f"A real PyBullet run (TinyRenderer, headless) in the default room: start cell at "
        f"({sx:.2f}, {sy:.2f}) m, goal ({goal.x_m:.1f}, {goal.y_m:.1f}) m; closed loop: plan, "
        f"play one move, observe, replan.",
        f"{MOVES} moves in {sim_s:.1f} s of sim time (t counts from the settled start); "
        f"{run.on_plan} of {MOVES} landings observed in the planned cell. "
        f"States: [m, n, p, limbs A, B, C, up].",
        f"Floor: lattice of side {run.lattice.side_m:.2f} m; blue: cells the robot was observed "
        f"in; orange: the rest of the current plan. Limbs 0-3: red, blue, green, yellow. "
        f"Dark boxes: walls, crate, rock.",
    ]
    for k, text in enumerate(lines):
        d.text((8, rows * PANEL_H + 6 + 17 * k), text, fill=(30, 30, 30), font=run.font)
    return sheet


def main() -> Path:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT, help=f"PNG to write (default {OUT})")
    args = ap.parse_args()
    wall0 = time.perf_counter()
    run = PictureRun(load_font())
    sim_s = run.run()
    sheet = contact_sheet(run, sim_s=sim_s)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(args.out, optimize=True)
    print("\n".join(run.log))
    print(
        f"wrote {args.out} ({sheet.width} x {sheet.height} px, "
        f"{args.out.stat().st_size // 1024} kB): {MOVES} moves, {sim_s:.1f} s sim, "
        f"{time.perf_counter() - wall0:.1f} s wall"
    )
    return args.out


if __name__ == "__main__":
    main()
