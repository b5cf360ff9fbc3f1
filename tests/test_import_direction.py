"""Imports go one way: the layers stated as data below, and every import checked against them.

Every module of ``guidance/``, ``bridge/`` and ``sim_vehicle/`` is parsed with ``ast``; every
import in it (at module level, inside a function, under ``if TYPE_CHECKING``) is resolved to
the project module it executes and the packages above that module. A module may import its own
layer and the layers its row names; any other import goes up (or sideways, as the tracker and
the planner, which know nothing of each other), and the test names the module, the line and
the import. Function-level imports are checked like the others, and the whole graph must have
no cycle: none of them can be there to dodge one. (Those that remain are there for start-up
time or for MAVLINK20's order, each with its reason beside it.)

The package roots (``guidance/__init__.py`` and the like) import nothing of the project, so
any module may import them.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("guidance", "bridge", "sim_vehicle")

# layer: (its modules, each name with its submodules; the layers it may import besides itself).
# A module belongs to the layer of the longest name here that is it or one of its packages.
LAYERS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    # the bottom, shared by all: the models (the physics and the camera Frame), the config (its
    # YAML reader, the power table it loads), the cue (the initial belief: the sim writes it,
    # the daemon reads it) and the command-line value types every entry point uses
    "shared": (("guidance.models", "guidance.config", "guidance.config_fields", "guidance.cue",
                "guidance.argtypes", "guidance.yaml_file", "guidance.power_table"), ()),
    # everything MAVLink
    "bridge": (("bridge",), ("shared",)),
    # the pure core: the tracker and the planner
    "tracker": (("guidance.tracker",), ("shared",)),
    "planner": (("guidance.planner",), ("shared",)),
    # the simulated vehicle, its MAVLink server and the camera node
    "sim": (("sim_vehicle",), ("shared", "bridge")),
    # the guidance daemon and its pieces: what flies on a real vehicle, without the simulator
    "flight": (("guidance.controller", "guidance.command_schedule", "guidance.speed_height",
                "guidance.handover", "guidance.vehicle_state", "guidance.freshness",
                "guidance.daemon", "guidance.daemon_cli", "guidance.daemon_settings",
                "guidance.plan_ledger", "guidance.daemon_record", "guidance.frame_intake",
                "guidance.vehicle_time", "guidance.mission_start", "guidance.calibrate",
                "guidance.turn_fit", "guidance.wind_estimate", "guidance.operator",
                "guidance.daemon_operator"),
               ("shared", "bridge", "tracker", "planner")),
    # what runs the others: the in-process mission, SITL runs, benchmarks, experiments, the CLI
    "harness": (("guidance.__main__", "guidance.cli", "guidance.mission",
                 "guidance.flight_metrics", "guidance.mapview", "guidance.bench",
                 "guidance.experiment", "guidance.sitl", "guidance.sitl_autopilot",
                 "guidance.sitl_bench", "guidance.sitl_vehicles", "guidance.autopilot_table",
                 "guidance.children", "guidance.power_log", "guidance.power_fit",
                 "guidance.power_cli", "guidance.sitl_calibrate"),
                ("shared", "bridge", "tracker", "planner", "sim", "flight")),
}


@dataclass(frozen=True)
class Import:
    line: int
    text: str               # the statement as written (``ast.unparse``)
    target: str             # the project module it executes (a package's __init__ for a name)
    in_function: bool


# ---- the pure pieces ------------------------------------------------------------------------
def module_name(path: Path, root: Path = ROOT) -> str:
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_in(source: str, module: str, is_package: bool, modules: set[str]) -> list[Import]:
    """The project imports of one module's source, wherever they stand.

    ``import a.b`` and ``from a import b`` (b a module) target ``a.b``; ``from a import name``
    targets ``a``. Imports of other distributions are left out.
    """
    tree = ast.parse(source)
    in_function: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            in_function.update(id(n) for n in ast.walk(node) if n is not node)
    package = module if is_package else module.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(up + ([base] if base else []))
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base
                     for a in node.names]
        else:
            continue
        for name in dict.fromkeys(names):
            if name.split(".")[0] in PACKAGES:
                out.append(Import(node.lineno, ast.unparse(node), name, id(node) in in_function))
    return sorted(out, key=lambda i: (i.line, i.target))


def layer_of(module: str, layers=LAYERS) -> str | None:
    """The layer of the longest listed name that is ``module`` or one of its packages."""
    best, best_len = None, -1
    for layer, (names, _) in layers.items():
        for name in names:
            if (module == name or module.startswith(name + ".")) and len(name) > best_len:
                best, best_len = layer, len(name)
    return best


def executed(target: str) -> list[str]:
    """The modules an import of ``target`` runs: its packages below the root, then itself."""
    parts = target.split(".")
    return [".".join(parts[:i]) for i in range(2, len(parts) + 1)]


def violations(module: str, imports: list[Import], layers=LAYERS) -> list[str]:
    """One line per import of ``module`` that its layer may not make."""
    if module in PACKAGES:
        return [f"{module} (a package root) imports {i.target} at line {i.line}: the roots "
                f"import nothing of the project" for i in imports]
    mine = layer_of(module, layers)
    if mine is None:
        return [f"{module} is in no layer: add it to LAYERS in tests/test_import_direction.py"]
    allowed = {mine, *layers[mine][1]}
    out = []
    for imp in imports:
        for target in executed(imp.target):
            theirs = layer_of(target, layers)
            if theirs not in allowed:
                where = "inside a function" if imp.in_function else "at module level"
                out.append(f"{module}:{imp.line} ({mine}, {where}): `{imp.text}` goes up to "
                           f"{target} ({theirs}); {mine} may import "
                           f"{', '.join(sorted(allowed))}")
                break
    return out


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle ``[a, b, ..., a]`` of the graph (module -> modules it imports), or None."""
    state: dict[str, int] = {}            # 1: on the path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


