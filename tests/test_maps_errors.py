"""Bad map files: one case per error kind, each a MapFileError with a message naming the problem."""

from __future__ import annotations

import io
import os
import struct
import zlib

import numpy as np
import pytest
from PIL import Image

from lattice_planner.errors import BadInput, MapFileError
from lattice_planner.maps.loader import load_map

ROS_KEYS = "resolution: 0.05\norigin: [0, 0, 0]\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
GOOD_PGM = b"P5\n3 2\n255\n" + bytes([0, 254, 205, 254, 0, 254])
NOISE = np.random.default_rng(0).integers(0, 256, size=(40, 40), dtype=np.uint8)


def png_bytes(array: np.ndarray, mode: str | None = None) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(array, mode).save(buf, "PNG") if mode else Image.fromarray(array).save(
        buf, "PNG"
    )
    return buf.getvalue()


def png_with_size(width: int, height: int) -> bytes:
    """A small PNG whose IHDR (with a valid CRC) declares another size."""
    data = bytearray(png_bytes(np.zeros((2, 2), dtype=np.uint8)))
    ihdr = data[12:29]  # b"IHDR" + 13 bytes
    ihdr[4:12] = struct.pack(">II", width, height)
    data[12:29] = ihdr
    data[29:33] = struct.pack(">I", zlib.crc32(bytes(ihdr)))
    return bytes(data)


def ros(image: str = "img.pgm", extra: str = "", keys: str = ROS_KEYS) -> str:
    return f"image: {image}\n{keys}{extra}"


def world(body: str = "", head: str = "bounds: [0, 0, 2, 1]\nresolution: 0.1\n") -> str:
    return head + body


def corrupt_png() -> bytes:
    data = bytearray(
        png_bytes(np.arange(64 * 64, dtype=np.uint32).reshape(64, 64).astype(np.uint8))
    )
    idat = data.index(b"IDAT")
    data[idat + 10 : idat + 30] = b"\x00" * 20
    return bytes(data)


def float_tiff() -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.zeros((2, 2), dtype=np.float32)).save(buf, "TIFF")
    return buf.getvalue()


