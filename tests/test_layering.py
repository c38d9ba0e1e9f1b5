"""The dependency rules of ARCHITECTURE.md, checked on the source itself.

Every module of the four packages is read (recursively, sub-packages included),
and every import in it counts, the ones inside functions too. Each part may
import only the parts listed for it in ``ALLOWED``; I/O libraries only in their
adapter modules (``ADAPTERS``). The checker is tested on planted imports, so a
rule that stopped checking anything would fail here.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("lattice_planner", "executor", "sim_backend", "hw_backend")
FIRST_PARTY = set(PACKAGES)

#: what each part may import of the project (a part is a module path prefix; the longest wins)
CORE = ("lattice_planner",)
CONTRACT = ("executor.wire", "executor.robot")
ALLOWED: dict[str, tuple[str, ...]] = {
    "lattice_planner": CORE,
    "executor.wire": ("executor.wire", "lattice_planner.errors"),
    "executor.robot": ("executor.robot", "lattice_planner.errors", "lattice_planner.config"),
    "executor.robot.pneumatic": (
        "executor.robot",
        "lattice_planner.errors",
        "lattice_planner.config",
    ),
    "executor.motion": ("executor.motion", *CONTRACT, *CORE),
    "executor.run": ("executor.run", "executor.motion", *CONTRACT, *CORE),
    "executor.world": ("executor.world", *CONTRACT, *CORE),
    "executor.viz": ("executor.viz", *CONTRACT, *CORE),
    "executor.service": (
        "executor.service",
        "executor.run",
        "executor.motion",
        "executor.world",
        "executor.viz",
        *CONTRACT,
        *CORE,
    ),
    "executor.experiments": (
        "executor.experiments",
        "executor.run",
        "executor.motion",
        "executor.world",
        *CONTRACT,
        *CORE,
    ),
    "executor.cli": ("executor",) + CORE,
    "executor.testing": ("executor.testing", *CONTRACT, *CORE),
    "executor": ("executor",),  # executor/__init__.py
    "sim_backend": ("sim_backend", *CONTRACT),
    "sim_backend.cli": ("sim_backend", "executor.world", *CONTRACT),
    "hw_backend": ("hw_backend", *CONTRACT),
}
#: parts that no backend reaches, not even through the contract
NEVER_FOR_BACKENDS = (
    "lattice_planner.search",
    "executor.run",
    "executor.service",
    "executor.viz",
    "executor.cli",
    "executor.motion",
)

IO_LIBS = ("zenoh", "pybullet", "pybullet_data", "rerun", "nidaqmx")
#: the only modules (or packages) that may import each I/O library
ADAPTERS: dict[str, tuple[str, ...]] = {
    "zenoh": ("executor.wire.link",),
    "rerun": ("executor.viz",),
    "pybullet": ("sim_backend.pybullet_world",),
    "pybullet_data": ("sim_backend.pybullet_world",),
    "nidaqmx": ("hw_backend.daq_io",),
}


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def _part_of(module: str) -> str:
    parts = [p for p in ALLOWED if _under(module, p)]
    if not parts:
        raise AssertionError(f"{module} belongs to no part of ALLOWED")
    return max(parts, key=len)


def _absolute(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imported_names(source: str, module: str, *, is_package: bool = False) -> set[str]:
    """Every module ``source`` imports, lazy ones too (``from a import b`` counts ``a.b`` too)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(node, module, is_package)
            names.add(base)
            names.update(f"{base}.{a.name}" for a in node.names)
    return names


def violations(source: str, module: str, *, is_package: bool = False) -> list[str]:
    """The rules ``source`` (the text of ``module``) breaks, one line each."""
    out: list[str] = []
    part = _part_of(module)
    allowed = ALLOWED[part]
    backend = _under(module, "sim_backend") or _under(module, "hw_backend")
    reported: list[str] = []
    for name in sorted(imported_names(source, module, is_package=is_package)):
        if any(_under(name, r) for r in reported):  # ``from a import b``: a was said already
            continue
        top = name.split(".")[0]
        before = len(out)
        if top in FIRST_PARTY:
            # ``from executor.wire import protocol`` names executor.wire: a parent of an allowed
            # part is fine when the full name lands in one
            if not any(_under(name, a) or _under(a, name) for a in allowed):
                out.append(f"{module} ({part}) imports {name}")
            if backend and any(_under(name, n) for n in NEVER_FOR_BACKENDS):
                out.append(f"{module} is a backend and imports {name}")
        if top in IO_LIBS and not any(_under(module, a) for a in ADAPTERS[top]):
            out.append(
                f"{module} imports the I/O library {top} (only {', '.join(ADAPTERS[top])} may)"
            )
        if len(out) > before:
            reported.append(name)
    return out


def project_modules() -> list[tuple[Path, str]]:
    out = []
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            out.append((path, ".".join(parts)))
    return out


def test_every_module_of_every_sub_package_is_checked():
    modules = dict((name, path) for path, name in project_modules())
    for name in (
        "executor.wire.protocol",
        "executor.viz.recorder",
        "lattice_planner.search.astar",
        "lattice_planner.maps.ros",
        "sim_backend.cli",
        "hw_backend.daq_io",
    ):
        assert name in modules, name
    on_disk = sum(1 for pkg in PACKAGES for _ in (ROOT / pkg).rglob("*.py"))
    assert len(modules) == on_disk


