"""The argument vocabulary every ``tumble`` subcommand shares (docs/cli.md).

One parser per kind of value (positions ``X,Y`` in metres, limb orders ``A,B,C,U``, plain
numbers, move lists, recording files), each raising :class:`BadInput` that names the flag, and
:class:`TumbleParser`, the ``argparse`` parser class the dispatcher creates every subcommand's
parser with. Its ``add_*`` methods declare each shared flag once (name, metavar, type, help),
so a package that registers a subcommand (the backends too) gets the same vocabulary from the
parser it is handed, without importing the planner. The parser also

* prints every help with the defaults, the allowed values and the exit codes
  (``exit_codes=`` of ``add_parser``);
* reports a usage error in the usage of the subcommand it belongs to, with a close-match
  hint (``did you mean --goal-up?``), also for an unknown option or subcommand;
* takes ``-1``, ``-1.5`` and ``-1,-2`` as values, not as options.
"""

from __future__ import annotations

import argparse
import difflib
import json
import math
import re
import textwrap
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn, TypeVar

from lattice_planner.errors import BadInput
from lattice_planner.lattice import MOVE_KINDS, validate_limbs
from lattice_planner.plan import OBJECTIVES, parse_move_kinds

T = TypeVar("T")

MAP_HELP = (
    "the map: a ROS map_server YAML, a world YAML or a MovingAI .map file, or 'default' "
    "(the packaged room) (default: default)"
)
DEFAULT_ROBOT_TEXT = "the packaged executor/data/robot.toml"
TIMEOUT_HELP = "the planning budget in seconds: the planner gives up with code timeout after it"

#: names people try that mean one of ours (a hint, never an alias)
SYNONYMS = {
    "--up-limb": "--goal-up",
    "--up": "--goal-up",
    "--limb-up": "--goal-up",
    "--config-file": "--robot-file",
    "--robot-config": "--robot-file",
    "--map-file": "--map",
    "--endpoint": "--connect",
    "--port": "--connect",
    "--yaw": "--psi",
    "--rotation": "--psi",
    "--budget": "--timeout",
}
#: what argparse takes for a value rather than an option: -1, -1.5, .5, -1,-2 (an X,Y)
_NUMBERISH = re.compile(r"^-\d+$|^-\d*\.\d+$|^-?\d*\.?\d+(e-?\d+)?,\s*-?\d*\.?\d+(e-?\d+)?$")


# --------------------------------------------------------------------------- value parsers


def parse_number(text: str, *, flag: str, positive: bool = False) -> float:
    """A finite number (> 0 with ``positive``)."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise BadInput(f"{flag} must be a number, got {text!r}") from None
    if not math.isfinite(value) or (positive and value <= 0):
        raise BadInput(f"{flag} must be a finite number{' > 0' if positive else ''}, got {text!r}")
    return value


def parse_positive(text: str, *, flag: str) -> float:
    """A finite number > 0."""
    return parse_number(text, flag=flag, positive=True)


def parse_nonnegative(text: str, *, flag: str) -> float:
    """A finite number >= 0."""
    value = parse_number(text, flag=flag)
    if value < 0:
        raise BadInput(f"{flag} must be >= 0, got {text!r}")
    return value


def parse_whole(text: str, *, flag: str, minimum: int = 0) -> int:
    """A whole number >= ``minimum``."""
    try:
        value = int(str(text).strip())
    except ValueError:
        value = None
    if value is None or value < minimum:
        raise BadInput(f"{flag} must be a whole number >= {minimum}, got {text!r}")
    return value


def parse_count(text: str, *, flag: str) -> int:
    """A count (of trials, workers, ...): a whole number >= 1."""
    return parse_whole(text, flag=flag, minimum=1)


def parse_seed(text: str, *, flag: str) -> int:
    """A random seed: a whole number >= 0."""
    return parse_whole(text, flag=flag, minimum=0)


def parse_numbers(text: str, *, flag: str, count: int, what: str) -> tuple[float, ...]:
    """``count`` finite numbers separated by commas; ``what`` says what they are in the message."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != count or not all(parts):
        raise BadInput(f"{flag} must be {what}, got {text!r}")
    values = []
    for part in parts:
        try:
            value = float(part)
        except ValueError:
            raise BadInput(f"{flag} must be {what}, got {text!r}") from None
        if not math.isfinite(value):
            raise BadInput(f"{flag} must be {what} (finite), got {text!r}")
        values.append(value)
    return tuple(values)


