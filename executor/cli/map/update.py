"""``tumble map update``: edit the map of every serve and sim on the bus (or of one robot's),
signed with the bus key, and print every receiver's reply (docs/protocol.md, "map/update and
map"; docs/security.md for who may)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from executor.cli.map._client import add_client_flags, client_options, fail
from lattice_planner.cli.args import parse_numbers
from lattice_planner.errors import BadInput
from lattice_planner.maps.io import MAX_YAML_BYTES, load_yaml, read_bytes

PATCH_FILE_KEYS = ("revision", "patches")
OCCUPANCIES = ("occupied", "free", "unknown")
TERRAINS = ("flat", "natural")


def register(actions: argparse._SubParsersAction) -> None:
    p = actions.add_parser(
        "update",
        help="edit the map of every serve and sim on the bus (boxes, polygons, a patch file)",
        description="Set boxes and polygons (world metres) to occupied, free or unknown, and/or "
        "give them a terrain class, on every robot's serve and sim (--robot: one robot's). "
        "The update is signed with the bus key: a serve or sim takes only a signed one. A run "
        "under way replans at its next step. Prints every receiver's reply: the new revision, "
        "the lattice cells blocked and freed, the time it took (a sim: the bodies it added and "
        "removed).",
        exit_codes={
            0: "every receiver took the update (or had it already)",
            2: "bad input (flags, a patch file), refused by a receiver (the code says why), "
            "or nobody on the bus takes map updates",
        },
    )
    p.add_argument(
        "--box",
        action="append",
        default=[],
        metavar="X0,Y0,X1,Y1",
        help="a box from (X0, Y0) to (X1, Y1) in metres; repeatable (default: none)",
    )
    p.add_argument(
        "--polygon",
        action="append",
        default=[],
        metavar="X,Y;X,Y;X,Y",
        help="a polygon of 3 or more vertices in metres; repeatable (default: none)",
    )
    p.add_argument(
        "--set",
        choices=OCCUPANCIES,
        default=None,
        help="what the shapes become: occupied, free or unknown (default: unchanged; "
        "then --terrain is needed)",
    )
    p.add_argument(
        "--terrain",
        choices=TERRAINS,
        default=None,
        help="the terrain class of the shapes: flat or natural (default: unchanged)",
    )
    _add_source_flags(p)
    add_client_flags(p, every_robot=True)
    p.set_defaults(func=run, command_path="map update")


def _add_source_flags(p: argparse.ArgumentParser) -> None:
    """Where else the patches and the revision may come from: a patch file, an explicit number."""
    p.add_argument(
        "--from-file",
        default=None,
        metavar="FILE",
        help="patches from a YAML file: {revision: N (optional), patches: [{box: [x0, y0, x1, "
        "y1] | polygon: [[x, y], ...], set: ..., terrain: ...}]}, before the flags' shapes "
        "(default: none)",
    )
    p.add_argument(
        "--revision",
        type=int,
        default=None,
        metavar="N",
        help="the revision this update makes (default: the file's, else one past the highest "
        "revision the serves hold)",
    )


def parse_polygon(text: str, *, flag: str = "--polygon") -> list[list[float]]:
    """``X,Y;X,Y;X,Y``: three or more vertices in metres."""
    points = [p for p in str(text).split(";") if p.strip()]
    if len(points) < 3:
        raise BadInput(f"{flag} needs 3 or more vertices X,Y;X,Y;X,Y, got {text!r}")
    return [list(parse_numbers(p, flag=flag, count=2, what="X,Y;X,Y;... (metres)")) for p in points]


def patch_file(path: str) -> tuple[int | None, list[Any]]:
    """(revision or None, patches) of a patch file."""
    p = Path(path)
    doc = load_yaml(p, read_bytes(p, max_bytes=MAX_YAML_BYTES))
    unknown = sorted(k for k in doc if k not in PATCH_FILE_KEYS)
    if unknown:
        raise BadInput(f"{p}: unknown key(s) {unknown} (allowed: {', '.join(PATCH_FILE_KEYS)})")
    patches = doc.get("patches")
    if not isinstance(patches, list) or not patches:
        raise BadInput(f"{p}: `patches` must be a non-empty list of {{box: [...], set: ...}}")
    revision = doc.get("revision")
    if revision is not None and (isinstance(revision, bool) or not isinstance(revision, int)):
        raise BadInput(f"{p}: `revision` must be an integer, got {revision!r}")
    return revision, patches


def _shapes(args: argparse.Namespace) -> list[dict[str, Any]]:
    """The shapes of --box / --polygon with --set / --terrain applied."""
    shapes: list[dict[str, Any]] = [
        {"box": list(parse_numbers(b, flag="--box", count=4, what="X0,Y0,X1,Y1 (metres)"))}
        for b in args.box
    ]
    shapes += [{"polygon": parse_polygon(p)} for p in args.polygon]
    if shapes and args.set is None and args.terrain is None:
        raise BadInput("--box / --polygon need --set occupied|free|unknown and/or --terrain")
    if not shapes and (args.set or args.terrain):
        raise BadInput("--set / --terrain apply to --box / --polygon shapes; give one")
    for shape in shapes:
        if args.set is not None:
            shape["set"] = args.set
        if args.terrain is not None:
            shape["terrain"] = args.terrain
    return shapes


def patches_of(args: argparse.Namespace) -> tuple[int | None, list[Any]]:
    """The update the flags describe: (revision or None, patches)."""
    revision = args.revision
    patches: list[Any] = []
    if args.from_file:
        file_revision, patches = patch_file(args.from_file)
        revision = revision if revision is not None else file_revision
    patches = list(patches) + _shapes(args)
    if not patches:
        raise BadInput("nothing to update: give --box, --polygon or --from-file")
    return revision, patches


def run(args: argparse.Namespace) -> int:
    from executor.service.map_client import send_update
    from executor.wire import protocol as P

    try:
        opts = client_options(args)
        revision, patches = patches_of(args)
    except (BadInput, P.ProtocolError) as exc:
        return fail("update", str(exc))
    return send_update(opts, patches, robot=args.robot, revision=revision)
