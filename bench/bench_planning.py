"""Planning speed (the speed goals): planning the 10-seed reproduction, and a warm rerun.

Every figure is one fresh ``catalyst`` process, timed from outside: wall time, and the CPU time
(user + system) the process used, so interpreter start and imports are included. The reference
of each is the same command with the plan cache off (``CATALYST_PLAN_CACHE=off``: every key
computed from a fresh Hydra composition, as before the cache), in the same run.

- Planning: ``catalyst status experiment=paper 'seeds=[0..9]'`` over an empty store (planning
  builds nothing, so the paper's sizes cost nothing): with the cache off, with an empty cache
  (the first planning, which fills it) and with the filled cache.
- Warm rerun: ``catalyst reproduce experiment=tiny 'seeds=[0,1]'`` over a store that holds every
  artifact (<outputs>/bench/planning-store; one untimed run first builds what it lacks). Tiny sizes give the
  paper's graph shape; two seeds, not three: tiny's seed 2 diverged in evaluation (the CATALYST
  PPLM in Case 2) before commit 5bb6351, and the row stays comparable with the earlier runs.
- The floor: ``import catalyst_cli.commands`` alone, which every command pays.
"""

from __future__ import annotations

import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUTPUTS = Path(os.environ.get("CATALYST_OUTPUTS", ROOT / "outputs")).resolve()
STORE = OUTPUTS / "bench" / "planning-store"
EMPTY = OUTPUTS / "bench" / "planning-empty"
WARM = ("experiment=tiny", "seeds=[0,1]")
TEN = ("experiment=paper", f"seeds=[{','.join(map(str, range(10)))}]")
GOAL_PLAN_S, GOAL_WARM_S = 5.0, 3.0


def timed(args: list[str], store: Path, cache: bool = True) -> tuple[float, float]:
    """(wall s, CPU s) of one fresh process ``python args`` with the store at ``store``."""
    env = {**os.environ, "CATALYST_OUTPUTS": str(store)}
    if not cache:
        env["CATALYST_PLAN_CACHE"] = "off"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, *args], env=env, check=True, capture_output=True, cwd=ROOT)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _cli(*args: str) -> list[str]:
    return ["-m", "catalyst_cli", *args]


def _row(name, wall, cpu, reference=None, ref_wall=None, note=""):
    return {"name": name, "value": wall, "unit": "s", "reference": reference,
            "ratio": None if ref_wall is None else wall / ref_wall,
            "note": f"CPU {cpu:.2f} s; {note}" if note else f"CPU {cpu:.2f} s"}


def run() -> list[dict]:
    load = os.getloadavg()[0]
    rows = []
    wall, cpu = timed(["-c", "import catalyst_cli.commands"], EMPTY)
    rows.append(_row("import_floor", wall, cpu, note="`import catalyst_cli.commands` alone"))

    shutil.rmtree(EMPTY, ignore_errors=True)
    EMPTY.mkdir(parents=True)
    status = _cli("status", *TEN)
    off = timed(status, EMPTY, cache=False)
    rows.append(_row("plan_10_seeds_cache_off", *off, note="catalyst status, experiment=paper, "
                     "seeds 0-9, empty store, plan cache off"))
    cold = timed(status, EMPTY)
    rows.append(_row("plan_10_seeds_first", *cold, "plan_10_seeds_cache_off", off[0],
                     "the first planning: empty plan cache, which it fills"))
    warm = timed(status, EMPTY)
    rows.append(_row("plan_10_seeds", *warm, "plan_10_seeds_cache_off", off[0],
                     f"plan cache filled; goal <= {GOAL_PLAN_S:g} s"))

    reproduce = _cli("reproduce", *WARM, "--quiet")
    timed(reproduce, STORE)  # builds what the store lacks (all, after a key change); fills the cache
    off = timed(reproduce, STORE, cache=False)
    rows.append(_row("warm_rerun_cache_off", *off, note="catalyst reproduce experiment=tiny "
                     "seeds=[0,1], every artifact cached, plan cache off"))
    warm = timed(reproduce, STORE)
    rows.append(_row("warm_rerun", *warm, "warm_rerun_cache_off", off[0],
                     f"the same with the plan cache filled; goal <= {GOAL_WARM_S:g} s (tiny: "
                     f"the paper's graph shape at 2 seeds)"))
    for row in rows:
        row["note"] += f"; load average {load:.1f} at the start"
    return rows


if __name__ == "__main__":
    for row in run():
        print(row)
