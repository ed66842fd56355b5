"""`catalyst reproduce`: every artifact the tables need, in dependency order, then the report.

Artifacts of one stage do not depend on each other, so each stage's missing artifacts are built
as one parallel wave (joblib, ``n_jobs`` workers); upstream waves finish first.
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

ORDER = ("stage1", "stage2", "collect", "train", "evaluate", "diagnose", "table")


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
    target = Job("table", overrides)
    n_jobs = target.cfg.n_jobs
    runner = Runner(store, reporter)
    waves = plan(runner, target)
    start = time.perf_counter()
    for stage in ORDER[:-1]:
        missing = [j for k, j in waves[stage].items() if store.status(stage, k) != "ok"]
        have = len(waves[stage]) - len(missing)
        reporter.info(f"{stage}: {len(waves[stage])} artifacts, {have} cached, "
                      f"building {len(missing)}")
        t0 = time.perf_counter()
        for outcome in run_many(missing, str(store.root), n_jobs, reporter.quiet):
            reporter.info(f"  {outcome.line()}")
        if missing:
            reporter.info(f"  {stage} wave: {time.perf_counter() - t0:.1f}s")
    built = runner.ensure(target, force=force)
    report = publish_report(built.path, store.root / "report")
    state = "cached" if built.cached else "built"
    print(f"report {report}")
    print(f"table {built.meta['key']} {state} {time.perf_counter() - start:.2f}s {built.path}")
    return built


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
