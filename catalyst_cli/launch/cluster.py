"""launcher=dask and launcher=slurm: the graph as Dask distributed futures.

One future per node, keyed ``<stage>-<key>``, with the upstream futures as its arguments, so
the scheduler starts a node only when its inputs are built, and overlaps stages freely. A worker
that dies is replaced and its task rescheduled up to ``launcher.retries`` times (the scheduler's
``allowed-failures``); a task that raises (an upstream artifact not yet visible on a shared
filesystem) is retried as often.
"""

from __future__ import annotations

import contextlib
import logging
import re
import sys
from typing import Callable

from catalyst_cli.errors import BadInput
from catalyst_cli.launch.graph import Graph
from catalyst_cli.launch.local import FAN_OUT
from catalyst_cli.launch.priority import start_rank
from catalyst_cli.launch.task import Result, run_node

EXTRA = "pip install 'catalyst-cli[cluster]'"


def run_dask(graph: Graph, root: str, launcher, n_jobs: int, env: dict,
             on_result: Callable[[Result], None]) -> dict[str, Result]:
    distributed = _import("distributed")
    with connect(launcher, n_jobs) as client:
        futures = {}
        rank = start_rank(graph)
        for name, node in graph.nodes.items():
            futures[name] = client.submit(
                run_node, node, root, env, *[futures[n] for n in node.needs], key=name,
                retries=launcher.retries, pure=False,
                # Longest remaining path first (launch/priority.py), all below joblib's tasks
                # (priority 0): Stage 1's fits, on every chain's critical path, go before the
                # stages queued behind them.
                priority=-1 - rank[name],
                # Stage 1's sweep over C goes to the cluster's workers through joblib's Dask
                # backend (the task secedes from its worker thread while it waits).
                fan_out="dask" if node.stage in FAN_OUT else None)
        results: dict[str, Result] = {}
        for future in distributed.as_completed(list(futures.values())):
            if future.status == "finished":
                res = future.result()
            elif future.status != "error":  # cancelled: the scheduler or the client went away
                res = Result(future.key, "failed", error=f"task {future.status}")
            else:  # raised after its retries, or its worker died too often
                exc = future.exception()
                deaths = launcher.retries + 1
                why = (f"its worker died {deaths} time{'s' if deaths != 1 else ''}"
                       if type(exc).__name__ == "KilledWorker" else f"{type(exc).__name__}: {exc}")
                res = Result(future.key, "failed", error=why)
            results[future.key] = res
            on_result(res)
    return results


@contextlib.contextmanager
def connect(launcher, n_jobs: int):
    """A Client on the configured scheduler, or on a cluster started (and stopped) here."""
    dask = _import("dask")
    distributed = _import("distributed")
    # Read when a scheduler starts: a local or SLURM cluster's scheduler runs in this process.
    # A running scheduler (address, scheduler_file) keeps its own setting.
    with dask.config.set({"distributed.scheduler.allowed-failures": launcher.retries}):
        if launcher.get("address"):
            cluster, client = None, distributed.Client(launcher.address)
        elif launcher.get("scheduler_file"):
            cluster = None
            client = distributed.Client(scheduler_file=launcher.scheduler_file)
        elif launcher.name == "slurm":
            cluster = slurm_cluster(launcher)
            cluster.adapt(minimum_jobs=0, maximum_jobs=launcher.max_jobs)
            client = distributed.Client(cluster)
        else:
            cluster = distributed.LocalCluster(
                n_workers=n_jobs, threads_per_worker=1, processes=True,
                dashboard_address=None, silence_logs=logging.ERROR)
            client = distributed.Client(cluster)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def slurm_cluster(launcher):
    """A dask-jobqueue SLURMCluster: one single-thread worker process per core of each job,
    each retired ``lifetime_margin`` minutes (staggered) before the job's walltime ends, so
    adaptive scaling replaces it before SLURM kills it mid-task. Adaptive scaling closes only
    jobs none of whose workers is busy, and replaces a job that ended outside Dask."""
    _import("dask_jobqueue")
    from catalyst_cli.launch.slurm import JobCluster  # scales by whole jobs (see there)

    lifetime = walltime_minutes(launcher.walltime) - launcher.lifetime_margin
    if lifetime <= launcher.lifetime_stagger:
        raise BadInput(f"launcher.walltime={launcher.walltime!r} leaves no time to work after "
                       f"launcher.lifetime_margin={launcher.lifetime_margin} min and "
                       f"launcher.lifetime_stagger={launcher.lifetime_stagger} min")
    return JobCluster(
        queue=launcher.get("queue"), account=launcher.get("account"), cores=launcher.cores,
        processes=launcher.cores, memory=launcher.memory, walltime=launcher.walltime,
        python=sys.executable, job_extra_directives=list(launcher.job_extra),
        worker_extra_args=["--lifetime", f"{lifetime}m",
                           "--lifetime-stagger", f"{launcher.lifetime_stagger}m"],
        local_directory=launcher.get("local_directory"),
        log_directory=launcher.get("log_directory"))


def walltime_minutes(walltime: str) -> int:
    """SLURM's [D-]HH:MM[:SS] in whole minutes."""
    m = re.fullmatch(r"(?:(\d+)-)?(\d+):(\d{2})(?::(\d{2}))?", walltime)
    if not m:
        raise BadInput(f"launcher.walltime={walltime!r}: expected [D-]HH:MM[:SS]")
    days, hours, minutes, _ = (int(g) if g else 0 for g in m.groups())
    return days * 1440 + hours * 60 + minutes


def _import(name: str):
    try:
        return __import__(name)
    except ImportError as exc:
        raise BadInput(f"this launcher needs {name}; install the cluster extra: {EXTRA}") from exc
