"""The layers hold: what each package may import (read from the source, not assumed), and no
module imports itself through others."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

from catalyst_cli.store import code

PKG = Path(__file__).resolve().parents[1] / "catalyst_cli"
# Each unit (a package, or a module at the package's top) and the project units it may import,
# lowest first. The engine (pipeline, launch) never imports what it runs (stages, models).
ALLOWED = {
    "errors": set(),
    "progress": set(),
    "core": set(),
    "store": {"errors"},
    "sim": {"errors"},
    "config": {"core", "errors"},
    "configured": {"config", "errors", "sim", "store"},
    "base_set": {"config", "configured", "core", "sim"},
    "pipeline": {"config", "errors", "progress", "store"},
    "report": {"core", "errors", "store"},
    "models": {"base_set", "config", "configured", "core", "errors", "pipeline", "sim",
               "store"},
    "stages": {"base_set", "config", "configured", "core", "errors", "models", "pipeline",
               "report", "sim", "store"},
    "launch": {"(root)", "config", "errors", "pipeline", "progress", "store"},
    "sweep": {"errors", "launch", "pipeline", "progress", "store"},
    "reproduce": {"config", "errors", "launch", "pipeline", "progress", "store", "sweep"},
    "export": {"configured", "errors", "pipeline", "sim", "store"},
    "commands": {"config", "errors", "launch", "pipeline", "progress", "reproduce", "stages",
                 "store", "sweep"},
    "cli": {"commands", "config", "errors", "export", "progress", "store"},
    "__main__": {"cli"},
    "(root)": {"core", "models"},
}
# third-party modules a unit must never import
FORBIDDEN_LIBS = {
    "core": {"mujoco", "hydra", "omegaconf", "pandas", "pyarrow", "typer"},
    "config": {"mujoco"},
    "sim": {"hydra", "omegaconf"},
    "report": {"mujoco", "hydra"},
    "pipeline": {"mujoco"},
    "launch": {"mujoco"},
}


def _modules() -> list[str]:
    out = []
    for path in sorted(PKG.rglob("*.py")):
        parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
        out.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return out


def _unit(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "(root)"


def _third_party(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return {n.split(".")[0] for n in names}


def test_every_unit_has_a_layer():
    assert {_unit(m) for m in _modules()} == set(ALLOWED)


@pytest.mark.parametrize("unit", sorted(ALLOWED))
def test_unit_imports_only_what_it_may(unit):
    bad = []
    for mod in (m for m in _modules() if _unit(m) == unit):
        for name in code._parsed(mod)[1]:
            other = _unit(name)
            if other != unit and other not in ALLOWED[unit]:
                bad.append(f"{mod} imports {name}")
        path = code.module_file(mod)
        for lib in _third_party(path) & FORBIDDEN_LIBS.get(unit, set()):
            bad.append(f"{mod} imports {lib}")
    assert not bad, bad


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    index, low, stack, on, circles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                circles.append(sorted(comp))

    for v in list(graph):
        if v not in index:
            visit(v)
    return circles


def test_no_module_imports_itself_through_others():
    # every import counts, the lazy ones inside functions too
    assert not _circles({m: set(code._parsed(m)[1]) for m in _modules()})


def test_the_circle_check_finds_a_hand_made_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert _circles(graph) == [["a", "b", "c"]]


def test_config_modules_import_without_a_circle():
    # groups must not import schema (schema imports groups)
    assert "catalyst_cli.config.schema" not in code._parsed("catalyst_cli.config.groups")[1]
