"""Kill and concurrency machinery of the reliability tests: start real `catalyst` processes,
SIGKILL them at random points, start several at once with a probe that logs every publication,
and check the store against a reference after each.
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import time
from collections import Counter
from pathlib import Path

from reliability_tools import (artifact_dirs, audit, command, copy_store, env_for, in_process,
                               key_of, kill_group, run_cli, source_note, temporaries,
                               wait_group_gone)

from catalyst_cli.config import expand_sweep
from catalyst_cli.pipeline.base import Job
from catalyst_cli.reproduce import plan
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.store import Store
from catalyst_cli.store.files import read_json


# -- kills ---------------------------------------------------------------------------------------
def _points(args) -> tuple[str, list[list[str]]]:
    stage, rest = args[0], [a for a in args[1:] if not a.startswith("-")]
    return stage, (expand_sweep(rest) if "-m" in args else [rest])


def targets(args) -> list[tuple[str, str]]:
    """The artifacts the command itself prints (one per sweep point)."""
    stage, points = _points(args)
    return [(stage, key_of(stage, *p)) for p in points]


def chain(args) -> set[tuple[str, str]]:
    """Every artifact the command needs, upstream included."""
    stage, points = _points(args)
    if stage == "reproduce":
        stage = "table"
    runner = Runner(Store(Path("/nonexistent")))
    out = set()
    for p in points:
        waves = plan(runner, Job(stage, tuple(p)))
        out |= {(s, k) for s, jobs in waves.items() for k in jobs}
    return out


def walls(root: Path, keys) -> dict[tuple[str, str], float]:
    return {(s, k): float(read_json(root / s / k / "meta.json")["wall_s"]) for s, k in keys}


def _kill_once(root: Path, args, remove, wall, rng, mode: str, log) -> tuple[bool, list[str]]:
    """Start `catalyst ARGS` and SIGKILL its process group at a random point: ``mode`` "anytime"
    (from the start to the end of an uninterrupted run), "build" (while a removed artifact is
    being built) or a stage name (while an artifact of that stage is being built). Returns
    (killed, the stages whose temporary build folders existed at the kill)."""
    stages = sorted({s for s, _ in remove}) if mode in ("build", "anytime") else [mode]
    old = set(temporaries(root))  # left by earlier kills
    proc = subprocess.Popen(command(*args), env=env_for(root), stdout=log, stderr=log,
                            start_new_session=True)
    start = time.monotonic()
    try:
        if mode != "anytime":  # wait for the build to start, then a random part of its time
            seen = None
            while seen is None and proc.poll() is None and time.monotonic() - start < 120:
                seen = next((s for s in stages
                             if set((root / s).glob(".tmp-*")) - old), None)
                time.sleep(0.005)
            # a kill aimed at a stage falls inside its build; "build" may also fall just after
            share = 0.9 if mode != "build" else 1.2
            budget = share * max([w for (s, _), w in wall.items() if s == seen] or [0.5])
            deadline = time.monotonic() + rng.uniform(0, budget)
        else:
            deadline = start + rng.uniform(0, 2.0 + 1.5 * sum(wall.values()))
        while proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        killed = proc.poll() is None
        new = set(temporaries(root)) - old if killed else set()
        inside = sorted({p.parent.name if p.parent != root else "report" for p in new})
        if killed:
            os.killpg(proc.pid, signal.SIGKILL)
    finally:
        kill_group(proc)
        proc.wait(timeout=30)
    assert wait_group_gone(proc.pid), "a killed run left processes behind"
    return killed, inside


def kill_campaign(ref: Path, root: Path, args, modes, seed: int, figures, test: str,
                  remove=None) -> None:
    """Kill `catalyst ARGS` once per entry of ``modes`` (see _kill_once), resuming each time,
    then let it finish; check the store after every kill, at the end, and after `catalyst gc`.
    ``remove``: the artifacts taken out of the reference copy (default: the command's own)."""
    remove = sorted(remove if remove is not None else targets(args))
    copy_store(ref, root, skip=remove)
    wall = walls(ref, remove)
    rng = random.Random(seed)
    stats = Counter()
    problems = []
    with open(root.parent / f"kills-{seed}.log", "ab") as log:
        for mode in modes:
            killed, inside = _kill_once(root, args, remove, wall, rng, mode, log)
            stats["kill_points"] += killed
            stats["in_build"] += bool(inside)
            stats.update(f"in_build_{s}" for s in inside)
            stats["finished_first"] += not killed
            found = audit(root, ref)
            stats["damaged"] += len(found.damaged)
            stats["wrong"] += len(found.wrong)
            stats["compared"] += found.compared
            problems += found.damaged + found.wrong
            present = set(artifact_dirs(root))
            if all(tuple(k) in present for k in remove):  # finished: start over
                for s, k in remove:
                    shutil.rmtree(root / s / k)
    final = run_cli(args, root, timeout=300)
    found = audit(root, ref, expect=remove)
    stats["lost"] += len(found.missing) + (final.returncode != 0)
    stats["damaged"] += len(found.damaged)
    stats["wrong"] += len(found.wrong)
    stats["compared"] += found.compared
    leftovers = temporaries(root)
    code, out, err = in_process(["gc"], root)
    after_gc = temporaries(root)
    found_after = audit(root, ref, expect=remove)
    stats["lost"] += len(found_after.missing)
    stats["leftovers_removed"] += len(leftovers) - len(after_gc)
    stats["leftovers_after_gc"] += len(after_gc)
    figures.add("kill", test, commands=1, **stats)
    assert final.returncode == 0, f"{final.stderr}{source_note()}"
    assert not problems, f"{problems}{source_note()}"
    assert found.missing == [] and found.bad == 0, f"{found}{source_note()}"
    assert code == 0 and after_gc == [], (err, after_gc)
    assert found_after.missing == [] and found_after.bad == 0, f"{found_after}{source_note()}"


# -- concurrency ---------------------------------------------------------------------------------
PROBE = '''
import os
_log = os.environ.get("CATALYST_TEST_BUILD_LOG")
if _log:
    from catalyst_cli.store import artifacts as _artifacts
    _publish = _artifacts.Store._publish

    def _write(line):
        fd = os.open(_log, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        try:
            os.write(fd, line.encode())
        finally:
            os.close(fd)

    def _logged(self, stage, key, make):
        _write(f"begin {stage} {key} {os.getpid()}\\n")
        meta = _publish(self, stage, key, make)
        _write(f"end {stage} {key} {os.getpid()}\\n")
        return meta

    _artifacts.Store._publish = _logged
'''


def run_together(commands, root: Path, tmp: Path, timeout: float = 240):
    """Start every command at once (with the publication probe); wait for all, bounded."""
    probe = tmp / "probe"
    probe.mkdir(exist_ok=True)
    (probe / "sitecustomize.py").write_text(PROBE)
    log = tmp / "builds.log"
    env = env_for(root, CATALYST_TEST_BUILD_LOG=str(log),
                  PYTHONPATH=os.pathsep.join([str(probe), os.environ.get("PYTHONPATH", "")]))
    procs = [subprocess.Popen(command(*c), env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, start_new_session=True)
             for c in commands]
    results, deadline = [], time.monotonic() + timeout
    try:
        for p in procs:
            try:
                out, err = p.communicate(timeout=max(1.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                raise AssertionError(f"deadlock or hang: {p.args} still running after "
                                     f"{timeout} s") from None
            results.append(subprocess.CompletedProcess(p.args, p.returncode, out, err))
    finally:
        for p in procs:
            kill_group(p)
    lines = log.read_text().split("\n") if log.exists() else []
    begins = Counter(tuple(x.split()[1:3]) for x in lines if x.startswith("begin"))
    ends = Counter(tuple(x.split()[1:3]) for x in lines if x.startswith("end"))
    return results, begins, ends


def concurrency_check(ref: Path, commands, root: Path, tmp: Path, figures, test: str,
                      keep=("stage1",)):
    needed = set().union(*(chain(c) for c in commands))
    present = {k for k in needed if k[0] in keep}
    copy_store(ref, root, skip=[k for k in artifact_dirs(ref) if k not in present])
    start = time.monotonic()
    results, begins, ends = run_together(commands, root, tmp)
    wall = time.monotonic() - start
    found = audit(root, ref, expect=sorted(needed))
    twice = {k: n for k, n in begins.items() if n != 1}
    figures.add("concurrency", test, scenarios=1, processes=len(commands),
                keys=len(needed - present), built_more_than_once=len(twice),
                failed_processes=sum(r.returncode != 0 for r in results),
                damaged=len(found.damaged), wrong=len(found.wrong), lost=len(found.missing),
                compared=found.compared, wall_s=round(wall, 2))
    assert all(r.returncode == 0 for r in results), \
        f"{[r.stderr for r in results]}{source_note()}"
    assert twice == {}, twice
    assert set(begins) == needed - present and ends == begins, source_note()
    assert found.bad == 0 and found.missing == [], f"{found}{source_note()}"
    return results
