"""The layers hold: what each package may import (read from the source, not assumed)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "catalyst_cli"
# third-party modules core/ must never import, and the package's own layers each may not
FORBIDDEN = {
    "core": {"mujoco", "hydra", "omegaconf", "pandas", "pyarrow", "typer",
             "catalyst_cli.config", "catalyst_cli.sim", "catalyst_cli.store",
             "catalyst_cli.stages", "catalyst_cli.report", "catalyst_cli.errors",
             "catalyst_cli.cli"},
    "config": {"mujoco", "catalyst_cli.sim", "catalyst_cli.store", "catalyst_cli.stages",
               "catalyst_cli.report", "catalyst_cli.cli"},
    "sim": {"hydra", "omegaconf", "catalyst_cli.config", "catalyst_cli.core",
            "catalyst_cli.store", "catalyst_cli.stages", "catalyst_cli.report"},
    "report": {"mujoco", "hydra", "catalyst_cli.stages", "catalyst_cli.sim", "catalyst_cli.cli"},
}


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_layer_imports_only_what_it_may(layer):
    bad = []
    for path in sorted((PKG / layer).rglob("*.py")):
        for name in _imports(path):
            if any(name == f or name.startswith(f + ".") for f in FORBIDDEN[layer]):
                bad.append(f"{path.relative_to(PKG)} imports {name}")
    assert not bad, bad


def test_config_modules_import_without_a_circle():
    # groups must not import schema (schema imports groups): the circle issue 16 broke
    assert "catalyst_cli.config.schema" not in _imports(PKG / "config" / "groups.py")
