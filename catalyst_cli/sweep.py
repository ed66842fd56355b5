"""Run many jobs on the configured number of workers (sweep points, the reproduction's waves)."""

from __future__ import annotations

import signal
from dataclasses import dataclass

from joblib import Parallel, delayed
from threadpoolctl import threadpool_limits

from catalyst_cli.errors import RuntimeFailure
from catalyst_cli.progress import Reporter, describe
from catalyst_cli.stages.base import Job
from catalyst_cli.stages.runner import Runner
from catalyst_cli.store import Store


@dataclass(frozen=True)
class Outcome:
    job: Job
    key: str
    cached: bool
    seconds: float
    path: str
    summary: dict

    def line(self) -> str:
        state = "cached" if self.cached else "built"
        return f"{self.job.stage} {self.key} {state} {self.seconds:.2f}s {self.path}"


def run_one(job: Job, root: str, quiet: bool, force: bool = False,
            expected_key: str | None = None, reporter: Reporter | None = None) -> Outcome:
    runner = Runner(Store(root), reporter or Reporter(quiet=quiet))
    if expected_key is not None and runner.key(job) != expected_key:
        # A worker composes the config from conf/ (and hashes the robot files) again: an edit
        # since the run started would otherwise build something other than what was planned.
        raise RuntimeFailure(
            f"conf/ or a robot file changed while the run was in progress: {job.stage} "
            f"{' '.join(job.overrides)} now has key {runner.key(job)}, planned {expected_key}; "
            f"rerun the command")
    built = runner.ensure(job, force=force)
    return Outcome(job, built.meta["key"], built.cached, built.seconds, str(built.path),
                   built.meta.get("summary", {}))


def run_many(jobs: list[Job], root: str, n_jobs: int, quiet: bool, force: bool = False,
             reporter: Reporter | None = None) -> list[Outcome]:
    """Each job in its own process when there are several; one BLAS thread per worker.

    ``reporter`` hears of each artifact as it is built (in this process, every one; from the
    workers, the jobs themselves, as each finishes). The outcomes come back in job order.
    """
    if not jobs:
        return []
    if len(jobs) == 1 or n_jobs == 1:
        return [run_one(j, root, quiet, force, reporter=reporter) for j in jobs]
    planner = Runner(Store(root))
    done: dict[int, Outcome] = {}
    for i, outcome in Parallel(n_jobs=min(n_jobs, len(jobs)), backend="loky",
                               return_as="generator_unordered", initializer=_worker_signals)(
            delayed(_limited)(i, j, root, force, planner.key(j)) for i, j in enumerate(jobs)):
        done[i] = outcome
        if reporter is not None and not outcome.cached:
            reporter.built(outcome.job.stage, outcome.key, describe(outcome.job), outcome.seconds)
    return [done[i] for i in range(len(jobs))]


def _limited(i: int, job: Job, root: str, force: bool, expected_key: str) -> tuple[int, Outcome]:
    global _BUILDING
    _BUILDING = True
    try:
        with threadpool_limits(limits=1):
            return i, run_one(job, root, quiet=True, force=force, expected_key=expected_key)
    finally:
        _BUILDING = False


# Ctrl-C reaches every process of the terminal's group. The parent reports it and stops the
# workers; a worker only stops its build (so the store removes the temporary folder) and never
# prints a traceback of its own while it waits for work.
_BUILDING = False


def _worker_signals() -> None:
    signal.signal(signal.SIGINT, _interrupt_a_build)


def _interrupt_a_build(signum, frame) -> None:
    if _BUILDING:
        raise KeyboardInterrupt
