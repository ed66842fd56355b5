"""The launchers' start order (launch/priority.py): longest remaining path first.

Oracles: bottom levels worked out by hand on a small graph, and the paper graph's own shape
(planned for real at tiny sizes): every input before its dependants, and the OPCETs with targets,
the long builds that used to end a run, before any evaluation.
"""

from __future__ import annotations

from types import SimpleNamespace

from reliability_tools import TINY

from catalyst_cli.launch import plan
from catalyst_cli.launch.graph import Graph
from catalyst_cli.launch.priority import bottom_levels, build_seconds, start_order
from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.store import Store


def _graph(needs: dict[str, tuple[str, ...]]) -> Graph:
    graph = Graph()
    for name, inputs in needs.items():  # written in topological order
        graph.nodes[name] = SimpleNamespace(needs=inputs, stage=name)
    return graph


def test_bottom_levels_match_a_hand_count():
    # a(1) -> b(2) -> d(1); a -> c(10) -> d; e(5) alone. Longest chains: d 1, b 3, c 11, a 12, e 5.
    # The heavy branch c comes after b in the planner's order, so a level that kept the last
    # dependant seen instead of the largest would give a 4.
    graph = _graph({"a": (), "b": ("a",), "c": ("a",), "d": ("b", "c"), "e": ()})
    cost = {"a": 1, "b": 2, "c": 10, "d": 1, "e": 5}
    levels = bottom_levels(graph, cost=lambda node: cost[node.stage])
    assert levels == {"a": 12, "b": 3, "c": 11, "d": 1, "e": 5}
    assert start_order(graph, cost=lambda node: cost[node.stage]) == ["a", "c", "e", "b", "d"]


def test_ties_keep_the_planners_order():
    graph = _graph({"x": (), "y": (), "z": ()})
    assert start_order(graph, cost=lambda node: 1.0) == ["x", "y", "z"]


def test_the_paper_graph_starts_its_long_opcets_before_any_evaluation(tmp_path):
    graph = plan(Runner(Store(tmp_path)), [Job("table", (TINY, "seeds=[0,1]"))])
    order = start_order(graph)
    assert sorted(order) == sorted(graph.nodes)
    where = {name: i for i, name in enumerate(order)}
    for name, node in graph.nodes.items():
        assert all(where[need] < where[name] for need in node.needs), name
    heavy = [n for n, node in graph.nodes.items()
             if node.stage == "stage2" and build_seconds(node) >= 60]
    evaluations = [n for n, node in graph.nodes.items() if node.stage == "evaluate"]
    names = {graph.nodes[n].cfg.trajectory.name for n in heavy}
    assert names == {"catalyst", "ill_centered"}, names  # both seeds' OPCETs with targets
    assert len(heavy) >= 4 and evaluations
    assert max(where[n] for n in heavy) < min(where[n] for n in evaluations)


def test_the_replayed_pool_gives_the_hand_makespans():
    from bench.bench_schedule import replay

    # a(1) -> b(10), and c(5), d(5) on their own, 2 workers. Planner-like order c, d, a, b: c and
    # d run 0-5, a 5-6, b 6-16. Longest path first (a, b, c, d): a 0-1 beside c 0-5, b 1-11,
    # d 5-10: 11 s, the chain's own length.
    needs = {"a": (), "b": ("a",), "c": (), "d": ()}
    seconds = {"a": 1.0, "b": 10.0, "c": 5.0, "d": 5.0}
    assert replay(needs, seconds, ["c", "d", "a", "b"], workers=2) == 16.0
    assert replay(needs, seconds, ["a", "b", "c", "d"], workers=2) == 11.0
    # A node that runs alone (Stage 1's sweep) waits for the pool to drain and holds it: order
    # c, a, b, d gives c 0-5, a 5-6, then b 6-16 beside d 6-11; without the rule a runs at once.
    assert replay(needs, seconds, ["c", "a", "b", "d"], workers=2, alone={"a"}) == 16.0
    assert replay(needs, seconds, ["c", "a", "b", "d"], workers=2) == 11.0


def test_the_local_pool_starts_nodes_in_that_order(monkeypatch):
    from concurrent.futures import ThreadPoolExecutor

    from catalyst_cli.launch import local
    from catalyst_cli.launch.task import Result

    started = []

    def run_node(node, root, env, *upstream, **kwargs):
        started.append(node.name)
        return Result(node.name, "done")

    # One worker, so the nodes start one at a time in the order the pool picks them.
    monkeypatch.setattr(local, "run_node", run_node)
    monkeypatch.setattr(local, "ProcessPoolExecutor",
                        lambda workers, mp_context=None: ThreadPoolExecutor(workers))
    graph = Graph()
    for name, stage, needs in (("ev", "evaluate", ()), ("co", "collect", ()), ("tr", "train", ()),
                               ("ev2", "evaluate", ("tr",))):
        graph.nodes[name] = SimpleNamespace(name=name, stage=stage, needs=needs, cfg=None)
    results = local._pool(graph, "unused", 1, 0, {}, lambda res: None)
    assert all(r.ok for r in results.values())
    # Bottom levels: tr 11 + 1 = 12, co 4, ev 1, ev2 1; the planner's order was ev, co, tr, ev2.
    assert started == ["tr", "co", "ev", "ev2"]
