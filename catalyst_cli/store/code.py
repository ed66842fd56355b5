"""The code part of a key: a hash of the project modules a stage's build runs.

Which modules: the static import closure, within ``catalyst_cli``, of the stage's module. Every
``import`` statement counts, at module level or inside a function (the stages import core/ and
sim/ lazily inside ``build``), except those under ``if TYPE_CHECKING:``. The closure is computed
from the source, not by importing, so hashing never loads MuJoCo. A declared list would drift as
modules move; the closure follows the code. A parent package's ``__init__`` counts only when it
is imported by name, so that ``catalyst_cli.stages`` (which registers every stage) does not tie
every stage to every other.

How: each module's source is parsed, its docstrings are dropped, and the AST is dumped without
line numbers, so comments, docstrings and formatting do not change the hash; a changed constant,
name or statement does. The dump's layout belongs to the Python minor version, so a new Python
minor changes every key once (it may change numbers as well).
"""

from __future__ import annotations

import ast
import functools
import hashlib
from importlib import metadata
from pathlib import Path

PACKAGE = "catalyst_cli"
PACKAGE_DIR = Path(__file__).resolve().parents[1]
# Modules that only print or classify failures: they never change a payload, so an edit to them
# should not rebuild the store.
NOT_CODE = frozenset({"catalyst_cli.progress", "catalyst_cli.errors"})
# Libraries whose major.minor version enters every key: they change numbers.
KEY_LIBRARIES = ("mujoco", "numpy", "scipy", "scikit-learn")
CODE_HASH_LENGTH = 16


def module_file(name: str) -> Path | None:
    """The source file of project module ``name`` (``a.b`` -> a/b.py or a/b/__init__.py)."""
    if name != PACKAGE and not name.startswith(PACKAGE + "."):
        return None
    base = PACKAGE_DIR.joinpath(*name.split(".")[1:])
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


@functools.lru_cache(maxsize=None)
def _parsed(name: str) -> tuple[str, tuple[str, ...]]:
    """(normalised-AST sha256, project modules imported) of one module, once per process."""
    path = module_file(name)
    tree = ast.parse(path.read_text(), filename=str(path))
    imports = tuple(sorted(_imports(tree, name, path.name == "__init__.py")))
    return _tree_hash(tree), imports


def source_hash(source: str) -> str:
    """sha256 of Python source with comments, docstrings and formatting normalised away."""
    return _tree_hash(ast.parse(source))


def _tree_hash(tree: ast.AST) -> str:
    _strip_docstrings(tree)
    dump = ast.dump(tree, annotate_fields=False, include_attributes=False)
    return hashlib.sha256(dump.encode()).hexdigest()


def module_hash(name: str) -> str:
    """sha256 of the module's AST with docstrings removed (comments and layout never enter)."""
    return _parsed(name)[0]


@functools.lru_cache(maxsize=None)
def closure(name: str) -> tuple[str, ...]:
    """Every project module that ``name`` imports, directly or not, ``name`` included; sorted."""
    seen, todo = set(), [name]
    while todo:
        mod = todo.pop()
        if mod in seen or mod in NOT_CODE or module_file(mod) is None:
            continue
        seen.add(mod)
        todo.extend(_parsed(mod)[1])
    return tuple(sorted(seen))


@functools.lru_cache(maxsize=None)
def code_hash(name: str) -> str:
    """The code part of a key for the stage defined in module ``name``: 16 hex digits."""
    h = hashlib.sha256()
    for mod in closure(name):
        h.update(f"{mod}:{module_hash(mod)}\n".encode())
    return h.hexdigest()[:CODE_HASH_LENGTH]


@functools.lru_cache(maxsize=1)
def library_versions() -> dict[str, str | None]:
    """major.minor of each library in KEY_LIBRARIES (None when it is not installed)."""
    out = {}
    for lib in KEY_LIBRARIES:
        try:
            out[lib] = ".".join(metadata.version(lib).split(".")[:2])
        except metadata.PackageNotFoundError:
            out[lib] = None
    return out


def _imports(tree: ast.AST, name: str, is_package: bool) -> set[str]:
    """Project modules named by the import statements of ``tree`` (TYPE_CHECKING blocks skipped)."""
    found: set[str] = set()
    for node in _walk_runtime(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(node, name, is_package)
            # `from pkg import sub` imports the submodule when one of that name exists; the
            # package itself counts only for the names that are not submodules (a package's
            # __init__ re-exports; counting it would tie e.g. collect to every other stage)
            subs = {f"{base}.{a.name}" for a in node.names
                    if module_file(f"{base}.{a.name}") is not None}
            found.update(subs)
            if len(subs) < len(node.names):
                found.add(base)
    return {m for m in found if module_file(m) is not None}


def _absolute(node: ast.ImportFrom, name: str, is_package: bool) -> str:
    if not node.level:
        return node.module or ""
    parts = name.split(".")
    parts = parts if is_package else parts[:-1]
    parts = parts[:len(parts) - node.level + 1]
    return ".".join(parts + ([node.module] if node.module else []))


def _walk_runtime(tree: ast.AST):
    """ast.walk, without descending into ``if TYPE_CHECKING:`` bodies (never run)."""
    todo = [tree]
    while todo:
        node = todo.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child.test):
                todo.extend(child.orelse)
                continue
            todo.append(child)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _strip_docstrings(tree: ast.AST) -> None:
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(
                    getattr(body[0], "value", None), ast.Constant) and isinstance(
                    body[0].value.value, str):
                node.body = body[1:]
