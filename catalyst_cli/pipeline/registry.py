"""Where the engine finds the stages it runs.

The engine sits below the stages, so it cannot import them; it loads the registry module by
name, the way a pipeline framework finds a project's pipelines (Kedro's pipeline registry).
"""

from __future__ import annotations

import importlib

STAGE_REGISTRY = "catalyst_cli.stages.registry"  # a module with STAGES: {name: Stage}


def stages() -> dict:
    """Every stage by name (``Stage`` instances)."""
    return importlib.import_module(STAGE_REGISTRY).STAGES