def parse_xy(text: str, *, flag: str) -> tuple[float, float]:
    """A position ``X,Y`` in metres."""
    x, y = parse_numbers(text, flag=flag, count=2, what="X,Y (two numbers in metres)")
    return (x, y)


def parse_limbs(text: str, *, flag: str) -> tuple[int, int, int, int]:
    """A limb order ``A,B,C,U``: the limbs at slots 0, 1, 2 and the up limb."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [int(p) for p in parts]
    except ValueError:
        raise BadInput(f"{flag} must be four limb numbers A,B,C,U (0..3), got {text!r}") from None
    try:
        return validate_limbs(values)
    except BadInput as exc:
        raise BadInput(f"{flag}: {exc}") from None


def parse_moves(text: str, *, flag: str) -> tuple[str, ...]:
    """A move list ``tumble,pivot,crawl`` (any non-empty subset)."""
    try:
        return parse_move_kinds(text)
    except BadInput:
        raise BadInput(
            f"{flag} must be a comma list of {', '.join(MOVE_KINDS)}, got {text!r}"
        ) from None


def parse_port(text: str, *, flag: str) -> int:
    """A TCP port 1..65535."""
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 1 <= port <= 65535:
        raise BadInput(f"{flag} must be a TCP port 1..65535, got {text!r}")
    return port


def rrd_path(text: str) -> Path:
    """A recording file: a path ending in .rrd that is not a folder."""
    path = Path(text).expanduser()
    if path.suffix.lower() != ".rrd":
        raise BadInput(f"{text!r}: a recording file must end in .rrd")
    if path.is_dir():
        raise BadInput(f"{text!r} is a directory; give a file name ending in .rrd")
    return path


def argtype(parse: Callable[..., T], flag: str) -> Callable[[str], T]:
    """``parse`` as an argparse ``type=``: a BadInput becomes argparse's usage error."""

    def convert(text: str) -> T:
        try:
            return parse(text, flag=flag)
        except BadInput as exc:
            raise argparse.ArgumentTypeError(exc.message) from None

    convert.__name__ = getattr(parse, "__name__", "value")
    return convert


def close_match(word: str, candidates: list[str]) -> str | None:
    """The candidate ``word`` most likely meant (a known synonym first), or None."""
    if word in SYNONYMS and SYNONYMS[word] in candidates:
        return SYNONYMS[word]
    found = difflib.get_close_matches(word, candidates, n=1, cutoff=0.6)
    return found[0] if found else None


# --------------------------------------------------------------------------- help