def test_the_source_keeps_every_rule():
    found = []
    for path, module in project_modules():
        found += violations(
            path.read_text(encoding="utf-8"), module, is_package=path.name == "__init__.py"
        )
    assert not found, "\n".join(found)


@pytest.mark.parametrize(
    "module,source",
    [
        ("sim_backend.service", "from lattice_planner.search import Planner"),
        ("sim_backend.player", "def f():\n    from executor.run.runner import Runner\n"),
        ("hw_backend.cli", "from executor.viz.recorder import RunRecorder"),
        ("hw_backend.rig", "import sim_backend.model"),
        ("sim_backend.cli", "from executor.service import app"),
        ("lattice_planner.freespace", "import executor.wire.protocol"),
        ("lattice_planner.maps.world", "from executor import robot"),
        ("lattice_planner.search.astar", "import zenoh"),
        ("executor.wire.protocol", "from lattice_planner.lattice import Lattice"),
        ("executor.robot.model", "from executor.run.config import ExecutorConfig"),
        ("executor.run.runner", "from executor.service.serve import Service"),
        ("executor.run.runner", "import rerun as rr"),
        ("executor.motion.segments", "from executor.viz import recorder"),
        ("executor.service.serve", "import zenoh"),
        ("executor.viz.recorder", "import pybullet"),
        ("sim_backend.model", "import pybullet"),
        ("hw_backend.player", "import nidaqmx"),
        ("executor.world.bridge", "from executor.service.app import serve"),
        ("executor.world.bridge", "from .. import run"),
        ("executor.experiments.trial", "from sim_backend.local import LocalSim"),
        ("executor.experiments.runner", "from executor.service.backend import ZenohBackend"),
        ("executor.experiments.energy", "import pybullet"),
        ("sim_backend.local", "from executor.run.ports import SegmentOutcome"),
    ],
)
def test_a_planted_forbidden_import_is_caught(module, source):
    assert violations(source, module), f"{module}: {source!r} was not caught"


@pytest.mark.parametrize(
    "module,source",
    [
        ("sim_backend.service", "from executor.wire import protocol as P"),
        ("sim_backend.cli", "from executor.world.bridge import world_from_map"),
        ("hw_backend.conversions", "from executor.robot.kinematics import bend_from_pressures"),
        ("executor.viz.recorder", "import rerun as rr"),
        ("executor.wire.link", "import zenoh"),
        ("executor.run.runner", "from lattice_planner.lattice import Lattice"),
        ("lattice_planner.maps.loader", "from .io import read_bytes"),
        ("executor.experiments.trial", "from executor.run.runner import Runner"),
        ("executor.cli.experiment", "from executor.experiments import registry"),
    ],
)
def test_allowed_imports_pass(module, source):
    assert not violations(source, module)


def test_wire_protocol_depends_on_msgspec_and_the_error_hierarchy_only():
    path = ROOT / "executor" / "wire" / "protocol.py"
    names = {
        n
        for n in imported_names(path.read_text(encoding="utf-8"), "executor.wire.protocol")
        if not n.startswith("typing.")
        and not n.startswith("lattice_planner.errors.")
        and not n.startswith("__future__.")
    }
    allowed = {
        "__future__",
        "itertools",
        "math",
        "re",
        "typing",
        "zlib",  # MapDoc pixels are zlib-compressed (and checked) on the wire
        "msgspec",
        "lattice_planner.errors",
    }
    assert names <= allowed, names


#: the third-party libraries the pure core may import, and where (None: anywhere in it)
CORE_THIRD_PARTY: dict[str, tuple[str, ...] | None] = {
    "numpy": None,
    "scipy": None,
    "yaml": ("lattice_planner.maps",),
    "PIL": ("lattice_planner.render", "lattice_planner.maps.image"),
    "networkx": ("lattice_planner.search.nxgraph",),
}


def core_third_party(source: str, module: str, *, is_package: bool = False) -> list[str]:
    """The third-party imports of a core module that ARCHITECTURE.md rule 1 does not allow."""
    import sys

    bad = []
    for name in sorted(imported_names(source, module, is_package=is_package)):
        top = name.split(".")[0]
        if not top or top in FIRST_PARTY or top in sys.stdlib_module_names or top == "__future__":
            continue
        where = CORE_THIRD_PARTY.get(top, ())
        if where is not None and not any(_under(module, w) for w in where):
            bad.append(f"{module} imports {name}")
    return sorted(set(bad))


def test_the_core_imports_only_numpy_scipy_and_its_adapters_libraries():
    found = []
    for path, module in project_modules():
        if _under(module, "lattice_planner"):
            found += core_third_party(
                path.read_text(encoding="utf-8"), module, is_package=path.name == "__init__.py"
            )
    assert not found, "\n".join(found)
    assert core_third_party("import networkx as nx", "lattice_planner.search.astar")
    assert core_third_party("from PIL import Image", "lattice_planner.freespace")
    assert not core_third_party("import numpy as np", "lattice_planner.freespace")
