"""What an experiment leaves in its output folder.

``DIR/<name>.json``: the summary rows (a JSON list, fields named with their units);
``DIR/<name>.trials.jsonl``: every trial's cell, seed and raw result, one a line;
``DIR/<name>.md``: the experiment's report section (its PNG plots beside it); and
``DIR/report.md``: the sections of every experiment written to DIR, rebuilt on each write.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from executor.experiments.base import Trial
from lattice_planner.errors import BadInput

REPORT = "report.md"


@dataclass(frozen=True)
class RunInfo:
    """How the sweep ran (printed under the section's title)."""

    command: str
    trials: int
    failed: int
    where: str  # "4 local worker processes" / "Dask cluster tcp://..."
    wall_s: float
    seed: int


def out_dir(path: str | Path) -> Path:
    """The output folder (made if missing); BadInput if it is a file or cannot be made."""
    out = Path(path).expanduser()
    if out.exists() and not out.is_dir():
        raise BadInput(f"--out {out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadInput(f"--out {out}: cannot make the folder ({exc.strerror})") from None
    return out


def clean(value: Any) -> Any:
    """``value`` as strict JSON: NaN and infinities become null, tuples lists."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [clean(v) for v in value]
    return value


def write(
    out: Path,
    *,
    name: str,
    title: str,
    rows: list[dict],
    trials: list[Trial],
    results: list[dict],
    section: str,
    info: RunInfo,
) -> Path:
    """Write the experiment's files into ``out`` and rebuild report.md; its path."""
    (out / f"{name}.json").write_text(json.dumps(clean(rows), indent=1, allow_nan=False) + "\n")
    with (out / f"{name}.trials.jsonl").open("w") as fh:
        for t, r in zip(trials, results, strict=True):
            line = {"cell": dict(t.cell), "index": t.index, "seed": t.seed, "result": r}
            fh.write(json.dumps(clean(line), allow_nan=False) + "\n")
    head = (
        f"## {title}\n\n`{info.command}`: {info.trials} trials ({info.failed} failed) on "
        f"{info.where}, {info.wall_s:.0f} s wall, seed {info.seed}; rows in `{name}.json`, every "
        f"trial in `{name}.trials.jsonl`.\n\n"
    )
    (out / f"{name}.md").write_text(head + section.strip() + "\n")
    return rebuild(out)


def rebuild(out: Path) -> Path:
    """report.md from every section in ``out`` (by experiment name)."""
    sections = sorted(p for p in out.glob("*.md") if p.name != REPORT)
    text = "# The paper's experiments in the sim\n\n" + "\n".join(p.read_text() for p in sections)
    path = out / REPORT
    path.write_text(text)
    return path
