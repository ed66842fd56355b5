"""The launcher's start order, replayed: makespan of a store's measured builds under two orders.

A built store records each artifact's build time (meta.json ``wall_s``). This plans the same
command's graph as if the store were empty (the keys are the same), gives every node its measured
time, and replays the local pool's rules on ``n_jobs`` workers (a ready node starts when a worker
is free, in the order given; Stage 1's sweep runs alone and holds every worker) under the start
order the launcher uses (launch/priority.py, longest remaining path first) and under the
planner's order, which the pool used before. The ratio of the two makespans is the row; the
sum of the build times over the workers is the floor beside it.

`make bench` replays the tiny 2-seed store bench_planning builds (the paper's graph shape). Any
store can be replayed: ``python -m bench.bench_schedule STORE [overrides ...]``, e.g. the store of
a timed cold reproduction with ``'seeds=[0,1,2]'``.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

from catalyst_cli.errors import CatalystError
from catalyst_cli.launch import plan
from catalyst_cli.launch.local import FAN_OUT, must_wait
from catalyst_cli.launch.priority import start_order


def replay(needs: dict[str, tuple[str, ...]], seconds: dict[str, float], order: list[str],
           workers: int, alone=frozenset()) -> float:
    """Makespan of the local pool's list scheduling of ``order`` with the given build times (the
    pool's own admission rule, `must_wait`)."""
    done_at: dict[str, float] = {}
    running: dict[str, float] = {}  # name -> end time
    waiting, now = list(order), 0.0
    while waiting or running:
        for name in list(waiting):
            if not all(n in done_at and done_at[n] <= now for n in needs[name]):
                continue
            if must_wait(name in alone, [r in alone for r in running], workers):
                break
            waiting.remove(name)
            running[name] = now + seconds[name]
        if not running:
            raise ValueError("a node waits on an input that is never built")
        first = min(running, key=running.get)
        now = running.pop(first)
        done_at[first] = now
    return now


def measured(store: Path, overrides: tuple[str, ...]):
    """(graph, seconds by node name) for the command's graph, timed from ``store``'s builds."""
    from catalyst_cli.reproduce import target_job
    from catalyst_cli.pipeline.runner import Runner
    from catalyst_cli.store import Store

    with tempfile.TemporaryDirectory() as empty:
        graph = plan(Runner(Store(Path(empty))), [target_job(overrides)])
    seconds = {}
    for name, node in graph.nodes.items():
        meta = Path(store) / node.stage / node.key / "meta.json"
        if not meta.exists():
            raise FileNotFoundError(f"{meta}: not built in {store}")
        seconds[name] = float(json.loads(meta.read_text())["wall_s"])
    return graph, seconds


def makespan(graph, seconds: dict[str, float], workers: int, order=None) -> tuple[float, float]:
    """(makespan, floor) of ``graph`` with these build times on ``workers``: the local pool's
    replay in ``order`` (default: the launcher's, longest remaining path first), and the sum of
    the build times with Stage 1's sweep whole and the rest spread evenly."""
    needs = {n: node.needs for n, node in graph.nodes.items()}
    alone = frozenset(n for n, node in graph.nodes.items() if node.stage in FAN_OUT)
    fan = sum(seconds[n] for n in alone)
    floor = fan + (sum(seconds.values()) - fan) / workers
    order = start_order(graph) if order is None else order
    return replay(needs, seconds, order, workers, alone), floor


def compare(graph, seconds: dict[str, float], workers: int) -> dict:
    priority, floor = makespan(graph, seconds, workers)
    planner, _ = makespan(graph, seconds, workers, list(graph.nodes))
    return {"priority_s": priority, "planner_s": planner, "floor_s": floor,
            "nodes": len(graph.nodes), "workers": workers}


def run() -> list[dict]:
    from bench import bench_planning

    store = bench_planning.STORE  # bench_planning's warm rerun has built it; a rerun is cache hits
    bench_planning.timed(["-m", "catalyst_cli", "reproduce", *bench_planning.WARM], store)
    r = compare(*measured(store, bench_planning.WARM), workers=2)
    note = (f"replayed: {r['nodes']} builds of the tiny 2-seed store on 2 workers; the floor "
            f"(Stage 1 alone, the rest spread evenly) is {r['floor_s']:.1f} s")
    return [{"name": "schedule_priority_makespan", "value": r["priority_s"], "unit": "s",
             "reference": "schedule_planner_makespan", "ratio": r["priority_s"] / r["planner_s"],
             "note": note},
            {"name": "schedule_planner_makespan", "value": r["planner_s"], "unit": "s",
             "reference": None, "ratio": None, "note": "the planner's order (the pool's before)"}]


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit("usage: python -m bench.bench_schedule STORE [overrides ...]")
    store, *overrides = sys.argv[1:]
    try:
        print(json.dumps(compare(*measured(Path(store), tuple(overrides)), workers=2), indent=1))
    except FileNotFoundError as exc:
        sys.exit(f"error: {exc} (replay the command that built the store, with its overrides)")
    except CatalystError as exc:  # a wrong override: the CLI's own one-line message
        sys.exit(f"error: {exc}")
