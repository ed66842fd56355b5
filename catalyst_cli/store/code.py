"""The code part of a key: a hash of the project modules a stage's build runs.

Which modules: the static import closure, within ``catalyst_cli``, of the stage's module. Every
``import`` statement counts, at module level or inside a function (the stages import core/ and
sim/ lazily inside ``build``), except those under ``if TYPE_CHECKING:``. The closure is computed
from the source, not by importing, so hashing never loads MuJoCo. A declared list would drift as
modules move; the closure follows the code. Importing ``a.b.c`` also runs ``a/__init__`` and
``a/b/__init__``: a parent package counts, with the imports its module-level code makes (its
lazy names' imports run only when used, so they count only where the package is imported by
name). tests/test_code_coverage.py checks the closure against what a build really loads.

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
# The package root holds only the version and the Python API's lazy names.
NOT_CODE = frozenset({"catalyst_cli", "catalyst_cli.progress", "catalyst_cli.errors"})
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
def _parsed(name: str) -> tuple[str, tuple[str, ...], tuple[str, ...]]:
    """(normalised-AST sha256, project modules imported anywhere, those imported by module-level
    code) of one module, once per process."""
    path = module_file(name)
    tree = ast.parse(path.read_text(), filename=str(path))
    package = path.name == "__init__.py"
    imports = tuple(sorted(_imports(tree, name, package)))
    top = tuple(sorted(_imports(tree, name, package, module_level=True)))
    return _tree_hash(tree), imports, top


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
    seen, parents, todo = set(), set(), [(name, True)]
    while todo:
        mod, by_name = todo.pop()
        if mod in NOT_CODE or module_file(mod) is None or mod in seen or (
                not by_name and mod in parents):
            continue
        (seen if by_name else parents).add(mod)
        _, imports, top = _parsed(mod)
        todo.extend((m, True) for m in (imports if by_name else top))
        parts = mod.split(".")
        todo.extend((".".join(parts[:i]), False) for i in range(1, len(parts)))
    return tuple(sorted(seen | parents))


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


def _imports(tree: ast.AST, name: str, is_package: bool, module_level: bool = False) -> set[str]:
    """Project modules named by the import statements of ``tree`` (TYPE_CHECKING blocks skipped;
    with ``module_level``, only those that run on import, outside function bodies)."""
    found: set[str] = set()
    for node in _walk_runtime(tree, module_level):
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


def _walk_runtime(tree: ast.AST, module_level: bool = False):
    """ast.walk, without descending into ``if TYPE_CHECKING:`` bodies (never run), nor, with
    ``module_level``, into function bodies (run only when called)."""
    todo = [tree]
    while todo:
        node = todo.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if module_level and isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                   ast.Lambda)):
                continue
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