# ---- the project ----------------------------------------------------------------------------
@cache
def project() -> dict[str, list[Import]]:
    files = {module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}
    modules = set(files)
    return {m: imports_in(p.read_text(encoding="utf-8"), m, p.name == "__init__.py", modules)
            for m, p in files.items()}


def test_the_layers_are_an_order():
    """No two layers may import each other, even through a third: "up" is well defined."""
    graph = {layer: set(may) for layer, (_, may) in LAYERS.items()}
    assert all(m in LAYERS for may in graph.values() for m in may)
    assert find_cycle(graph) is None


def test_every_module_is_in_a_layer():
    lost = [m for m in project() if m not in PACKAGES and layer_of(m) is None]
    assert not lost, f"in no layer (add them to LAYERS): {lost}"


def test_no_import_goes_up():
    bad = [v for m, imps in project().items() for v in violations(m, imps)]
    assert not bad, "imports that go up:\n" + "\n".join(bad)


def test_no_import_cycle_even_inside_functions():
    graph = {m: {i.target for i in imps} for m, imps in project().items()}
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_frame_lives_at_the_bottom():
    """The tracker, the simulator and the bridge share one Frame, from the shared models."""
    from bridge import detections
    from guidance.models import Frame
    from guidance.tracker import Frame as TrackerFrame
    from sim_vehicle import world

    assert TrackerFrame is Frame and world.Frame is Frame and detections.Frame is Frame
    assert layer_of(Frame.__module__) == "shared"


# ---- the check can fail ---------------------------------------------------------------------
MODULES = {"guidance.tracker", "guidance.tracker.tracker", "guidance.models",
           "guidance.models.frame", "guidance.planner", "bridge.codec", "bridge.detections",
           "sim_vehicle.world"}


def check(module: str, source: str, is_package: bool = False) -> list[str]:
    return violations(module, imports_in(source, module, is_package, MODULES))


def test_a_function_level_import_that_goes_up_is_named():
    src = "import math\n\ndef frame():\n    from guidance.tracker import Frame\n    return Frame\n"
    (msg,) = check("bridge.detections", src)
    assert msg.startswith("bridge.detections:4 (bridge, inside a function): "
                          "`from guidance.tracker import Frame` goes up to guidance.tracker "
                          "(tracker)")


def test_module_level_relative_and_type_checking_imports_are_checked():
    assert check("sim_vehicle.world", "from guidance.tracker.tracker import Frame\n")
    assert check("sim_vehicle.world", "import guidance.planner\n")
    assert check("guidance.models.camera", "from ..tracker import tracker\n")      # relative
    assert check("guidance.models.camera", "from typing import TYPE_CHECKING\n"
                 "if TYPE_CHECKING:\n    from guidance.tracker import Frame\n")
    assert check("guidance.tracker.kalman", "from guidance import planner\n")      # sideways


def test_what_a_layer_may_import_passes():
    assert check("bridge.detections", "from guidance.models.frame import Frame\n"
                 "from bridge import codec\nimport numpy as np\nimport bridge\n") == []
    assert check("guidance.daemon", "from bridge import codec\n"
                 "from guidance.tracker import Tracker\n") == []
    assert check("sim_vehicle.world", "from . import camera_pose\n") == []


def test_a_package_below_executes_its_parents():
    """``guidance.tracker.frame`` listed as shared still runs ``guidance.tracker``'s __init__."""
    layers = {**LAYERS, "shared": (LAYERS["shared"][0] + ("guidance.tracker.frame",), ())}
    imps = imports_in("from guidance.tracker.frame import Frame\n", "guidance.models.camera",
                      False, MODULES | {"guidance.tracker.frame"})
    (msg,) = violations("guidance.models.camera", imps, layers)
    assert "goes up to guidance.tracker (tracker)" in msg


def test_unlisted_modules_and_busy_roots_fail():
    assert check("guidance.newthing", "") == [
        "guidance.newthing is in no layer: add it to LAYERS in tests/test_import_direction.py"]
    assert check("guidance", "from guidance import config\n", is_package=True)


def test_find_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None
    assert find_cycle({"a": {"a"}}) == ["a", "a"]
