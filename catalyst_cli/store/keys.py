"""Content keys: a stable hash of what produced an artifact (DVC-style: declared config and
inputs, plus the code the stage runs and the versions of the libraries that change numbers)."""

from __future__ import annotations

import hashlib
import json
import math
from typing import Any

KEY_LENGTH = 16


def canonical_json(obj: Any) -> str:
    """JSON with sorted keys and no whitespace, so equal configs give equal text in any process."""
    return json.dumps(_normalise(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)


def artifact_key(stage: str, version: int, config: dict, inputs: dict[str, str], *,
                 code: str | None = None, libs: dict | None = None) -> str:
    """First 16 hex digits of sha256 over the stage, its schema version, the config it reads and
    its input keys, and, when given, its code hash and library versions.

    Without ``code`` and ``libs`` (and with the inputs' config keys as ``inputs``) this is the
    artifact's *config key*: what it would be if no code or library ever changed. The store
    records both, so a command can tell "code changed" from "new config".
    """
    payload = {"stage": stage, "version": version, "config": config, "inputs": inputs}
    if code is not None:
        payload.update(code=code, libs=libs or {})
    return hashlib.sha256(canonical_json(payload).encode()).hexdigest()[:KEY_LENGTH]


def _normalise(obj: Any) -> Any:
    # Floats that are whole numbers hash like ints, so `c_max=40` and `c_max=40.0` agree;
    # tuples hash like lists.
    if isinstance(obj, dict):
        return {str(k): _normalise(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_normalise(v) for v in obj]
    if isinstance(obj, float):
        if not math.isfinite(obj):
            raise ValueError(f"non-finite value {obj!r} in a config")
        return int(obj) if obj.is_integer() and abs(obj) < 2**53 else obj
    return obj
