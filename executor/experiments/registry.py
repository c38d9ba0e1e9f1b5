"""The experiments by name: ``tumble experiment NAME`` imports ``module:ATTRIBUTE`` lazily."""

from __future__ import annotations

import importlib

from executor.experiments.base import Experiment
from lattice_planner.errors import BadInput

EXPERIMENTS: dict[str, str] = {
    "energy": "executor.experiments.energy:EXPERIMENT",
    "paths": "executor.experiments.paths:EXPERIMENT",
    "terrain": "executor.experiments.terrain:EXPERIMENT",
    "window": "executor.experiments.window:EXPERIMENT",
}


def names() -> list[str]:
    return sorted(EXPERIMENTS)


def load(name: str) -> Experiment:
    """The experiment registered as ``name``; BadInput naming the known ones otherwise."""
    target = EXPERIMENTS.get(name)
    if target is None:
        raise BadInput(f"unknown experiment {name!r} (known: {', '.join(names()) or 'none'})")
    module, _, attribute = target.partition(":")
    experiment = getattr(importlib.import_module(module), attribute)
    if not isinstance(experiment, Experiment):
        raise TypeError(f"{target} is not an Experiment")
    return experiment
