"""launcher=local: the driver's own process (one worker) or a pool of ``n_jobs`` processes.

The pool is scheduled here, node by node as its upstream nodes finish, so a failing node does
not stop the ones beside it (a loky wave used to kill them). A worker that dies breaks the
whole pool: every node running in it is charged one retry and resubmitted to a fresh pool.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import signal
import threading
from collections import Counter
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Callable

from catalyst_cli.launch.graph import Graph
from catalyst_cli.launch.priority import start_rank
from catalyst_cli.launch.task import Result, UpstreamNotVisible, run_node

# Stages whose build runs its own joblib loop over n_jobs processes (Stage 1's sweep over C):
# such a node runs alone, in the driver's process, so the loop's processes do not oversubscribe
# the cores.
FAN_OUT = frozenset({"stage1"})


def must_wait(alone: bool, running_alone: list[bool], workers: int) -> bool:
    """Whether a ready node waits: every worker is busy, or it is a fan-out node and something
    runs, or a fan-out node runs (``running_alone``: one flag per running node)."""
    return len(running_alone) >= workers or (alone and bool(running_alone)) or any(running_alone)


def run_local(graph: Graph, root: str, n_jobs: int, retries: int, env: dict,
              on_result: Callable[[Result], None], quiet: bool) -> dict[str, Result]:
    if n_jobs == 1 or len(graph.nodes) == 1:
        return _in_process(graph, root, retries, env, on_result, quiet)
    return _pool(graph, root, min(n_jobs, len(graph.nodes)), retries, env, on_result)


def _in_process(graph, root, retries, env, on_result, quiet) -> dict[str, Result]:
    results: dict[str, Result] = {}
    for name, node in graph.nodes.items():
        for attempt in range(retries + 1):
            try:
                res = run_node(node, root, env, *[results[n] for n in node.needs], quiet=quiet,
                               single_thread=False)
                break
            except UpstreamNotVisible as exc:
                res = Result(name, "failed", error=f"{exc} (after {attempt + 1} attempts)")
        results[name] = res
        on_result(res)
    return results


def _pool(graph, root, workers, retries, env, on_result) -> dict[str, Result]:
    results: dict[str, Result] = {}
    rank = start_rank(graph)  # longest remaining path first; inputs before dependants
    waiting = list(rank)  # not yet submitted, in that order
    attempts: Counter[str] = Counter()
    running: dict = {}  # future -> node name
    pool = None
    try:
        while waiting or running:
            if pool is None:
                pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
            for name in list(waiting):
                node = graph.nodes[name]
                if not all(n in results for n in node.needs):
                    continue
                upstream = [results[n] for n in node.needs]
                if not all(u.ok for u in upstream):  # skipped without a process
                    waiting.remove(name)
                    results[name] = run_node(node, root, env, *upstream)
                    on_result(results[name])
                    continue
                alone = node.stage in FAN_OUT
                if must_wait(alone, [graph.nodes[r].stage in FAN_OUT for r in running.values()],
                             workers):
                    break  # wait: keep the order, so a fan-out node is not starved
                waiting.remove(name)
                if alone:
                    # A fan-out node runs in the driver's own process: its joblib loop gets the
                    # cores, and no pool worker is left holding loky processes it cannot join
                    # at exit (that deadlocked the pool's shutdown).
                    for attempt in range(retries + 1):
                        try:
                            res = run_node(node, root, env, *upstream, quiet=True,
                                           single_thread=False)
                            break
                        except UpstreamNotVisible as exc:
                            res = Result(name, "failed",
                                         error=f"{exc} (after {attempt + 1} attempts)")
                    results[name] = res
                    on_result(res)
                    break  # re-scan: its dependants may be ready now
                running[pool.submit(run_node, node, root, env, *upstream)] = name
            if not running:
                continue
            done = _first_done(running)
            broken = False
            for future in done:
                name = running.pop(future)
                try:
                    with _signals_held():
                        res = future.result()
                except (UpstreamNotVisible, BrokenProcessPool) as exc:
                    broken |= isinstance(exc, BrokenProcessPool)
                    attempts[name] += 1
                    if attempts[name] <= retries:
                        waiting.insert(0, name)
                        continue
                    why = "its worker died" if isinstance(exc, BrokenProcessPool) else str(exc)
                    res = Result(name, "failed", error=f"{why} (after {retries} retries)")
                results[name] = res
                on_result(res)
            if broken:  # the pool is unusable: the nodes still running go back in the queue
                for name in list(running.values()):
                    attempts[name] += 1
                    waiting.insert(0, name)
                running.clear()
                pool.shutdown(wait=False, cancel_futures=True)
                pool = None
                waiting.sort(key=rank.__getitem__)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    return results


_HELD = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def _signals_held():
    """Ctrl-C and SIGTERM held off (acted on when leaving) while concurrent.futures holds a
    future's lock: a KeyboardInterrupt raised between that lock's acquire and its release
    leaves it held, and the pool's shutdown, which cancels every future, then waits for ever.
    Python runs signal handlers in the main thread only, so a recording handler there is enough
    (a signal mask would not be: another thread takes the signal and the main thread raises)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    old = {sig: signal.signal(sig, lambda signum, frame: caught.append(signum)) for sig in _HELD}
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        for sig in dict.fromkeys(caught):  # as if it came now, to the handler it was meant for
            handler = old[sig]
            if callable(handler):
                handler(sig, None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(sig)


def _first_done(running) -> set:
    """wait(FIRST_COMPLETED), in slices of 0.2 s with the signals held, so that Ctrl-C is still
    answered within 0.2 s but never lands inside the futures' locks."""
    while True:
        with _signals_held():
            done, _ = wait(running, timeout=0.2, return_when=FIRST_COMPLETED)
        if done:
            return done