class TumbleFormatter(argparse.RawDescriptionHelpFormatter):
    """Every option's default and allowed values shown; descriptions and epilogs wrapped by
    paragraph, an indented line (a table row, an exit code) kept as a row with a hanging
    indent."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        out = []
        for para in text.split("\n\n"):
            if para.startswith(" ") or "\n " in para:
                rows = []
                for line in para.splitlines():
                    head = re.match(r"\s*\S+\s+", line)
                    hang = len(head.group(0)) if head else 0
                    rows.append(
                        textwrap.fill(
                            line,
                            width,
                            initial_indent=indent,
                            subsequent_indent=indent + " " * min(hang, width // 2),
                        )
                        if len(line) > width
                        else indent + line
                    )
                out.append("\n".join(rows))
            else:
                out.append(
                    textwrap.fill(
                        " ".join(para.split()),
                        width,
                        initial_indent=indent,
                        subsequent_indent=indent,
                    )
                )
        return "\n\n".join(out)

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.choices and not all(str(c) in text for c in action.choices):
            text += f" (one of: {', '.join(str(c) for c in action.choices)})"
        shown = action.default not in (None, False, argparse.SUPPRESS)
        if action.nargs != 0 and shown and "default" not in text and action.option_strings:
            text += " (default: %(default)s)"
        return text


class TumbleParser(argparse.ArgumentParser):
    """The parser of ``tumble`` and of every subcommand, with the shared vocabulary."""

    def __init__(
        self,
        *args: Any,
        exit_codes: dict[int, str] | None = None,
        json_errors: bool = False,
        **kw: Any,
    ) -> None:
        """``exit_codes``: {code: meaning} for the help; ``json_errors``: a usage error also
        prints the spec's error document (code bad_request) on stdout, as every other failure
        of the command does."""
        kw.setdefault("formatter_class", TumbleFormatter)
        if exit_codes:
            lines = [f"  {code:<4d}{text}" for code, text in sorted(exit_codes.items())]
            epilog = kw.get("epilog")
            kw["epilog"] = (epilog + "\n\n" if epilog else "") + "exit codes:\n" + "\n".join(lines)
        super().__init__(*args, **kw)
        self.exit_codes = dict(exit_codes or {})
        self.json_errors = json_errors
        self._checks: list[Callable[[argparse.Namespace], None]] = []
        if hasattr(self, "_negative_number_matcher"):
            self._negative_number_matcher = _NUMBERISH

    # ------------------------------------------------------------------ errors

    def error(self, message: str) -> NoReturn:
        if self.json_errors:
            print(json.dumps({"error": {"code": "bad_request", "message": message}}), flush=True)
        super().error(message)

    def _check_value(self, action: argparse.Action, value: Any) -> None:
        if action.choices is not None and value not in action.choices:
            choices = [str(c) for c in action.choices]
            hint = close_match(str(value), choices)
            what = "subcommand" if isinstance(action, argparse._SubParsersAction) else "value"
            message = f"unknown {what} {value!r} (one of: {', '.join(choices)})"
            if hint:
                message += f"; did you mean {hint}?"
            raise argparse.ArgumentError(action, message)
        super()._check_value(action, value)

    def parse_args(self, args: Any = None, namespace: Any = None) -> argparse.Namespace:  # type: ignore[override]
        ns, extras = self.parse_known_args(args, namespace)
        target = self._chosen(ns)
        if extras:
            target.error(target._unrecognized(extras))
        for check in target._checks:
            try:
                check(ns)
            except (argparse.ArgumentTypeError, BadInput) as exc:
                target.error(str(exc))
        return ns

    def _chosen(self, ns: argparse.Namespace) -> TumbleParser:
        """The deepest subcommand parser the namespace names (self without subcommands)."""
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction):
                sub = action.choices.get(getattr(ns, action.dest, None) or "")
                if isinstance(sub, TumbleParser):
                    return sub._chosen(ns)
        return self

    def _unrecognized(self, extras: list[str]) -> str:
        flags = sorted({s for a in self._actions for s in a.option_strings if s.startswith("--")})
        parts = []
        for word in extras:
            hint = close_match(word.split("=", 1)[0], flags) if word.startswith("-") else None
            parts.append(f"{word} (did you mean {hint}?)" if hint else word)
        return "unrecognized arguments: " + " ".join(parts)

    def add_check(self, check: Callable[[argparse.Namespace], None]) -> None:
        """``check(args)`` after parsing; an ArgumentTypeError or BadInput it raises becomes this
        parser's usage error."""
        self._checks.append(check)

    # ------------------------------------------------------------------ the vocabulary

    def add_xy(self, *flags: str, **kwargs: Any) -> argparse.Action:
        """A position ``X,Y`` in metres, parsed by :func:`parse_xy`."""
        kwargs.setdefault("metavar", "X,Y")
        return self.add_argument(*flags, type=argtype(parse_xy, flags[0]), **kwargs)

    def add_limbs(self, *flags: str, **kwargs: Any) -> argparse.Action:
        """A limb order ``A,B,C,U``, parsed by :func:`parse_limbs`."""
        kwargs.setdefault("metavar", "A,B,C,U")
        return self.add_argument(*flags, type=argtype(parse_limbs, flags[0]), **kwargs)

    def add_seconds(self, flag: str, *aliases: str, help: str, **kwargs: Any) -> argparse.Action:
        """A duration in seconds (> 0)."""
        kwargs.setdefault("metavar", "S")
        return self.add_argument(
            flag, *aliases, type=argtype(parse_positive, flag), help=help, **kwargs
        )

    def add_map(self, *, positional: bool = False, resolution: bool = True) -> None:
        """``--map MAP`` (and ``MAP`` as the first positional with ``positional``) and
        ``--resolution M``."""
        if positional:
            self.add_argument(
                "map_positional",
                nargs="?",
                default=argparse.SUPPRESS,
                metavar="MAP",
                help="the map, as --map MAP (a shorthand)",
            )
        self.add_argument("--map", default="default", metavar="MAP", help=MAP_HELP)
        if positional:
            self.add_check(_merge_map)
        if resolution:
            self.add_argument(
                "--resolution",
                type=argtype(parse_positive, "--resolution"),
                default=None,
                metavar="M",
                help="metres per pixel: sets a MovingAI map's (default 0.25), re-rasterises a "
                "world YAML (default: the file's); a ROS map's file fixes its own",
            )

    def add_robot_file(self, *aliases: str, default_text: str = DEFAULT_ROBOT_TEXT) -> None:
        """``--robot-file FILE``: the robot TOML."""
        self.add_argument(
            "--robot-file",
            *aliases,
            dest="robot_file",
            default=None,
            metavar="FILE",
            help=f"the robot TOML ([robot], [lattice], [costs], [gait.*], [executor], [sim]; "
            f"docs/cli.md) (default: {default_text})",
        )

    def add_robot_name(self, *, default: str | None = "r1", default_text: str = "r1") -> None:
        """``--robot NAME``: the robot's name on the wire (``default`` None: every robot, as
        ``default_text`` says)."""
        self.add_argument(
            "--robot",
            default=default,
            metavar="NAME",
            help=f"the robot's name on the wire: its keys are tumble/NAME/... "
            f"(default {default_text})",
        )

    def add_start(self, *, default_text: str = "the map's start, else 0.7,0.7") -> None:
        """``--start X,Y`` and ``--start-limbs A,B,C,U``."""
        self.add_xy(
            "--start", default=None, help=f"start position in metres (default: {default_text})"
        )
        self.add_limbs(
            "--start-limbs",
            default=None,
            help="limbs at slots 0, 1, 2 and the up limb (default: the map's, else 1,2,3,0)",
        )

    def add_planning(self, *, timeout_default: float | None, goal: bool = True) -> None:
        """--goal-up, --moves, --objective and --timeout (the planning budget)."""
        if goal:
            self.add_argument(
                "--goal-up",
                type=int,
                choices=(0, 1, 2, 3),
                default=None,
                metavar="LIMB",
                help="require this limb (0..3) up at the goal (default: any)",
            )
        self.add_moves()
        self.add_argument(
            "--objective",
            choices=OBJECTIVES,
            default="energy",
            help="what the plan minimises: energy (J), time (s) or moves (default energy)",
        )
        budget = "none" if timeout_default is None else f"{timeout_default:g} s"
        self.add_seconds(
            "--timeout",
            default=timeout_default,
            help=f"{TIMEOUT_HELP} (default: {budget})",
        )

    def add_moves(self) -> None:
        """``--moves LIST``: the allowed moves."""
        self.add_argument(
            "--moves",
            type=argtype(parse_moves, "--moves"),
            default=MOVE_KINDS,
            metavar="LIST",
            help="allowed moves, a comma list of tumble, pivot, crawl (default: all three)",
        )

    def add_lattice(self) -> None:
        """The lattice and free-space flags of ``tumble plan`` and ``tumble map info``."""
        self.add_argument(
            "--side",
            type=argtype(parse_positive, "--side"),
            default=None,
            metavar="M",
            help="lattice side in metres (default: the robot file's, else 0.44)",
        )
        self.add_xy(
            "--origin",
            default=None,
            help="lattice origin in metres (default: the robot file's, else 0,0)",
        )
        angle = self.add_mutually_exclusive_group()
        angle.add_argument(
            "--psi",
            dest="psi_deg",
            type=argtype(parse_number, "--psi"),
            default=None,
            metavar="DEG",
            help="lattice rotation in degrees (default: the robot file's, else 0)",
        )
        angle.add_argument(
            "--psi-rad",
            dest="psi_rad",
            type=argtype(parse_number, "--psi-rad"),
            default=None,
            metavar="RAD",
            help="lattice rotation in radians, instead of --psi (default: none)",
        )
        self.add_argument(
            "--inflation",
            type=argtype(parse_number, "--inflation"),
            default=None,
            metavar="M",
            help="inflation radius in metres (default: the robot file's, else 0.02)",
        )
        self.add_argument(
            "--unknown",
            choices=("occupied", "free"),
            default="occupied",
            help="how unknown map pixels count: occupied or free (default occupied)",
        )

    def add_connect(self, *, default_text: str) -> None:
        """``--connect EP`` (repeatable) and ``--zenoh-config FILE``."""
        self.add_argument(
            "--connect",
            action="append",
            default=None,
            metavar="EP",
            help=f"a Zenoh endpoint to connect to, e.g. tcp/10.0.0.2:7447; repeatable "
            f"(default: {default_text})",
        )
        self.add_argument(
            "--zenoh-config",
            default=None,
            metavar="FILE",
            help="a full Zenoh JSON5 config (mode, endpoints, TLS, usrpwd); replaces the "
            "built-in one (default: none)",
        )

    def add_serve_wait(self, *aliases: str, default_s: float) -> None:
        """``--serve-wait S``: how long to wait for ``tumble serve`` to be reachable."""
        self.add_argument(
            "--serve-wait",
            *aliases,
            dest="serve_wait",
            type=argtype(parse_nonnegative, "--serve-wait"),
            metavar="S",
            default=default_s,
            help=f"how long to wait for tumble serve to be reachable (default {default_s:g} s)",
        )

    def add_recording_flags(self, *, rrd: bool = True) -> None:
        """``--rrd FILE`` and ``--spawn``: a Rerun recording of this run."""
        group = self.add_argument_group("recording (Rerun)")
        if rrd:
            group.add_argument(
                "--rrd",
                type=argtype(lambda text, flag: rrd_path(text), "--rrd"),
                metavar="FILE",
                default=None,
                help="save a Rerun recording to FILE (.rrd); view it: `tumble view FILE` "
                "(default: none)",
            )
        group.add_argument(
            "--spawn",
            action="store_true",
            help="open the Rerun viewer and stream to it (needs a display)",
        )

    def add_frequency(self) -> None:
        """``--frequency HZ``: the actuation frequency of the gaits."""
        self.add_argument(
            "--frequency",
            type=argtype(parse_positive, "--frequency"),
            default=None,
            metavar="HZ",
            help="actuation frequency in Hz (default: each gait's frequency_hz in the robot file)",
        )

    def add_json(self) -> None:
        """``--json``: machine-readable output with named fields."""
        self.add_argument(
            "--json",
            action="store_true",
            help="print JSON (one document a line, named fields) instead of text",
        )


def _merge_map(args: argparse.Namespace) -> None:
    """``MAP`` as a positional and ``--map MAP``: one map, whichever spelling."""
    given = getattr(args, "map_positional", None)
    if given is None:
        return
    if args.map not in ("default", given):
        raise BadInput(f"two maps given: {given} and --map {args.map}; give one")
    args.map = given
    del args.map_positional
