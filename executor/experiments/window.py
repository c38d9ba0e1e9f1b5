"""``tumble experiment window``: tumble success against the actuation frequency.

One trial = one Table II tumble (edge 0, 1, 2 in turn) from rest on an open flat floor,
perturbed (executor.experiments.trial), at ``f_hz``; it succeeds when the robot ends in the
planned cell with the planned up limb (executor.run.observe), judged once the robot has come
to rest (the sim ends a segment after its settle hold and the hub's stop,
sim_backend.service.LANDED_HUB_SPEED_M_S). Cells: 0.25-1.40 Hz in 0.05 Hz steps, with the
pneumatic model (the limbs bend to the pressures the muscles reached: ITV, tube, PMA volume;
docs/pneumatics.md) and without it (``limbs_follow = "command"``: the bend follows the
command). The paper: its sim tumbled from 0.55 to 1.0 Hz, the rig from 0.65 to 0.90 Hz (best
0.75 Hz), failing above 0.9 Hz where the PMAs and tubes cannot follow.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from executor.experiments.base import Experiment, Trial, failed, fmt, group, mean
from executor.experiments.plots import pyplot, save
from executor.experiments.trial import Setup, floor_grid, segment_run
from lattice_planner.lattice import Tumble

NAME = "window"
FULL_HZ = tuple(round(0.25 + 0.05 * k, 2) for k in range(24))  # 0.25 .. 1.40
QUICK_HZ = tuple(round(0.25 + 0.10 * k, 2) for k in range(11))  # 0.25 .. 1.25
TRIALS, QUICK_TRIALS = 10, 2
PAPER_SIM_HZ = (0.55, 1.0)
PAPER_RIG_HZ = (0.65, 0.90)
PAPER_BEST_HZ = 0.75
START_XY = (1.2, 1.2)


def plan(*, trials: int | None = None, quick: bool = False) -> list[Trial]:
    n = trials or (QUICK_TRIALS if quick else TRIALS)
    return [
        Trial(NAME, (("f_hz", f), ("pneumatic", p)), i, 0)
        for p in (True, False)
        for f in (QUICK_HZ if quick else FULL_HZ)
        for i in range(n)
    ]


def run_trial(trial: Trial) -> dict:
    setup = Setup.load()
    pneumatic = setup.pneumatic
    if not trial.get("pneumatic"):
        pneumatic = replace(pneumatic, limbs_follow="command")
    peak = [0.0]

    def note(state) -> None:
        peak[0] = max([peak[0], *(state.pressures_bar or [])])

    run = segment_run(
        Tumble(trial.index % 3),
        seed=trial.seed,
        grid=floor_grid(size_m=(2.4, 2.4), start_xy_m=START_XY),
        start_xy_m=START_XY,
        frequency_hz=float(trial.get("f_hz")),
        pneumatic=pneumatic,
        watch=note,
        setup=setup,
    )
    dx = run.end_xy_m[0] - run.start_xy_m[0]
    dy = run.end_xy_m[1] - run.start_xy_m[1]
    return {
        "success": run.landed,
        "observed": run.observed.status,
        "ended_in": list(run.observed.state.as_tuple()) if run.observed.state else None,
        "planned": list(run.planned.as_tuple()),
        "step_m": (dx * dx + dy * dy) ** 0.5,
        "time_s": run.time_s,
        "energy_j": run.energy_j,
        "peak_pressure_bar": peak[0],
    }


def in_paper(f_hz: float, window: tuple[float, float]) -> bool:
    return window[0] - 1e-9 <= f_hz <= window[1] + 1e-9


def summarise(trials: list[Trial], results: list[dict]) -> list[dict]:
    rows = []
    for cell, rs in group(trials, results).items():
        c = dict(cell)
        ok = [r for r in rs if r.get("success")]
        rows.append(
            {
                "f_hz": c["f_hz"],
                "pneumatic": c["pneumatic"],
                "trials": len(rs),
                "failed_trials": sum(failed(r) for r in rs),
                "success_rate": len(ok) / len(rs),
                "step_m": mean([r["step_m"] for r in ok]),
                "energy_j": mean([r["energy_j"] for r in ok]),
                "peak_pressure_bar": mean([r["peak_pressure_bar"] for r in rs if not failed(r)]),
                "paper_sim_tumbles": in_paper(c["f_hz"], PAPER_SIM_HZ),
                "paper_rig_tumbles": in_paper(c["f_hz"], PAPER_RIG_HZ),
            }
        )
    return rows


def edges(rows: list[dict]) -> dict:
    """The window of one model's rows: the lower edge (the highest f at or under which every
    cell is below 50 % and above which the next is not) and the upper edge (the first f above
    the best cell below 50 %), and whether the issue's targets hold."""
    rows = sorted(rows, key=lambda r: r["f_hz"])
    fs = [r["f_hz"] for r in rows]
    rate = {r["f_hz"]: r["success_rate"] for r in rows}
    best = max(fs, key=lambda f: (rate[f], -abs(f - PAPER_BEST_HZ)))
    low = [f for f in fs if f < best and rate[f] < 0.5]
    high = [f for f in fs if f > best and rate[f] < 0.5]
    lower = max(low) if low else None
    upper = min(high) if high else None
    core = [rate[f] for f in fs if 0.65 - 1e-9 <= f <= 0.85 + 1e-9]
    return {
        "best_hz": best,
        "lower_edge_hz": lower,
        "upper_edge_hz": upper,
        "core_min_success": min(core) if core else None,
        "core_met": bool(core) and min(core) >= 0.9,
        "upper_met": upper is not None and abs(upper - PAPER_RIG_HZ[1]) <= 0.15 + 1e-9,
        "lower_met": lower is not None
        and 0.40 - 1e-9 <= lower <= 0.60 + 1e-9
        and all(rate[f] < 0.5 for f in fs if f <= lower),
    }


