"""The task a worker runs for one node: check, build, publish; never raise for a build failure.

A build failure comes back as a ``Result`` so that the launcher goes on with the independent
nodes and skips the dependants. Only ``UpstreamNotVisible`` is raised: the launcher retries the
task (``launcher.retries``), by which time a shared filesystem shows the upstream artifact.
"""

from __future__ import annotations

import socket
import time
from dataclasses import dataclass

from catalyst_cli.errors import RuntimeFailure, sigterm_interrupts
from catalyst_cli.launch.environment import mismatch
from catalyst_cli.launch.graph import Node
from catalyst_cli.progress import Reporter
from catalyst_cli.pipeline.runner import Runner, key_libs, stage_code
from catalyst_cli.store import Built, Store, artifact_key
from catalyst_cli.store.notes import NotingStore

VISIBILITY_WAIT_S = 2.0  # how long a worker looks for an upstream artifact before failing


class UpstreamNotVisible(RuntimeFailure):
    """An input the graph says is built is not (yet) visible on this host."""


@dataclass(frozen=True)
class Outcome:
    """A built or cached artifact of a command."""

    job: object
    key: str
    cached: bool
    seconds: float
    path: str
    summary: dict

    def line(self) -> str:
        state = "cached" if self.cached else "built"
        return f"{self.job.stage} {self.key} {state} {self.seconds:.2f}s {self.path}"

    @classmethod
    def of(cls, job, built: Built) -> "Outcome":
        return cls(job, built.meta["key"], built.cached, built.seconds, str(built.path),
                   built.meta.get("summary", {}))


@dataclass(frozen=True)
class Result:
    """What became of one node: 'done', 'failed' or 'skipped' (an upstream node failed)."""

    name: str
    state: str
    outcome: Outcome | None = None
    error: str = ""
    host: str = ""

    @property
    def ok(self) -> bool:
        return self.state == "done"


def run_node(node: Node, root: str, expected_env: dict, *upstream: Result,
             quiet: bool = True, fan_out: str | None = None, single_thread: bool = True
             ) -> Result:
    """``_run_node`` with SIGTERM raised as KeyboardInterrupt: a pool worker that SLURM's time
    limit ends (it signals every process of the job) removes its build's temporary folder, as
    on Ctrl-C. In the driver's own process the CLI has set this already."""
    with sigterm_interrupts():
        return _run_node(node, root, expected_env, *upstream, quiet=quiet, fan_out=fan_out,
                         single_thread=single_thread)


def _run_node(node: Node, root: str, expected_env: dict, *upstream: Result,
              quiet: bool = True, fan_out: str | None = None, single_thread: bool = True
              ) -> Result:
    """Build ``node`` from its upstream artifacts, once every upstream task is done.

    ``upstream`` are the results of the upstream tasks (Dask passes them, so it starts this
    task only when they are done). ``fan_out`` names a joblib backend for a stage's own
    parallel loop (Stage 1's sweep over C): "dask" spreads it over the cluster.
    ``single_thread``: one thread in every thread pool (a worker beside others); False in the
    driver's own process, where a stage keeps its ``blas_threads``.
    """
    host = socket.gethostname()
    blocked = [u.name for u in upstream if not u.ok]
    if blocked:
        return Result(node.name, "skipped", error=f"upstream {', '.join(blocked)} did not build",
                      host=host)
    try:
        differs = mismatch(expected_env)
        if differs:
            raise RuntimeFailure(f"worker environment differs from the driver's: {differs}")
        store = NotingStore(root)  # a failed build leaves a note for `catalyst status`
        inputs = {name: _visible(store, stage, key) for name, (stage, key) in node.inputs.items()}
        reporter = Reporter(quiet=quiet)
        reporter.announce = False  # the driver announces each node as its result comes back
        runner = Runner(store, reporter, max_threads=1 if single_thread else None)
        spec = runner.stage(node.stage)
        # The driver planned the key from the config it composed; a robot file edited since
        # would make this build something else, so the key is checked here, without composing.
        key = artifact_key(spec.name, spec.version, spec.config(node.cfg),
                           {n: k for n, (_, k) in node.inputs.items()}, code=stage_code(spec),
                           libs=key_libs(spec))
        if key != node.key:
            raise RuntimeFailure(f"a robot file changed while the run was in progress: "
                                 f"{node.stage} now has key {key}, planned {node.key}; rerun")
        with _backend(fan_out):
            built = runner.build(node.job, node.key, inputs, cfg=node.cfg, force=node.force,
                                 keys=node.keys)
        return Result(node.name, "done", Outcome.of(node.job, built), host=host)
    except UpstreamNotVisible:
        raise
    except Exception as exc:  # the failure is the result: siblings go on, dependants skip
        message = " ".join(str(exc).split()) or type(exc).__name__
        return Result(node.name, "failed", error=f"{type(exc).__name__}: {message}", host=host)


def _visible(store: Store, stage: str, key: str) -> Built:
    """An upstream artifact, waiting briefly for a shared filesystem to show it; never built here."""
    deadline = time.monotonic() + VISIBILITY_WAIT_S
    while True:
        try:
            return Built(store.path(stage, key), True, 0.0, store.verify(stage, key))
        except FileNotFoundError:
            if time.monotonic() > deadline:
                raise UpstreamNotVisible(f"{stage}/{key} is not visible on "
                                         f"{socket.gethostname()}") from None
            time.sleep(0.2)


def _backend(name: str | None):
    import contextlib

    if name is None:
        return contextlib.nullcontext()
    from joblib import parallel_config

    return parallel_config(backend=name)