# (case id, files {name: content}, file to load, message fragment)
CASES = [
    # files that are not there or not files
    ("missing-file", {}, "none.yaml", "no such file"),
    ("empty-file", {"m.yaml": ""}, "m.yaml", "empty"),
    ("blank-file", {"m.map": "  \n\n"}, "m.map", "empty"),
    ("binary-garbage", {"m.yaml": bytes(range(256)) * 4}, "m.yaml", "NUL"),
    ("non-utf8", {"m.yaml": "name: caf\u00e9\n".encode("latin-1")}, "m.yaml", "not UTF-8"),
    ("bad-yaml", {"m.yaml": "bounds: [0, 0, 2\nresolution: 0.1\n"}, "m.yaml", "bad YAML"),
    ("yaml-too-deep", {"m.yaml": "[" * 3000 + "]" * 3000}, "m.yaml", "nested too deeply"),
    ("yaml-undefined-alias", {"m.yaml": "bounds: *b\n"}, "m.yaml", "bad YAML"),
    ("yaml-not-mapping", {"m.yaml": "- 1\n- 2\n"}, "m.yaml", "mapping"),
    (
        "yaml-python-tag",
        {"m.yaml": "bounds: !!python/object/apply:os.system ['true']\n"},
        "m.yaml",
        "bad YAML",
    ),
    ("neither-format", {"m.yaml": "size: 3\n"}, "m.yaml", "neither"),
    ("both-formats", {"m.yaml": ros() + "bounds: [0, 0, 1, 1]\n"}, "m.yaml", "both"),
    ("unknown-format", {"m.dat": "hello: [\n"}, "m.dat", "bad YAML"),
    # ROS YAML keys
    (
        "ros-missing-resolution",
        {
            "m.yaml": "image: img.pgm\norigin: [0, 0, 0]\noccupied_thresh: 0.65\n"
            "free_thresh: 0.2\n",
            "img.pgm": GOOD_PGM,
        },
        "m.yaml",
        "`resolution`",
    ),
    (
        "ros-missing-thresh",
        {
            "m.yaml": "image: img.pgm\nresolution: 0.1\norigin: [0, 0, 0]\noccupied_thresh: 0.65\n",
            "img.pgm": GOOD_PGM,
        },
        "m.yaml",
        "`free_thresh`",
    ),
    (
        "ros-image-not-string",
        {"m.yaml": ros(image="[1, 2]"), "img.pgm": GOOD_PGM},
        "m.yaml",
        "`image`",
    ),
    (
        "ros-resolution-string",
        {"m.yaml": ros(keys=ROS_KEYS.replace("0.05", "fast")), "img.pgm": GOOD_PGM},
        "m.yaml",
        "must be a number",
    ),
    (
        "ros-resolution-zero",
        {"m.yaml": ros(keys=ROS_KEYS.replace("0.05", "0")), "img.pgm": GOOD_PGM},
        "m.yaml",
        "> 0",
    ),
    (
        "ros-resolution-negative",
        {"m.yaml": ros(keys=ROS_KEYS.replace("0.05", "-0.05")), "img.pgm": GOOD_PGM},
        "m.yaml",
        "> 0",
    ),
    (
        "ros-resolution-absurd",
        {"m.yaml": ros(keys=ROS_KEYS.replace("0.05", "1.0e+9")), "img.pgm": GOOD_PGM},
        "m.yaml",
        "<= 1000",
    ),
    (
        "ros-resolution-nan",
        {"m.yaml": ros(keys=ROS_KEYS.replace("0.05", ".nan")), "img.pgm": GOOD_PGM},
        "m.yaml",
        "finite",
    ),
    (
        "ros-resolution-bool",
        {"m.yaml": ros(keys=ROS_KEYS.replace("0.05", "true")), "img.pgm": GOOD_PGM},
        "m.yaml",
        "must be a number",
    ),
    (
        "ros-origin-two-numbers",
        {"m.yaml": ros(keys=ROS_KEYS.replace("[0, 0, 0]", "[0, 0]")), "img.pgm": GOOD_PGM},
        "m.yaml",
        "exactly 3",
    ),
    (
        "ros-origin-string",
        {"m.yaml": ros(keys=ROS_KEYS.replace("[0, 0, 0]", "'0 0 0'")), "img.pgm": GOOD_PGM},
        "m.yaml",
        "`origin`",
    ),
    (
        "ros-origin-inf",
        {"m.yaml": ros(keys=ROS_KEYS.replace("[0, 0, 0]", "[.inf, 0, 0]")), "img.pgm": GOOD_PGM},
        "m.yaml",
        "origin[0]",
    ),
    (
        "ros-thresholds-swapped",
        {"m.yaml": ros(keys=ROS_KEYS.replace("0.196", "0.7")), "img.pgm": GOOD_PGM},
        "m.yaml",
        "below occupied_thresh",
    ),
    (
        "ros-threshold-over-one",
        {"m.yaml": ros(keys=ROS_KEYS.replace("0.65", "1.5")), "img.pgm": GOOD_PGM},
        "m.yaml",
        "<= 1.0",
    ),
    (
        "ros-negate-two",
        {"m.yaml": ros(extra="negate: 2\n"), "img.pgm": GOOD_PGM},
        "m.yaml",
        "`negate`",
    ),
    (
        "ros-mode-unknown",
        {"m.yaml": ros(extra="mode: fancy\n"), "img.pgm": GOOD_PGM},
        "m.yaml",
        "`mode`",
    ),
    # ROS images
    ("image-missing", {"m.yaml": ros()}, "m.yaml", "not found"),
    ("image-name-with-nul", {"m.yaml": ros(image='"a\\0b.pgm"')}, "m.yaml", "not found"),
    ("image-is-directory", {"m.yaml": ros(image="sub"), "sub/x": ""}, "m.yaml", "is a directory"),
    ("image-empty", {"m.yaml": ros(), "img.pgm": b""}, "m.yaml", "empty"),
    (
        "image-not-an-image",
        {"m.yaml": ros(image="img.png"), "img.png": "hello"},
        "m.yaml",
        "not a PGM",
    ),
    ("pgm-truncated-data", {"m.yaml": ros(), "img.pgm": GOOD_PGM[:-2]}, "m.yaml", "truncated"),
    ("pgm-truncated-header", {"m.yaml": ros(), "img.pgm": b"P5\n3 2"}, "m.yaml", "truncated"),
    ("pgm-no-data", {"m.yaml": ros(), "img.pgm": b"P5\n3 2\n255"}, "m.yaml", "truncated"),
    (
        "pgm-wrong-magic",
        {"m.yaml": ros(), "img.pgm": b"P7\n3 2\n255\n" + bytes(6)},
        "m.yaml",
        "unsupported PNM",
    ),
    (
        "pgm-bitmap-type",
        {"m.yaml": ros(), "img.pgm": b"P4\n8 1\n\x00"},
        "m.yaml",
        "unsupported PNM",
    ),
    (
        "pgm-header-letters",
        {"m.yaml": ros(), "img.pgm": b"P5\nthree 2\n255\n" + bytes(6)},
        "m.yaml",
        "bad PNM header",
    ),
    (
        "pgm-magic-glued",
        {"m.yaml": ros(), "img.pgm": b"P53 2\n255\n" + bytes(6)},
        "m.yaml",
        "bad PNM header",
    ),
    (
        "pgm-maxval-zero",
        {"m.yaml": ros(), "img.pgm": b"P5\n3 2\n0\n" + bytes(6)},
        "m.yaml",
        "maxval",
    ),
    (
        "pgm-maxval-huge",
        {"m.yaml": ros(), "img.pgm": b"P5\n3 2\n70000\n" + bytes(12)},
        "m.yaml",
        "maxval",
    ),
    ("pgm-zero-width", {"m.yaml": ros(), "img.pgm": b"P5\n0 2\n255\n"}, "m.yaml", "empty"),
    (
        "pgm-absurd-size",
        {"m.yaml": ros(), "img.pgm": b"P5\n100000 100000\n255\n" + bytes(10)},
        "m.yaml",
        "over the limit",
    ),
    (
        "pgm-absurd-number",
        {"m.yaml": ros(), "img.pgm": b"P5\n99999999999999999999 2\n255\n"},
        "m.yaml",
        "absurdly large",
    ),
    (
        "pgm-sample-over-maxval",
        {"m.yaml": ros(), "img.pgm": b"P5\n3 2\n100\n" + bytes([0, 1, 2, 3, 4, 200])},
        "m.yaml",
        "exceeds",
    ),
    (
        "p2-non-numeric",
        {"m.yaml": ros(), "img.pgm": b"P2\n3 2\n255\n0 1 2 x 4 5\n"},
        "m.yaml",
        "non-numeric",
    ),
    ("p2-truncated", {"m.yaml": ros(), "img.pgm": b"P2\n3 2\n255\n0 1 2\n"}, "m.yaml", "truncated"),
    (
        "p2-negative",
        {"m.yaml": ros(), "img.pgm": b"P2\n3 2\n255\n0 1 2 -3 4 5\n"},
        "m.yaml",
        "non-numeric",
    ),
    (
        "p2-long-sample",
        {"m.yaml": ros(), "img.pgm": b"P2\n3 2\n255\n0 1 2 3 4 5000000000\n"},
        "m.yaml",
        "6 or more digits",
    ),
    (
        "png-truncated",
        {"m.yaml": ros(image="img.png"), "img.png": png_bytes(NOISE)[:300]},
        "m.yaml",
        "cannot decode",
    ),
    (
        "png-corrupt",
        {"m.yaml": ros(image="img.png"), "img.png": corrupt_png()},
        "m.yaml",
        "cannot decode",
    ),
    (
        "png-absurd-size",
        {"m.yaml": ros(image="img.png"), "img.png": png_with_size(9000, 9000)},
        "m.yaml",
        "over the limit",
    ),
    (
        "png-decompression-bomb",
        {"m.yaml": ros(image="img.png"), "img.png": png_with_size(30000, 30000)},
        "m.yaml",
        "decompression bomb",
    ),
    (
        "tiff-float-pixels",
        {"m.yaml": ros(image="img.tif"), "img.tif": float_tiff()},
        "m.yaml",
        "unsupported image pixel mode",
    ),
    # MovingAI
    ("movingai-no-header", {"m.map": "@@@\n...\n"}, "m.map", "header line 1"),
    ("movingai-no-width", {"m.map": "type octile\nheight 2\nmap\n@@\n..\n"}, "m.map", "no `width`"),
    (
        "movingai-no-map-line",
        {"m.map": "type octile\nheight 2\nwidth 2\n"},
        "m.map",
        "no `map` line",
    ),
    (
        "movingai-bad-height",
        {"m.map": "type octile\nheight two\nwidth 2\nmap\n@@\n..\n"},
        "m.map",
        "positive integer",
    ),
    (
        "movingai-negative-height",
        {"m.map": "height -2\nwidth 2\nmap\n@@\n..\n"},
        "m.map",
        "positive integer",
    ),
    ("movingai-zero-height", {"m.map": "height 0\nwidth 2\nmap\n"}, "m.map", "empty"),
    (
        "movingai-height-twice",
        {"m.map": "height 2\nheight 2\nwidth 2\nmap\n@@\n..\n"},
        "m.map",
        "twice",
    ),
    (
        "movingai-absurd-size",
        {"m.map": "height 100000\nwidth 100000\nmap\n..\n"},
        "m.map",
        "over the limit",
    ),
    ("movingai-truncated", {"m.map": "height 3\nwidth 2\nmap\n@@\n.."}, "m.map", "truncated"),
    ("movingai-short-row", {"m.map": "height 2\nwidth 3\nmap\n@@@\n..\n"}, "m.map", "row 1"),
    (
        "movingai-bad-char",
        {"m.map": "height 2\nwidth 3\nmap\n@@@\n.x.\n"},
        "m.map",
        "row 1, column 1",
    ),
    ("movingai-non-ascii", {"m.map": b"height 1\nwidth 3\nmap\n.\xc3\xa9\n"}, "m.map", "byte 0xc3"),
    ("movingai-binary", {"m.map": bytes(range(256))}, "m.map", "header line 1"),
    # world YAML
    ("world-missing-resolution", {"m.yaml": "bounds: [0, 0, 1, 1]\n"}, "m.yaml", "`resolution`"),
    (
        "world-bounds-three",
        {"m.yaml": world(head="bounds: [0, 0, 1]\nresolution: 0.1\n")},
        "m.yaml",
        "exactly 4",
    ),
    (
        "world-bounds-inverted",
        {"m.yaml": world(head="bounds: [0, 1, 1, 0]\nresolution: 0.1\n")},
        "m.yaml",
        "min < max",
    ),
    (
        "world-bounds-string",
        {"m.yaml": world(head="bounds: [0, 0, one, 1]\nresolution: 0.1\n")},
        "m.yaml",
        "bounds[2]",
    ),
    (
        "world-resolution-zero",
        {"m.yaml": world(head="bounds: [0, 0, 1, 1]\nresolution: 0\n")},
        "m.yaml",
        "> 0",
    ),
    (
        "world-resolution-nan",
        {"m.yaml": world(head="bounds: [0, 0, 1, 1]\nresolution: .nan\n")},
        "m.yaml",
        "finite",
    ),
    (
        "world-absurd-size",
        {"m.yaml": world(head="bounds: [0, 0, 100, 100]\nresolution: 0.001\n")},
        "m.yaml",
        "over the limit",
    ),
    (
        "world-huge-bounds",
        {"m.yaml": world(head="bounds: [-1.0e+308, 0, 1.0e+308, 1]\nresolution: 1\n")},
        "m.yaml",
        "over the limit",
    ),
    (
        "world-yaml11-exponent",
        {"m.yaml": world(head="bounds: [0, 0, 1e1, 1]\nresolution: 0.1\n")},
        "m.yaml",
        "write exponents",
    ),
    ("world-unknown-key", {"m.yaml": world("obstacle: []\n")}, "m.yaml", "unknown key"),
    (
        "world-obstacles-not-list",
        {"m.yaml": world("obstacles: {box: [0, 0, 1, 1]}\n")},
        "m.yaml",
        "must be a list",
    ),
    (
        "world-obstacle-not-mapping",
        {"m.yaml": world("obstacles: [[0, 0, 1, 1]]\n")},
        "m.yaml",
        "mapping",
    ),
    (
        "world-obstacle-two-shapes",
        {
            "m.yaml": world(
                "obstacles:\n  - {box: [0, 0, 1, 1], polygon: [[0, 0], [1, 0], [0, 1]]}\n"
            )
        },
        "m.yaml",
        "exactly one",
    ),
    (
        "world-obstacle-no-shape",
        {"m.yaml": world("obstacles:\n  - {name: x}\n")},
        "m.yaml",
        "exactly one",
    ),
    (
        "world-obstacle-extra-key",
        {"m.yaml": world("obstacles:\n  - {box: [0, 0, 1, 1], colour: red}\n")},
        "m.yaml",
        "unknown key",
    ),
    (
        "world-box-short",
        {"m.yaml": world("obstacles:\n  - {box: [0, 0, 1]}\n")},
        "m.yaml",
        "obstacles[0].box",
    ),
    (
        "world-box-inverted",
        {"m.yaml": world("obstacles:\n  - {box: [1, 0, 0, 1]}\n")},
        "m.yaml",
        "min <= max",
    ),
    (
        "world-polygon-two-points",
        {"m.yaml": world("obstacles:\n  - {polygon: [[0, 0], [1, 1]]}\n")},
        "m.yaml",
        "at least 3",
    ),
    (
        "world-polygon-bad-point",
        {"m.yaml": world("obstacles:\n  - {polygon: [[0, 0], [1, 1], [1]]}\n")},
        "m.yaml",
        "polygon[2]",
    ),
    (
        "world-terrain-class",
        {"m.yaml": world("terrain:\n  - {class: sand, box: [0, 0, 1, 1]}\n")},
        "m.yaml",
        "class",
    ),
    (
        "world-relief-polygon",
        {"m.yaml": world("terrain:\n  - {class: irregular, polygon: [[0, 0], [1, 0], [0, 1]]}\n")},
        "m.yaml",
        "terrain[0]` (irregular) needs a `box`",
    ),
    (
        "world-relief-preset",
        {"m.yaml": world("terrain:\n  - {class: irregular, preset: mud, box: [0, 0, 1, 1]}\n")},
        "m.yaml",
        "terrain[0].preset",
    ),
    (
        "world-relief-amplitude",
        {
            "m.yaml": world(
                "terrain:\n  - {class: irregular, amplitude_m: 0.5, box: [0, 0, 1, 1]}\n"
            )
        },
        "m.yaml",
        "terrain[0].amplitude_m` must be <= 0.1",
    ),
    (
        "world-relief-grain",
        {"m.yaml": world("terrain:\n  - {class: irregular, grain_m: 0, box: [0, 0, 1, 1]}\n")},
        "m.yaml",
        "terrain[0].grain_m",
    ),
    (
        "world-relief-seed",
        {"m.yaml": world("terrain:\n  - {class: cluttered, seed: -1, box: [0, 0, 1, 1]}\n")},
        "m.yaml",
        "terrain[0].seed",
    ),
    (
        "world-relief-key-of-other-kind",
        {"m.yaml": world("terrain:\n  - {class: cluttered, preset: sand, box: [0, 0, 1, 1]}\n")},
        "m.yaml",
        "terrain[0]` (cluttered) has unknown key(s) ['preset']",
    ),
    (
        "world-relief-key-on-flat",
        {"m.yaml": world("terrain:\n  - {class: natural, grain_m: 0.1, box: [0, 0, 1, 1]}\n")},
        "m.yaml",
        "terrain[0]` (natural) has unknown key(s) ['grain_m']",
    ),
    (
        "world-relief-bump-text",
        {
            "m.yaml": world(
                "terrain:\n  - {class: cluttered, bump_height_m: high, box: [0, 0, 1, 1]}\n"
            )
        },
        "m.yaml",
        "terrain[0].bump_height_m` must be a number",
    ),
    (
        "world-slope-steep",
        {"m.yaml": world("slopes:\n  - {box: [0, 0, 1, 1], angle_deg: 45}\n")},
        "m.yaml",
        "<= 30",
    ),
    (
        "world-slope-no-angle",
        {"m.yaml": world("slopes:\n  - {box: [0, 0, 1, 1]}\n")},
        "m.yaml",
        "angle_deg",
    ),
    (
        "world-slope-polygon",
        {"m.yaml": world("slopes:\n  - {polygon: [[0, 0], [1, 0], [0, 1]], angle_deg: 5}\n")},
        "m.yaml",
        "needs a `box`",
    ),
    (
        "world-start-outside",
        {"m.yaml": world("start: {xy: [5, 5]}\n")},
        "m.yaml",
        "outside the bounds",
    ),
    ("world-start-not-mapping", {"m.yaml": world("start: [0.5, 0.5]\n")}, "m.yaml", "`start`"),
    (
        "world-start-mirrored",
        {"m.yaml": world("start: {xy: [0.5, 0.5], limbs: [2, 1, 3, 0]}\n")},
        "m.yaml",
        "chirality",
    ),
    (
        "world-start-limbs-floats",
        {"m.yaml": world("start: {xy: [0.5, 0.5], limbs: [1.0, 2, 3, 0]}\n")},
        "m.yaml",
        "4 integers",
    ),
    ("world-goal-not-pair", {"m.yaml": world("goal: 3\n")}, "m.yaml", "`goal`"),
]