def report(rows: list[dict], out: Path) -> str:
    _plot(rows, out / "window.png")
    lines = [
        "![success against frequency](window.png)",
        "",
        f"Paper: sim tumbled {PAPER_SIM_HZ[0]}-{PAPER_SIM_HZ[1]} Hz, rig {PAPER_RIG_HZ[0]}-"
        f"{PAPER_RIG_HZ[1]} Hz, best {PAPER_BEST_HZ} Hz.",
        "",
        "| f (Hz) | success, pneumatic | success, no plant | step (m), pneumatic | "
        "energy (J), pneumatic | peak muscle pressure reached (bar) | paper sim | paper rig |",
        "|---|---|---|---|---|---|---|---|",
    ]
    by = {(r["f_hz"], r["pneumatic"]): r for r in rows}
    for f in sorted({r["f_hz"] for r in rows}):
        p, c = by.get((f, True), {}), by.get((f, False), {})
        lines.append(
            f"| {f:.2f} | {fmt(p.get('success_rate'))} ({p.get('trials', 0)}) | "
            f"{fmt(c.get('success_rate'))} ({c.get('trials', 0)}) | "
            f"{fmt(p.get('step_m'), '.3f')} | {fmt(p.get('energy_j'), '.0f')} | "
            f"{fmt(p.get('peak_pressure_bar'))} | "
            f"{_tumbles(f, PAPER_SIM_HZ)} | {_tumbles(f, PAPER_RIG_HZ)} |"
        )
    lines += ["", "| model | best (Hz) | lower edge (Hz) | upper edge (Hz) | min success "
              "0.65-0.85 Hz | targets: core >= 90 % / upper within 0.15 of 0.90 / lower 0.40-"
              "0.60 |", "|---|---|---|---|---|---|"]  # fmt: skip
    for model, pneu in (("pneumatic", True), ("no plant", False)):
        e = edges([r for r in rows if r["pneumatic"] is pneu])
        lines.append(
            f"| {model} | {fmt(e['best_hz'])} | {fmt(e['lower_edge_hz'])} | "
            f"{fmt(e['upper_edge_hz'])} | {fmt(e['core_min_success'])} | "
            f"{_met(e['core_met'])} / {_met(e['upper_met'])} / {_met(e['lower_met'])} |"
        )
    return "\n".join(lines)


def _tumbles(f_hz: float, window: tuple[float, float]) -> str:
    return "tumbles" if in_paper(f_hz, window) else "-"


def _met(ok: bool) -> str:
    return "met" if ok else "missed"


def _plot(rows: list[dict], path: Path) -> None:
    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.2))
    ax.axvspan(*PAPER_SIM_HZ, color="0.88", label="paper sim window")
    ax.axvspan(*PAPER_RIG_HZ, color="0.7", alpha=0.6, label="paper rig window")
    ax.axvline(PAPER_BEST_HZ, color="k", ls=":", lw=1, label="paper best 0.75 Hz")
    styles = {
        True: ("tab:blue", "o", 9, "pneumatic model"),
        False: ("tab:orange", "s", 4, "no plant"),
    }
    for pneu, (color, marker, size, label) in styles.items():
        rs = sorted((r for r in rows if r["pneumatic"] is pneu), key=lambda r: r["f_hz"])
        fs = [r["f_hz"] for r in rs]
        ax.plot(fs, [100 * r["success_rate"] for r in rs], marker=marker, ms=size, color=color,
                mfc="none" if pneu else color, label=f"ours, {label}")  # fmt: skip
        bx.plot(fs, [r["step_m"] for r in rs], marker=marker, ms=size / 1.5, color=color,
                label=f"step (m), {label}")  # fmt: skip
    ax.axhline(50, color="r", lw=0.8, ls="--")
    ax.set_xlabel("actuation frequency (Hz)")
    ax.set_ylabel("tumbles landed in the planned cell (%)")
    ax.set_ylim(-5, 105)
    ax.legend(loc="lower center", fontsize=8)
    ax.set_title("Tumble success against frequency")
    step = Setup.load().config.lattice.step_m  # the robot file's lattice
    bx.axhline(step, color="k", ls=":", lw=1, label=f"lattice step a / sqrt 3 ({step:.3f} m)")
    bx.set_xlabel("actuation frequency (Hz)")
    bx.set_ylabel("hub step of a tumble (m)")
    bx.legend(loc="lower left", fontsize=8)
    cx = bx.twinx()
    rs = sorted((r for r in rows if r["pneumatic"] is True), key=lambda r: r["f_hz"])
    cx.plot([r["f_hz"] for r in rs], [r.get("peak_pressure_bar") for r in rs], "g^--", ms=4)
    cx.set_ylabel("peak muscle pressure reached (bar), green", color="g")
    bx.set_title("What the plant changes: step and pressure reached")
    save(fig, path)


EXPERIMENT = Experiment(
    name=NAME,
    title="Window: tumble success against frequency",
    plan=plan,
    run_trial=run_trial,
    summarise=summarise,
    report=report,
)
