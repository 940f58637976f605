"""The package layout: runtime cores import no training, evaluation or CLI code; no import cycles."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "firebot"

RUNTIME_MODULES = ("firebot.detection.detector", "firebot.fusion.kalman", "firebot.mission.run")
# Not runtime: training, evaluation and every command-line module.
NOT_RUNTIME_PARTS = ("training", "evaluation", "cli", "bench", "stream_eval")


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, top_level_only: bool) -> set[str]:
    """firebot modules ``path`` imports (``from a import b`` counts a.b when that is a module)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    # Imports under ``if TYPE_CHECKING:`` never run: type annotations only.
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            node.body = []
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    found: set[str] = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("firebot")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("firebot"):
            subs = {f"{node.module}.{a.name}" for a in node.names}
            modules = {m for m in subs if _path_of(m) is not None}
            found |= modules
            if modules != subs:  # names defined in the module (or package) itself
                found.add(node.module)
    return found


def _path_of(module: str) -> Path | None:
    base = SRC.joinpath(*module.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _all_modules() -> dict[str, Path]:
    return {_module_name(p): p for p in PACKAGE.rglob("*.py")}


def _is_runtime(module: str) -> bool:
    return not any(part in NOT_RUNTIME_PARTS for part in module.split(".")[1:])


def test_runtime_import_loads_no_training_evaluation_or_cli():
    """In a fresh interpreter, the detector and the Kalman filter load none of those modules."""
    code = (
        "import json, sys\n"
        f"import {', '.join(RUNTIME_MODULES)}\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith('firebot'))))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    loaded = json.loads(out)
    assert set(RUNTIME_MODULES) <= set(loaded)
    offenders = [m for m in loaded if not _is_runtime(m)]
    assert offenders == [], f"runtime import loaded {offenders}"


@pytest.mark.parametrize("stage", ["detection", "fusion", "sim", "locomotion", "mission"])
def test_runtime_modules_never_import_training_evaluation_or_cli(stage):
    """Not even lazily, inside a function: every import in a runtime module is a runtime one."""
    bad = {}
    for name, path in _all_modules().items():
        if not name.startswith(f"firebot.{stage}") or not _is_runtime(name):
            continue
        wrong = sorted(m for m in _imports(path, top_level_only=False) if not _is_runtime(m))
        if wrong:
            bad[name] = wrong
    assert bad == {}


def test_no_import_cycles():
    """The import graph of the whole package, lazy imports inside functions included, is acyclic."""
    modules = _all_modules()
    graph = {
        name: {m for m in _imports(path, top_level_only=False) if m in modules and m != name}
        for name, path in modules.items()
    }
    # A package's __init__ is imported before any of its modules; that edge is not a cycle.
    state: dict[str, int] = {}
    cycle: list[str] = []

    def visit(node: str, stack: list[str]) -> bool:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycle.extend(stack[stack.index(nxt) :] + [nxt])
                return True
            if state.get(nxt) is None and visit(nxt, stack + [nxt]):
                return True
        state[node] = 2
        return False

    for start in sorted(graph):
        if state.get(start) is None and visit(start, [start]):
            break
    assert cycle == [], " -> ".join(cycle)


def test_old_vision_package_is_gone():
    assert not (PACKAGE / "vision").exists()
    with pytest.raises(ModuleNotFoundError):
        __import__("firebot.vision")
