"""dask-jobqueue's SLURMCluster, scaled adaptively by whole jobs.

A job runs ``launcher.cores`` worker processes, which Dask's SpecCluster keeps as one group
named after the job (workers ``<job>-0``, ``<job>-1``, ...). Two of its defaults break a run on
a real SLURM cluster (both seen on a one-node cluster, tests/test_slurm_cluster.py):

- Scaling down closes a job as soon as one of its workers is idle, and so kills its siblings in
  the middle of a build. Each such kill costs the task one of its ``launcher.retries``; the
  tiny reproduction's table failed this way ("its worker died 3 times").
- A job that ends outside Dask (scancel, a node failure, the walltime) stays in the cluster's
  books, because a worker's name is not its job's: adaptive scaling then counts the dead job
  as running and never submits a replacement, and the graph waits for ever.

Here a job is offered for closing only when none of its workers runs a task, is closed as a
whole, and is struck from the books once all its workers have left.
"""

from __future__ import annotations

import asyncio
import functools

import dask
from dask_jobqueue import SLURMCluster
from distributed.diagnostics.plugin import SchedulerPlugin


def job_of(name, grouped: bool) -> str:
    """The job a worker belongs to: its name without the group suffix ``-<i>``."""
    name = str(name)
    return name.rsplit("-", 1)[0] if grouped else name


def _job_key(grouped: bool, ws) -> str:  # Adaptive's worker_key: close workers job by job
    return job_of(ws.name, grouped)


class WholeJobs(SchedulerPlugin):
    """Offers a worker for retirement only when no worker of its job is busy."""

    name = "catalyst-whole-jobs"

    def __init__(self, grouped: bool):
        self.grouped = grouped

    def valid_workers_downscaling(self, scheduler, workers):
        busy = {job_of(ws.name, self.grouped) for ws in scheduler.workers.values()
                if ws.processing or ws.long_running}
        return [ws for ws in workers if job_of(ws.name, self.grouped) not in busy]


class JobCluster(SLURMCluster):
    """SLURMCluster whose adaptive scaling keeps busy jobs and replaces jobs that ended."""

    def __init__(self, *, processes: int, **kwargs):
        self._grouped = processes > 1
        options = {**(dask.config.get("jobqueue.slurm.scheduler-options", {}) or {}),
                   "plugins": [WholeJobs(self._grouped)]}
        super().__init__(processes=processes, scheduler_options=options, **kwargs)

    def adapt(self, *args, **kwargs):
        kwargs.setdefault("worker_key", functools.partial(_job_key, self._grouped))
        return super().adapt(*args, **kwargs)

    def _update_worker_status(self, op, msg):
        if op == "remove":
            job = job_of(self.scheduler_info["workers"][msg]["name"], self._grouped)

            def forget_if_gone():
                # The same grace as SpecCluster's own (lost-worker-timeout): a worker that only
                # reconnects is not a lost job.
                if job in self.workers and not any(
                        job_of(w["name"], self._grouped) == job
                        for w in self.scheduler_info["workers"].values()):
                    self.worker_spec.pop(job, None)  # adaptive scaling then submits another
                    self._futures.add(asyncio.ensure_future(self.workers.pop(job).close()))

            delay = dask.utils.parse_timedelta(
                dask.config.get("distributed.deploy.lost-worker-timeout"))
            asyncio.get_running_loop().call_later(delay, forget_if_gone)
        super()._update_worker_status(op, msg)
