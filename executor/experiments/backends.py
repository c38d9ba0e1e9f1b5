"""In-process backends found through the ``tumble.backends`` entry points.

The executor never imports a backend package: ``open_backend("sim", world=spec, ...)`` loads
the class the entry point ``sim`` names (``sim_backend.local:LocalSim``) and opens it with the
keyword arguments given; :class:`InProcessBackend` wraps it as the run loop's BackendPort,
turning the segment's last event into a SegmentOutcome with the backend's own energy.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

from executor.run.ports import SegmentOutcome
from executor.wire import protocol as P
from lattice_planner.errors import BadInput, Unavailable

BACKEND_GROUP = "tumble.backends"


class BackendMissing(Unavailable):
    """No in-process backend of that name is installed."""

    code = "backend_missing"


def backend_class(name: str) -> Any:
    """The class behind the ``tumble.backends`` entry point ``name``."""
    found = [ep for ep in entry_points(group=BACKEND_GROUP) if ep.name == name]
    if not found:
        known = sorted(ep.name for ep in entry_points(group=BACKEND_GROUP))
        raise BackendMissing(
            f"no in-process backend {name!r} is installed (entry points {BACKEND_GROUP}: "
            f"{', '.join(known) or 'none'})"
        )
    return found[0].load()


def open_backend(name: str, **options: Any) -> InProcessBackend:
    """The backend ``name`` opened with ``options`` (for ``sim``: world, robot_file, seed,
    sim_scale, sim_set, pneumatic; see sim_backend.local.LocalSim.open)."""
    try:
        local = backend_class(name).open(**options)
    except TypeError as exc:
        raise BadInput(f"backend {name!r}: {exc}") from None
    return InProcessBackend(local)


class InProcessBackend:
    """A BackendPort over an object with ``play(segment, cancel=, until=)``, ``stop``,
    ``latest_state`` and ``close`` that plays segments on the caller's thread."""

    def __init__(self, local: Any) -> None:
        self.local = local

    @property
    def sim_s(self) -> float:
        """Backend time played by segments (s)."""
        return float(getattr(self.local, "sim_s", 0.0))

    def execute(
        self, segment: P.Segment, *, timeout_s: float, cancel: threading.Event
    ) -> SegmentOutcome:
        """Play ``segment`` to its end (``timeout_s`` does not apply: the backend's own clock
        bounds a segment)."""
        return self.play(segment, cancel=cancel)

    def play(
        self,
        segment: P.Segment,
        *,
        cancel: threading.Event | None = None,
        until: Callable[[P.RobotState], bool] | None = None,
    ) -> SegmentOutcome:
        """Like :meth:`execute`; ``until(state)`` stops the segment once it holds."""
        start = self.local.latest_state()
        ev = self.local.play(segment, cancel=cancel, until=until)
        if ev is None:
            return SegmentOutcome("cancelled", state=self.local.latest_state(), reason="cancelled")
        return SegmentOutcome.from_event(ev, start_energy_j=start.energy_j)

    def stop(self, reason: str) -> None:
        self.local.stop(reason)

    def latest_state(self) -> P.RobotState | None:
        return self.local.latest_state()

    def close(self) -> None:
        self.local.close()

    def __enter__(self) -> InProcessBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
