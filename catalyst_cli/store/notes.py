"""Notes the store keeps beside a stage's artifacts, never artifacts themselves.

- ``<root>/<stage>/.failed/<key>.json``: the last build of that key failed, and why (for
  ``catalyst status``). A successful build of the key removes it.
- ``<root>/<stage>/.rebuildable/<key>.json``: gc removed a damaged artifact whose key still
  holds; a rebuild gives the same payload under the same key, so the artifacts built on it are
  not orphans. A successful build of the key removes it.

This module stays out of the stages' import closure (it is not imported by ``store/__init__``),
so that editing it does not change any artifact key: the notes never change a payload.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from catalyst_cli.errors import CatalystError
from catalyst_cli.store.artifacts import Built, Store
from catalyst_cli.store.files import CorruptArtifact, read_json

FAILED = ".failed"
REBUILDABLE = ".rebuildable"


def _note(root: Path, kind: str, stage: str, key: str) -> Path:
    return Path(root) / stage / kind / f"{key}.json"


def _write(path: Path, record: dict) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(record))
    except OSError:  # a note only informs; it must never fail a command
        pass


def failure(root: Path, stage: str, key: str) -> str | None:
    """Why the last build of ``stage``/``key`` failed, or None when none is recorded."""
    try:
        return str(read_json(_note(root, FAILED, stage, key))["error"])
    except (CorruptArtifact, KeyError, TypeError):
        return None


def record_failure(root: Path, stage: str, key: str, error: str) -> None:
    text = " ".join(str(error).split())
    _write(_note(root, FAILED, stage, key),
           {"error": text[:300], "when": time.strftime("%Y-%m-%dT%H:%M:%S")})


def built(root: Path, stage: str, key: str) -> None:
    """The key is built: its notes no longer apply."""
    for kind in (FAILED, REBUILDABLE):
        _note(root, kind, stage, key).unlink(missing_ok=True)


def mark_rebuildable(root: Path, stage: str, key: str) -> None:
    _write(_note(root, REBUILDABLE, stage, key),
           {"removed": time.strftime("%Y-%m-%dT%H:%M:%S")})


def rebuildable(root: Path) -> set[tuple[str, str]]:
    """(stage, key) of the damaged artifacts gc removed whose key still holds."""
    return {(p.parent.parent.name, p.stem) for p in Path(root).glob(f"*/{REBUILDABLE}/*.json")}


class NotingStore(Store):
    """A Store whose builds leave a failure note when they fail and clear the key's notes
    when they succeed. (Input refused before any build writes nothing; a build that started
    and failed, exit 2 or 1, may already have published upstream artifacts, and notes why.)"""

    def build(self, stage, key, make, on_corrupt=lambda msg: None, force=False) -> Built:
        try:
            result = super().build(stage, key, make, on_corrupt=on_corrupt, force=force)
        except Exception as exc:
            # in the words the CLI printed: the type only for an unexpected failure
            said = " ".join(str(exc).split()) or type(exc).__name__
            record_failure(self.root, stage, key, said if isinstance(exc, CatalystError)
                           else f"{type(exc).__name__}: {said}")
            raise
        if not result.cached:
            built(self.root, stage, key)
        return result
