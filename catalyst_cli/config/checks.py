"""Range checks the config schemas share: a ValueError naming the key and the value."""

from __future__ import annotations

from typing import Any


def require(ok: bool, key: str, value: Any, why: str) -> None:
    """Raise ValueError ``"<key>=<value>: <why>"`` unless ``ok``."""
    if not ok:
        raise ValueError(f"{key}={value!r}: {why}")


def require_pair(ok: bool, key: str, value: Any, other: str, other_value: Any, why: str) -> None:
    """Raise ValueError ``"<key>=<value>, <other>=<other_value>: <why>"`` unless ``ok``: a check
    across two keys names both, since either may be the one the user set."""
    if not ok:
        raise ValueError(f"{key}={value!r}, {other}={other_value!r}: {why}")


def per_joint(values, n: int, key: str, positive: bool = False) -> None:
    """``values`` has one entry per joint (``n``), each > 0 if ``positive``."""
    require(len(values) == n, key, list(values), f"needs one value per joint ({n})")
    if positive:
        require(all(v > 0 for v in values), key, list(values), "every value must be > 0")
