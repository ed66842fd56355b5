"""The public names of core/ and the public Python API carry numpydoc sections.

Public: the names in each core subpackage's ``__all__``, the functions and classes defined in
core/metrics.py, stats.py and diagnostics.py, and PPLM, ParametricModel (core's, and the one
bound to its robot when Pinocchio is installed) and Feedforward with their public methods. A
function needs Parameters (if it takes any), Returns, and Raises when its body raises; a class
(other than a warning) needs Parameters or Attributes.
"""

from __future__ import annotations

import importlib
import inspect
import textwrap

import pytest

SUBPACKAGES = ["mixture", "centres", "excitation", "identification", "trajectories"]
MODULES = ["metrics", "stats", "diagnostics"]
API_CLASSES = [("PPLM", "catalyst_cli.core.mixture.gmr"), ("Feedforward", "catalyst_cli.models.feedforward"),
               ("ParametricModel", "catalyst_cli.core.identification"),
               ("ParametricModel", "catalyst_cli.models.ls")]


def _public():
    out = []
    for sub in SUBPACKAGES:
        mod = importlib.import_module(f"catalyst_cli.core.{sub}")
        out += [(f"core.{sub}.{n}", getattr(mod, n)) for n in mod.__all__]
    for name in MODULES:
        mod = importlib.import_module(f"catalyst_cli.core.{name}")
        out += [(f"core.{name}.{n}", o) for n, o in vars(mod).items() if not n.startswith("_")
                and (inspect.isfunction(o) or inspect.isclass(o)) and o.__module__ == mod.__name__]
    for cls_name, module in API_CLASSES:
        try:
            cls = getattr(importlib.import_module(module), cls_name)
        except ImportError:  # the LS model needs Pinocchio (an optional extra)
            continue
        out.append((f"{module}.{cls_name}", cls))
        for name, member in vars(cls).items():
            if isinstance(member, (classmethod, staticmethod)):
                member = member.__func__
            if not name.startswith("_") and inspect.isfunction(member) or name == "__call__":
                out.append((f"{module}.{cls_name}.{name}", member))
    return [(n, o) for n, o in out if inspect.isfunction(o) or inspect.isclass(o)]


def _missing(obj) -> list[str]:
    doc = inspect.getdoc(obj) or ""
    if inspect.isclass(obj):
        if issubclass(obj, Warning):
            return []
        return [] if ("Parameters\n---" in doc or "Attributes\n---" in doc) else ["Parameters"]
    missing = []
    if [p for p in inspect.signature(obj).parameters if p not in ("self", "cls")]:
        missing += [] if "Parameters\n---" in doc else ["Parameters"]
    missing += [] if "Returns\n---" in doc else ["Returns"]
    body = textwrap.dedent(inspect.getsource(obj))
    if "raise " in body.replace(obj.__doc__ or "", "") and "Raises\n---" not in doc:
        missing.append("Raises")
    return missing


@pytest.mark.parametrize("name, obj", _public(), ids=lambda v: v if isinstance(v, str) else "")
def test_public_names_have_numpydoc_sections(name, obj):
    assert _missing(obj) == [], f"{name} lacks {_missing(obj)}"


def test_the_check_can_fail():
    def bare(x):
        """No sections."""
        raise ValueError(x)

    assert _missing(bare) == ["Parameters", "Returns", "Raises"]
