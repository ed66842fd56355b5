"""The artifact graph of a command: one node per artifact missing from the store.

Planning walks from the targets through ``Stage.inputs`` like ``make``: an artifact already in
the store (and intact) gets no node, and nothing upstream of it is visited. Each node carries
the config the driver composed and the key it planned, so a worker neither composes the config
again nor re-derives its upstream chain.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from omegaconf import DictConfig

from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.store import Store
from catalyst_cli.store.artifacts import META
from catalyst_cli.store.files import CorruptArtifact, read_json


@dataclass(eq=False)
class Node:
    """One artifact to build: ``<stage>-<key>`` is its task name on every launcher."""

    job: Job
    key: str
    cfg: DictConfig  # composed once by the driver
    inputs: dict[str, tuple[str, str]]  # input name -> (stage, key) of the upstream artifact
    needs: tuple[str, ...]  # names of the upstream nodes (inputs not yet in the store)
    force: bool = False
    keys: object = None  # the planner's Keys (key, config key, code hash) for the artifact's meta

    @property
    def stage(self) -> str:
        return self.job.stage

    @property
    def name(self) -> str:
        return f"{self.job.stage}-{self.key}"


@dataclass
class Graph:
    nodes: dict[str, Node] = field(default_factory=dict)  # in topological order
    present: set[str] = field(default_factory=set)  # names of artifacts already in the store
    # names of the artifacts upstream of present ones: not needed, so never visited (read from
    # the present artifacts' meta.json, which records their inputs' keys)
    pruned: set[str] = field(default_factory=set)

    def dependants(self, name: str) -> list[str]:
        return [n for n, node in self.nodes.items() if name in node.needs]


def plan(runner: Runner, targets: list[Job], force: bool = False,
         force_upstream: bool = False) -> Graph:
    """The nodes ``targets`` need. ``force`` rebuilds the targets (as ``Runner.ensure``),
    ``force_upstream`` every artifact they need as well (``reproduce --force``)."""
    graph = Graph()

    def visit(job: Job, is_target: bool) -> str | None:
        key = runner.key(job)
        name = f"{job.stage}-{key}"
        if name in graph.nodes:
            return name
        if name in graph.present:
            return None
        rebuild = (force and is_target) or force_upstream
        if not rebuild and runner.store.status(job.stage, key) == "ok":
            graph.present.add(name)
            return None
        upstream = runner.inputs(job)
        needs = [visit(j, False) for j in upstream.values()]
        graph.nodes[name] = Node(job, key, job.cfg,
                                 {n: (j.stage, runner.key(j)) for n, j in upstream.items()},
                                 tuple(dict.fromkeys(n for n in needs if n)), rebuild,
                                 runner.keys(job))
        return name

    for target in targets:
        visit(target, True)
    graph.pruned = _upstream_of(runner.store, graph.present) - graph.present - set(graph.nodes)
    return graph


def _upstream_of(store: Store, names: set[str]) -> set[str]:
    """Every artifact upstream of the artifacts ``names`` (``<stage>-<key>``), as their
    meta.json files record it (one read each: planning stays as fast as the pruning made it).
    The inputs of an upstream artifact that is no longer in the store cannot be read, so the
    walk stops there."""
    seen: set[str] = set()
    todo = list(names)
    while todo:
        stage, _, key = todo.pop().partition("-")
        try:
            inputs = read_json(store.path(stage, key) / META).get("inputs", {})
        except (OSError, CorruptArtifact, AttributeError):
            continue
        for label, up in inputs.items():
            name = f"{label.split(':')[0]}-{up}"  # input names are '<stage>' or '<stage>:<label>'
            if name not in seen:
                seen.add(name)
                todo.append(name)
    return seen
