"""`catalyst reproduce`: every artifact the tables need, in dependency order, then the report.

The missing artifacts form one graph (catalyst_cli/launch): each is built as soon as its inputs
are, on the configured launcher (``launcher=local|dask|slurm``), so stages overlap.
"""

from __future__ import annotations

import os
import shutil
import time
import uuid
from pathlib import Path

from filelock import FileLock

from catalyst_cli.progress import Reporter
from catalyst_cli.stages.base import Job
from catalyst_cli.stages.runner import Runner
from catalyst_cli.store import Store
from catalyst_cli.sweep import run_many

ORDER = ("stage1", "stage2", "collect", "train", "evaluate", "table")


def plan(runner: Runner, target: Job) -> dict[str, dict[str, Job]]:
    """Every job ``target`` needs, by stage, one per key."""
    waves: dict[str, dict[str, Job]] = {s: {} for s in ORDER}
    todo = [target]
    while todo:
        job = todo.pop()
        key = runner.key(job)
        if key in waves[job.stage]:
            continue
        waves[job.stage][key] = job
        todo.extend(runner.stage(job.stage).inputs(job).values())
    return waves


def reproduce(store: Store, overrides: tuple[str, ...], *, force: bool, reporter: Reporter):
    """Build every missing artifact of the table's graph on the configured launcher (one task
    per artifact, started when its inputs are built), then publish the report."""
    target = Job("table", overrides)
    start = time.perf_counter()
    [outcome] = run_many([target], str(store.root), reporter, force=force)
    report = publish_report(Path(outcome.path), store.root / "report")
    print(f"report {report}")
    state = "cached" if outcome.cached else "built"
    print(f"table {outcome.key} {state} {time.perf_counter() - start:.2f}s {outcome.path}")
    return outcome


def publish_report(artifact: Path, dest: Path) -> Path:
    """Copy the table artifact's payload to ``outputs/report/`` (a view; the artifact is the
    record). The copy is swapped in with renames, so a reader never sees half a report; a lock
    keeps two runs that finish together from swapping at once."""
    tmp = dest.parent / f".report-{uuid.uuid4().hex[:8]}"
    shutil.copytree(artifact, tmp)
    with FileLock(str(dest.parent / ".report.lock")):
        if dest.exists():
            old = dest.parent / f".report-old-{uuid.uuid4().hex[:8]}"
            os.rename(dest, old)
            os.rename(tmp, dest)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(tmp, dest)
    return dest
