"""The executor's subcommands: ``segments``, ``serve`` / ``goal`` / ``cancel``, ``estop``,
``demo``, ``view``, ``experiment`` (the paper's experiments) and the ``map`` group (``map
info``; more actions beside it: executor/cli/map/)."""

from __future__ import annotations

import argparse

from executor.cli import demo, estop, experiment, map, segments, serve, view


def register(sub: argparse._SubParsersAction) -> None:
    for module in (segments, serve, estop, demo, view, map, experiment):
        module.register(sub)
