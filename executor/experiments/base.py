"""What an experiment is: a grid of trials, a trial function, a summary and a report section.

A :class:`Trial` is everything one worker needs (picklable, JSON-able); ``run_trial`` is a
module-level function so a process pool or a Dask worker can import it by name. The framework
(executor.experiments.runner) calls ``plan``, runs every trial, hands the trials and their
results to ``summarise`` (one row per cell) and the rows to ``report`` (plots and markdown).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

#: the key a failed trial's result carries: the error text (the sweep goes on)
ERROR_KEY = "error"


@dataclass(frozen=True)
class Trial:
    experiment: str
    #: the row keys this trial belongs to, e.g. (("gait", "tumble"), ("f_hz", 0.75))
    cell: tuple[tuple[str, Any], ...]
    index: int  # trial number within its cell
    seed: int
    #: anything else the trial function needs
    params: tuple[tuple[str, Any], ...] = ()

    def get(self, key: str, default: Any = None) -> Any:
        """A cell key or a parameter by name."""
        for k, v in self.cell + self.params:
            if k == key:
                return v
        return default

    @property
    def label(self) -> str:
        keys = ", ".join(f"{k}={v}" for k, v in self.cell)
        return f"{self.experiment}[{keys}]#{self.index}"


@dataclass(frozen=True)
class Experiment:
    name: str
    title: str
    #: plan(trials=N or None, quick=bool) -> the trials (None: the experiment's own count)
    plan: Callable[..., list[Trial]]
    run_trial: Callable[[Trial], dict]
    summarise: Callable[[list[Trial], list[dict]], list[dict]]
    #: report(rows, out_dir) -> the markdown section (PNG plots written into out_dir)
    report: Callable[[list[dict], Path], str]


def seeded(trials: list[Trial], base_seed: int) -> list[Trial]:
    """The trials with seeds from ``base_seed`` and their index: trial k of every cell gets the
    same seed, so the cells of a grid see the same perturbations (common random numbers)."""
    return [replace(t, seed=(base_seed * 1_000_003 + t.index * 7919) % (1 << 31)) for t in trials]


def group(trials: list[Trial], results: list[dict]) -> dict[tuple, list[dict]]:
    """Results by cell, in the order the cells first appear."""
    out: dict[tuple, list[dict]] = {}
    for t, r in zip(trials, results, strict=True):
        out.setdefault(t.cell, []).append(r)
    return out


def failed(result: dict) -> bool:
    return ERROR_KEY in result


def mean(values: list[float]) -> float | None:
    """The mean of the finite values (None when there are none: JSON null)."""
    xs = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    return sum(xs) / len(xs) if xs else None


def ratio(ours: float | None, paper: float | None) -> float | None:
    """ours / paper, None where either is missing."""
    if ours is None or paper is None or paper == 0:
        return None
    return ours / paper


def fmt(value: Any, spec: str = ".2f") -> str:
    """A table cell: numbers formatted, None as '-'."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float | int):
        return format(value, spec) if math.isfinite(value) else "-"
    return str(value)
