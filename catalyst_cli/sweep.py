"""Run many jobs (sweep points, the reproduction) through the launcher's artifact graph."""

from __future__ import annotations

from catalyst_cli.launch import Outcome, execute
from catalyst_cli.progress import Reporter
from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.store import Store


def run_many(jobs: list[Job], root: str, reporter: Reporter, force: bool = False,
             force_upstream: bool = False, label: str | None = None) -> list[Outcome]:
    """Every job's artifact, with whatever upstream is missing, on the configured launcher:
    sweeps and the reproduction take this one path (``force`` rebuilds the jobs themselves,
    ``force_upstream`` every artifact they need as well)."""
    if not jobs:
        return []
    return execute(planning_runner(Store(root), reporter), jobs, force=force, reporter=reporter,
                   force_upstream=force_upstream, label=label)


def planning_runner(store: Store, reporter: Reporter) -> Runner:
    """A runner whose keys, input jobs and target configs go through the store's plan cache."""
    from catalyst_cli.launch.plancache import PlanCache

    return Runner(store, reporter, cache=PlanCache.open(store.root))
