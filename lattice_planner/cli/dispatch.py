"""The ``tumble`` console script: one dispatcher, subcommands owned by each package.

Packages register their subcommands through the ``tumble.commands`` entry-point
group (see pyproject.toml), so this module imports no package above the core.
An error a subcommand raises (the project's one hierarchy, lattice_planner.errors)
is printed as ``tumble <command>: <message>``; its class decides the exit status
(``exit_status``: 2 bad input, 3 no plan, 1 otherwise unless the class says).
"""

from __future__ import annotations

import argparse
import re
import signal
import sys
import threading
from importlib.metadata import PackageNotFoundError, entry_points, version

from lattice_planner.cli.args import TumbleParser
from lattice_planner.errors import TumbleError

_NEG = re.compile(r"^-(\d|\.\d)")


def normalise_argv(argv: list[str]) -> list[str]:
    """Let ``--start -1.5,2`` mean ``--start=-1.5,2``; everything after ``--`` is left as is."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        tok = argv[i]
        if tok == "--":
            return out + argv[i:]
        if (
            tok.startswith("--")
            and "=" not in tok
            and i + 1 < len(argv)
            and _NEG.match(argv[i + 1])
        ):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def package_version() -> str:
    try:
        return version("tumble-stack")
    except PackageNotFoundError:  # pragma: no cover  (a source tree that was never installed)
        return "unknown"


def build_parser() -> argparse.ArgumentParser:
    parser = TumbleParser(
        prog="tumble",
        description="Plan, run and inspect tumbling tetrahedral robots. "
        "`tumble COMMAND --help` for each command; the shared flags: docs/cli.md.",
        exit_codes={0: "done", 1: "a part failed", 2: "bad input (see the message)"},
    )
    parser.add_argument("--version", action="version", version=f"tumble {package_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for ep in sorted(entry_points(group="tumble.commands"), key=lambda e: e.name):
        try:
            register = ep.load()
        except ImportError as exc:  # a part whose optional dependency is missing
            print(f"tumble: subcommands of {ep.name!r} unavailable: {exc}", file=sys.stderr)
            continue
        register(sub)
    return parser


def interruptible() -> None:
    """Make SIGINT raise KeyboardInterrupt even when the process was started with it ignored.

    A shell without job control (a CI script, ``cmd &``) starts background children with
    SIGINT ignored, and Python then installs no handler of its own: ``kill -INT`` (and
    ``tumble demo`` stopping its children) would do nothing. Every ``tumble`` command stops
    cleanly on SIGINT, so it takes the signal back.
    """
    if threading.current_thread() is threading.main_thread() and (
        signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    ):
        signal.signal(signal.SIGINT, signal.default_int_handler)


def main(argv: list[str] | None = None) -> int:
    interruptible()
    args_in = normalise_argv(list(sys.argv[1:] if argv is None else argv))
    parser = build_parser()
    args = parser.parse_args(args_in)
    name = getattr(args, "command_path", None) or args.command
    try:
        return int(args.func(args) or 0)
    except TumbleError as exc:
        print(f"tumble {name}: {exc}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt:
        print(f"tumble {name}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