@pytest.mark.parametrize("name, files, target, fragment", CASES, ids=[c[0] for c in CASES])
def test_bad_file_raises_map_file_error(tmp_path, name, files, target, fragment):
    for rel, content in files.items():
        path = tmp_path / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
    with pytest.raises(MapFileError) as info:
        load_map(tmp_path / target)
    message = str(info.value)
    assert fragment in message, message
    assert message.startswith(str(tmp_path)), message
    assert (
        "\n" not in message
        and isinstance(info.value, BadInput)
        and info.value.code == "bad_request"
    )


def test_directory_instead_of_a_file(tmp_path):
    with pytest.raises(MapFileError, match="is a directory"):
        load_map(tmp_path)
    (tmp_path / "dir.yaml").mkdir()
    with pytest.raises(MapFileError, match="is a directory"):
        load_map(tmp_path / "dir.yaml")


def test_fifo_is_refused_without_blocking(tmp_path):
    os.mkfifo(tmp_path / "pipe.yaml")
    with pytest.raises(MapFileError, match="not a regular file"):
        load_map(tmp_path / "pipe.yaml")


def test_unreadable_file(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text("bounds: [0, 0, 1, 1]\nresolution: 0.1\n")
    path.chmod(0)
    if os.access(path, os.R_OK):  # root reads anything: use a file whose read fails instead
        if not os.path.exists("/proc/self/mem"):
            pytest.skip("running with privileges that read any file")
        path = tmp_path / "mem.yaml"
        path.symlink_to("/proc/self/mem")  # reading at offset 0 fails with EIO
    with pytest.raises(MapFileError, match="cannot read"):
        load_map(path)


@pytest.mark.parametrize("value", [0, -0.5, float("nan"), float("inf"), "0.25", True])
def test_bad_resolution_argument(value):
    with pytest.raises(MapFileError, match="resolution_m"):
        load_map("tests/data/maps/tiny.map", resolution_m=value)


def test_bad_path_argument():
    with pytest.raises(MapFileError):
        load_map(42)  # type: ignore[arg-type]
    with pytest.raises(MapFileError):
        load_map("bad\x00name.yaml")
