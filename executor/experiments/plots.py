"""matplotlib for the experiments' PNGs, headless (the Agg backend), imported when plotting."""

from __future__ import annotations

from typing import Any


def pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
