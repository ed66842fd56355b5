"""What a worker must share with the driver before it may write under a planned key."""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

import catalyst_cli
from catalyst_cli.pipeline import registry
from catalyst_cli.pipeline.runner import versions
from catalyst_cli.store import machine

PACKAGE_DIR = Path(catalyst_cli.__file__).resolve().parent


@functools.lru_cache(maxsize=1)
def source_hash() -> str:
    """sha256 over the package's Python source (relative path and bytes of every ``*.py``)."""
    h = hashlib.sha256()
    for folder, dirs, files in os.walk(PACKAGE_DIR):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(f for f in files if f.endswith(".py")):
            path = Path(folder) / name
            h.update(str(path.relative_to(PACKAGE_DIR)).encode() + b"\0")
            h.update(path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def fingerprint() -> dict:
    """The package versions the artifacts record, the package's source hash, and the machine
    factors some stage puts in its keys (a worker on another BLAS kernel would build other
    numbers under the driver's keys)."""
    factors = machine.key_factors(tuple(sorted({f for stage in registry.stages().values()
                                                 for f in stage.machine_factors})))
    return {**versions(), "catalyst_cli source": source_hash(),
            **{f"machine {k}": " ".join(v) for k, v in factors.items()}}


def mismatch(expected: dict) -> str | None:
    """None when this process's environment equals ``expected``, else what differs."""
    mine = fingerprint()
    diff = [f"{k} {mine.get(k)} (driver {v})" for k, v in expected.items() if mine.get(k) != v]
    return ", ".join(diff) or None
