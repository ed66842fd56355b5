"""The order a launcher starts ready nodes in: longest remaining path first.

A node's priority is its bottom level, the estimated build seconds of the longest chain from it
to the end of the graph (itself included). Starting the nodes with the most work behind them
first keeps the long chains (Stage 1, then the OPCETs with targets, then their collect, fits and
evaluations) off the tail of a run; the topological order the planner emits went seed by seed
and dataset by dataset, which can leave a late seed's OPCET on the run's tail.

The estimates are hints about the paper-size run (the build seconds of a cold 3-seed
reproduction, docs/performance.md). They decide only the order of independent builds, never
what a build computes: every artifact is a function of its key alone, so any order gives the
same store.
"""

from __future__ import annotations

from catalyst_cli.launch.graph import Graph, Node

# Build seconds of one artifact, by stage, at the paper's sizes (docs/performance.md).
STAGE_SECONDS = {"stage1": 80.0, "collect": 4.0, "train": 11.0, "evaluate": 1.0,
                 "diagnose": 14.0, "table": 10.0}
# Stage 2 by trajectory family: an OPCET with targets (catalyst, ill_centered), one without
# (spread), and the closed-form trajectories (cubic, chirp).
OPCET_TARGETS_SECONDS, OPCET_FREE_SECONDS, CLOSED_FORM_SECONDS = 60.0, 20.0, 3.0
OTHER_SECONDS = 2.0


def build_seconds(node: Node) -> float:
    """The estimated build time of one node, in seconds."""
    if node.stage != "stage2":
        return STAGE_SECONDS.get(node.stage, OTHER_SECONDS)
    traj = (node.cfg.get("trajectory") if node.cfg is not None else None) or {}
    family = traj.get("family")
    if family == "opcet":
        targets = any(traj.get(k, 0) for k in ("lambda_mu", "lambda_l2", "lambda_nll"))
        return OPCET_TARGETS_SECONDS if targets else OPCET_FREE_SECONDS
    if family == "fourier_optimal":
        return OPCET_FREE_SECONDS
    return CLOSED_FORM_SECONDS


def bottom_levels(graph: Graph, cost=build_seconds) -> dict[str, float]:
    """name -> the cost of the longest chain from that node to a sink, its own cost included."""
    below: dict[str, float] = dict.fromkeys(graph.nodes, 0.0)
    level: dict[str, float] = {}
    for name in reversed(list(graph.nodes)):  # dependants come after their inputs
        level[name] = cost(graph.nodes[name]) + below[name]
        for need in graph.nodes[name].needs:
            below[need] = max(below[need], level[name])
    return level


def start_order(graph: Graph, cost=build_seconds) -> list[str]:
    """The node names, longest remaining path first; ties keep the planner's order.

    Every node comes after its inputs: an input's level is at least its dependant's plus its own
    cost, which is not negative, and ties keep the planner's (topological) order."""
    level = bottom_levels(graph, cost)
    index = {name: i for i, name in enumerate(graph.nodes)}
    return sorted(graph.nodes, key=lambda n: (-level[n], index[n]))


def start_rank(graph: Graph) -> dict[str, int]:
    """name -> its place in `start_order` (0 first), in that order."""
    return {name: i for i, name in enumerate(start_order(graph))}
