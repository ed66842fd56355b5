"""Planning speed (issue 18's goals): planning the 10- and 20-seed reproductions, and a warm rerun.

Each planning figure is timed in a fresh process (cold caches, imports excluded): the graph
planner (catalyst_cli/launch: compose once per distinct group choice, value overrides applied
with Hydra's own function, sections validated once) against the old planner in the same run
(every distinct override set its own Hydra composition and validation, and the waves planner
that visits every artifact). The recorded figures before this change: planning 20 seeds 65 s,
10 seeds about 30 s, a warm paper-size rerun 7.4 s.

The warm rerun is ``catalyst reproduce experiment=tiny`` (one seed) over a store that holds
every artifact (built once into outputs/bench/planning-store, then reused): wall time of the
whole command, beside the old planner's work on the same store (plan every artifact, verify
every artifact's checksums).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STORE = Path(os.environ.get("CATALYST_OUTPUTS", ROOT / "outputs")).resolve() / "bench" / \
    "planning-store"
WARM = ("experiment=tiny",)

_PLAN = """
import importlib, json, sys, time
from unittest import mock
compose = importlib.import_module("catalyst_cli.config.compose")  # the package exports a
schema = importlib.import_module("catalyst_cli.config.schema")    # function of that name
from catalyst_cli.stages.base import Job
from catalyst_cli.stages.runner import Runner
from catalyst_cli.store import Store
old = sys.argv[1] == "old"
overrides, root = tuple(json.loads(sys.argv[2])), sys.argv[3]
runner = Runner(Store(root))
target = Job("table", overrides)
if old:  # one Hydra composition and validation per distinct override set, as before
    with mock.patch.object(compose, "_is_value_override", lambda o: False), \\
            mock.patch.object(schema, "_check_plain", schema._check_plain.__wrapped__):
        from catalyst_cli.stages.reproduce import plan
        start = time.perf_counter()
        waves = plan(runner, target)
        bad = [k for s, jobs in waves.items() for k in jobs if runner.store.status(s, k) != "ok"]
        n = sum(len(j) for j in waves.values())
else:
    from catalyst_cli.launch import plan
    start = time.perf_counter()
    graph = plan(runner, [target])
    n = len(graph.nodes) + len(graph.present)
print(json.dumps({"seconds": time.perf_counter() - start, "artifacts": n}))
"""


def _plan(kind: str, overrides: tuple[str, ...], root: Path) -> dict:
    res = subprocess.run([sys.executable, "-c", _PLAN, kind, json.dumps(list(overrides)),
                          str(root)], capture_output=True, text=True, check=True, cwd=ROOT)
    return json.loads(res.stdout.strip().splitlines()[-1])


def _catalyst(*args: str) -> float:
    env = {**os.environ, "CATALYST_OUTPUTS": str(STORE)}
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "catalyst_cli", *args], env=env, check=True,
                   capture_output=True, cwd=ROOT)
    return time.perf_counter() - start


def run() -> list[dict]:
    rows = []
    empty = STORE.parent / "planning-empty"
    for n_seeds, old_figure in ((10, "about 30 s recorded"), (20, "65 s recorded")):
        seeds = f"seeds=[{','.join(str(s) for s in range(n_seeds))}]"
        new = _plan("new", (seeds,), empty)
        if n_seeds == 10:  # the old planner once (20 seeds: against the recorded 65 s)
            old = _plan("old", (seeds,), empty)
            ref = f"plan_{n_seeds}_seeds_old_planner"
            rows.append({"name": ref, "value": old["seconds"], "unit": "s", "reference": None,
                         "ratio": None, "note": f"{old['artifacts']} artifacts; {old_figure}"})
        else:
            old, ref = {"seconds": 65.0}, "65 s recorded (old planner, 20 seeds)"
        rows.append({"name": f"plan_{n_seeds}_seeds", "value": new["seconds"], "unit": "s",
                     "reference": ref, "ratio": new["seconds"] / old["seconds"],
                     "note": f"{new['artifacts']} artifacts; goal <= 5 s at 10 seeds"})
    if not (STORE / "table").is_dir():  # once: every artifact of the warm case
        _catalyst("reproduce", *WARM, "--quiet")
    warm = min(_catalyst("reproduce", *WARM, "--quiet") for _ in range(2))
    old = _plan("old", WARM, STORE)
    rows.append({"name": "warm_rerun_tiny_old_planning", "value": old["seconds"],
                 "unit": "s", "reference": None, "ratio": None,
                 "note": f"plan + verify {old['artifacts']} artifacts only (no process start)"})
    new = _plan("new", WARM, STORE)
    rows.append({"name": "warm_rerun_tiny_planning", "value": new["seconds"], "unit": "s",
                 "reference": "warm_rerun_tiny_old_planning",
                 "ratio": new["seconds"] / old["seconds"],
                 "note": "the graph planner's part of the rerun, same measure as the reference"})
    rows.append({"name": "warm_rerun_tiny", "value": warm, "unit": "s",
                 "reference": "warm_rerun_tiny_old_planning",
                 "ratio": warm / old["seconds"],
                 "note": "whole `catalyst reproduce` process, all cache hits; paper-size 3 seeds was "
                         "7.4 s recorded, goal <= 3 s"})
    return rows


if __name__ == "__main__":
    for row in run():
        print(row)
