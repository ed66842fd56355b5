"""Run a command's artifact graph on the configured launcher (conf/launcher: local, dask, slurm).

Every launcher has the same failure semantics: a failing node lets its independent siblings
finish and publish, its dependants are skipped and named, a node whose worker died is retried
(``launcher.retries``), and the command exits 1 with a summary; a rerun builds what is missing.
"""

from __future__ import annotations

import sys
import time

from catalyst_cli.errors import RuntimeFailure
from catalyst_cli.launch.environment import fingerprint
from catalyst_cli.launch.graph import Graph, Node, plan
from catalyst_cli.launch.plancache import conf_snapshot
from catalyst_cli.launch.task import Outcome, Result
from catalyst_cli.progress import Reporter, count, describe
from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Runner

__all__ = ["Graph", "Node", "Outcome", "Result", "execute", "plan", "plan_line", "run_graph"]


def execute(runner: Runner, targets: list[Job], *, force: bool, reporter: Reporter,
            force_upstream: bool = False, label: str | None = None) -> list[Outcome]:
    """Plan the graph of ``targets``, build what is missing, and return one outcome per target.

    Raises RuntimeFailure (exit 1) naming what failed and what was skipped.
    """
    start = time.perf_counter()
    with conf_snapshot():
        graph = plan(runner, targets, force, force_upstream)
        cfg = runner.cfg(targets[0])
    if runner.cache is not None:
        runner.cache.save()
    reporter.plan(len(graph.nodes), label or targets[0].stage,
                  missing={(n.stage, n.key): describe(n.job)
                           for n in graph.nodes.values() if not n.force})
    reporter.info(f"{plan_line(graph)} launcher={cfg.launcher.name} "
                  f"[{time.perf_counter() - start:.2f}s]")
    results = run_graph(graph, str(runner.store.root), cfg.launcher, cfg.n_jobs, reporter)
    failed = [r for r in results.values() if r.state == "failed"]
    skipped = [r for r in results.values() if r.state == "skipped"]
    if failed or skipped:
        for r in failed:
            print(f"failed: {_describe(graph.nodes[r.name])}{_on(r)}: {r.error}", file=sys.stderr)
        for r in skipped:
            print(f"skipped: {_describe(graph.nodes[r.name])}: {r.error}", file=sys.stderr)
        others = len(results) - len(failed) - len(skipped)
        raise RuntimeFailure(
            f"{len(failed)} of {count(len(graph.nodes), 'artifact')} failed "
            f"({', '.join(r.name for r in failed)}) and {count(len(skipped), 'dependant')} "
            f"{'was' if len(skipped) == 1 else 'were'} skipped; the {others} "
            f"other{'' if others == 1 else 's'} {'was' if others == 1 else 'were'} published, "
            f"and a rerun builds only what is missing")
    out = []
    for target in targets:
        res = results.get(f"{target.stage}-{runner.key(target)}")
        out.append(res.outcome if res is not None else Outcome.of(target, runner.ensure(target)))
    return out


def plan_line(graph: Graph) -> str:
    """What the plan holds, each part counted: ``plan: 29 artifacts: 2 to build (stage1 1,
    table 1), 14 cached, 13 not needed (upstream of cached ones)``. The total is every
    artifact the command rests on, the pruned ones included."""
    stages: dict[str, int] = {}
    for node in graph.nodes.values():
        stages[node.stage] = stages.get(node.stage, 0) + 1
    total = len(graph.nodes) + len(graph.present) + len(graph.pruned)
    which = f" ({', '.join(f'{s} {n}' for s, n in stages.items())})" if stages else ""
    pruned = " (upstream of cached ones)" if graph.pruned else ""
    return (f"plan: {count(total, 'artifact')}: {len(graph.nodes)} to build{which}, "
            f"{len(graph.present)} cached, {len(graph.pruned)} not needed{pruned};")


def run_graph(graph: Graph, root: str, launcher, n_jobs: int, reporter: Reporter
              ) -> dict[str, Result]:
    """Every node's result, on the launcher ``launcher`` (the config's ``launcher`` section)."""
    if not graph.nodes:
        return {}
    env = fingerprint()

    def report(res: Result) -> None:
        if not res.ok:
            return
        node = graph.nodes[res.name]
        if res.outcome.cached:  # another process built it while this one's task waited
            reporter.found(node.stage, node.key, describe(node.job), res.outcome.seconds)
        else:
            reporter.built(node.stage, node.key, describe(node.job), res.outcome.seconds)

    if launcher.name == "local":
        from catalyst_cli.launch.local import run_local

        results = run_local(graph, root, n_jobs, launcher.retries, env, report, reporter.quiet)
    else:
        from catalyst_cli.launch.cluster import run_dask

        results = run_dask(graph, root, launcher, n_jobs, env, report)
    return settle(graph, results)


def settle(graph: Graph, results: dict[str, Result]) -> dict[str, Result]:
    """A node whose upstream node failed or was skipped is skipped (Dask reports such a node as
    erred with its upstream's exception when the upstream task raised)."""
    out: dict[str, Result] = {}
    for name, node in graph.nodes.items():
        res = results[name]
        bad = [n for n in node.needs if not out[n].ok]
        if bad and res.state != "skipped":
            res = Result(name, "skipped", error=f"upstream {', '.join(bad)} did not build")
        out[name] = res
    return out


def _describe(node: Node) -> str:
    return f"{node.name} ({' '.join(node.job.overrides) or 'defaults'})"


def _on(res: Result) -> str:
    return f" on {res.host}" if res.host else ""
