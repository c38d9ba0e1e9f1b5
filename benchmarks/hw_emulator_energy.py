"""Energy of each move on the rig emulator, beside the shared pneumatic model's own figures.

The four-move plan of tests/test_hw_emulator.py (tumble, pivot, crawl, tumble from
(0, 0, 0, 1, 0, 2, 3), lattice side 0.426 m, the robot file's gaits) played by the hw
backend's player and governor around the rig emulator on a fake clock (tests/support/hw.py's
Rig: the same harness the tests use). Columns: what the emulator's sensors give (its supply
droops under flow and its PFM711 saturates near 106 L/min), the model's true air in the rig's
convention (gauge supply x ANR flow) and the model's figure as a 100 L/min meter would read it.

    python benchmarks/hw_emulator_energy.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from executor.robot.pneumatic import PneumaticConfig, segment_energy  # noqa: E402
from hw_backend.player import prepare  # noqa: E402
from support.hw import ROBOT, Rig, plan_segments  # noqa: E402


def describe(seg) -> str:
    return f"{seg.kind}, {seg.duration_s:.2f} s + {seg.settle_s:g} s settle"


def main() -> int:
    t0 = time.monotonic()
    rig = Rig()
    rows = []
    for seg in plan_segments():
        rig.player.start(prepare(seg, robot=ROBOT, rig=rig.rig))
        rig.run(seg.duration_s + seg.settle_s + 0.5, until=lambda: rig.player.busy is None)
        rig.run(0.2)
        done = [n for n in rig.notices if n.kind == "segment_done"][-1]
        model = segment_energy(seg, robot=ROBOT, pneumatic=PneumaticConfig())
        rows.append((describe(seg), done.record.energy_j, model.energy_j, model.metered_j))
    print("| move (robot file gait) | emulator, its sensors (J) | model, true air (J) | model, "
          "metered (J) |")  # fmt: skip
    print("|---|---|---|---|")
    for what, emu, true, metered in rows:
        print(f"| {what} | {emu:.0f} | {true:.0f} | {metered:.0f} |")
    print(f"\npeak true pressure {rig.peak_true_bar:.2f} bar; {time.monotonic() - t0:.1f} s wall")
    return 0


if __name__ == "__main__":
    sys.exit(main())
