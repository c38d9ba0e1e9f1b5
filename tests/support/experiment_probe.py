"""A tiny experiment for the framework's tests: a real computation per trial, one that raises.

Each trial integrates a damped oscillator (``steps`` explicit steps, dt 1 ms) from the trial's
seed and reports its final energy; trial ``fail_index`` of every cell raises, so the tests see
a failed result carried through the pool. ``report`` writes a real PNG.

With ``TUMBLE_PROBE_RENDEZVOUS`` set to a directory, every trial first leaves its process id there
and waits (at most 60 s) until two different processes have: a test of "two workers share the
sweep" that does not depend on how fast the second worker starts on a loaded machine.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np

from executor.experiments.base import Experiment, Trial, fmt, group, mean


def plan(*, trials: int | None = None, quick: bool = False) -> list[Trial]:
    n = trials or (2 if quick else 3)
    return [
        Trial("probe", (("damping", c),), i, 0, (("steps", 2000), ("fail_index", 1)))
        for c in (0.1, 0.5)
        for i in range(n)
    ]


def _rendezvous(directory: str, *, wait_s: float = 60.0) -> None:
    """Leave this process's id in ``directory`` and wait until two processes have."""
    Path(directory, f"{os.getpid()}.pid").touch()
    deadline = time.monotonic() + wait_s
    while len(list(Path(directory).glob("*.pid"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.02)


def run_trial(trial: Trial) -> dict:
    if os.environ.get("TUMBLE_PROBE_RENDEZVOUS"):
        _rendezvous(os.environ["TUMBLE_PROBE_RENDEZVOUS"])
    if trial.index == trial.get("fail_index"):
        raise ValueError(f"planted failure of trial {trial.index}")
    rng = np.random.default_rng(trial.seed)
    x, v, c = float(rng.uniform(0.5, 1.5)), 0.0, float(trial.get("damping"))
    e0 = 0.5 * x * x
    for _ in range(int(trial.get("steps"))):
        v += (-x - c * v) * 1e-3
        x += v * 1e-3
    return {"success": True, "energy_ratio": (0.5 * x * x + 0.5 * v * v) / e0, "seed": trial.seed}


def summarise(trials: list[Trial], results: list[dict]) -> list[dict]:
    rows = []
    for cell, rs in group(trials, results).items():
        ok = [r for r in rs if "error" not in r]
        rows.append(
            {
                **dict(cell),
                "trials": len(rs),
                "success_rate": len(ok) / len(rs),
                "energy_ratio": mean([r["energy_ratio"] for r in ok]),
                "expected_ratio": math.exp(-dict(cell)["damping"] * 2.0),
            }
        )
    return rows


def report(rows: list[dict], out: Path) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot([r["damping"] for r in rows], [r["energy_ratio"] for r in rows], "o-")
    fig.savefig(out / "probe.png", dpi=60)
    plt.close(fig)
    lines = ["| damping | trials | success | energy ratio | expected |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['damping']} | {r['trials']} | {fmt(r['success_rate'])} | "
            f"{fmt(r['energy_ratio'], '.3f')} | {fmt(r['expected_ratio'], '.3f')} |"
        )
    return "![probe](probe.png)\n\n" + "\n".join(lines)


EXPERIMENT = Experiment(
    name="probe",
    title="Probe: a damped oscillator",
    plan=plan,
    run_trial=run_trial,
    summarise=summarise,
    report=report,
)
