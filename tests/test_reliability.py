"""Reliability: what researchers do to a running pipeline, against real `catalyst` processes.

- Kills: SIGKILL at random points during a build of every stage and of a sweep; afterwards no
  folder where an artifact would sit is damaged or differs from an uninterrupted run, the rerun
  gives exactly the reference artifacts, and `catalyst gc` removes every leftover.
- Concurrency: two and four processes on the same command, and overlapping sweeps, build each
  key exactly once (a probe logs every publication) and all finish, with bounded waits.
- Corruption: truncating, overwriting or deleting any payload or meta.json file is named in one
  warning by the next command that needs the artifact, which rebuilds it bit for bit.
- Bad input: overrides, robot files and hand-edited payloads give exit 2, one `error:` line naming
  the problem, and nothing written.

Every test adds what it tried and what went wrong to the session's figures (conftest.py).
References are uninterrupted runs built once per session: the tiny reproduction
(`tiny_reference`) and the cheap chain (`cheap_chain`); payloads must equal theirs (timing
fields excepted, see reliability_tools.fingerprint). The machinery is in reliability_runs.py,
the bad-input table in reliability_cases.py.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections import Counter
from pathlib import Path

import pytest

from reliability_cases import (HAND_EDITS, OVERRIDES, ROBOT, ROBOT_CASES, ROBOT_EDITS,
                               apply_edit, params, robot_files)
from reliability_runs import chain, concurrency_check, kill_campaign, targets
from reliability_tools import (CHEAP, DAMAGES, STAGES, TINY, artifact_dirs, audit, command,
                               copy_store, damage, env_for, error_lines, in_process, key_of,
                               kill_group, last_line, run_cli, source_note, store_state,
                               temporaries, wait_group_gone)

from catalyst_cli.store import Store
from catalyst_cli.store.files import read_json

# name -> (command, reference store: "tiny" = the session's tiny reproduction, "cheap" = CHEAP)
KILL_COMMANDS = {
    "stage1": (("stage1", *CHEAP), "cheap"),
    "stage2": (("stage2", *CHEAP), "cheap"),
    "collect": (("collect", TINY), "tiny"),
    "train": (("train", TINY), "tiny"),
    "evaluate": (("evaluate", TINY), "tiny"),
    "table": (("table", *CHEAP), "cheap"),
    "multirun": (("collect", "-m", TINY, "trajectory=cubic,chirp"), "tiny"),
}
SOAK_COMMANDS = {**KILL_COMMANDS, "stage1-tiny": (("stage1", TINY), "tiny"),
                 "stage2-opcet": (("stage2", TINY), "tiny"), "table-tiny": (("table", TINY), "tiny"),
                 "sweep-opcet": (("stage2", "-m", TINY, "trajectory=catalyst,spread"), "tiny")}
SOAK_KILLS = 8  # per command in the slow soak


# -- kills ---------------------------------------------------------------------------------------
@pytest.fixture
def reference(request, tiny_reference):
    def get(which: str) -> Path:
        return tiny_reference.root if which == "tiny" else request.getfixturevalue(
            "cheap_reference")[0]
    return get


def test_kill_in_every_stage_of_a_chain_then_resume(reference, tmp_path, figures, request):
    """`catalyst table` on an empty store, killed once while each stage in turn is building
    (stage1, stage2, collect, train, evaluate, table), resuming after each kill."""
    args = ("table", *CHEAP)
    kill_campaign(reference("cheap"), tmp_path / "out", args, STAGES, seed=11, figures=figures,
                  test=request.node.name, remove=sorted(chain(args)))


def test_kill_a_parallel_sweep_then_resume(reference, tmp_path, figures, request):
    args, which = KILL_COMMANDS["multirun"]
    kill_campaign(reference(which), tmp_path / "out", args, ["build"], seed=12,
                  figures=figures, test=request.node.name)


INTERRUPTED = ["error: interrupted; no artifact had finished; anything still building was "
               "discarded"]


def test_ctrl_c_during_a_build_cleans_up_and_says_so(tmp_path, figures, request):
    """SIGINT to the process group (what Ctrl-C in a terminal sends): exit 130, one error line,
    and the interrupted build's temporary folder is gone without `catalyst gc`."""
    root = tmp_path / "out"
    args = ("stage1", *CHEAP)
    # SIGINT at its default in the child, even if this suite runs where it is ignored (a
    # background job of a non-interactive shell), which the child would inherit
    proc = subprocess.Popen(command(*args), env=env_for(root), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 120
        while not any((root / "stage1").glob(".tmp-*")) and time.monotonic() < deadline:
            time.sleep(0.005)
        inside = proc.poll() is None and any((root / "stage1").glob(".tmp-*"))
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        kill_group(proc)
    clean = (proc.returncode == 130 and out == "" and temporaries(root) == []
             and err.strip().splitlines() == INTERRUPTED)
    figures.add("kill", request.node.name, interrupts=1, interrupts_clean=int(clean),
                in_build_interrupt=int(inside),
                damaged=sum(v != "ok" for v in store_state(root).values()),
                leftovers_after_interrupt=len(temporaries(root)))
    assert inside
    assert proc.returncode == 130 and out == ""
    assert err.strip().splitlines() == INTERRUPTED
    assert artifact_dirs(root) == [] and temporaries(root) == []


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SOAK_COMMANDS))
def test_soak_kill_many_points(name, reference, tmp_path, figures, request):
    args, which = SOAK_COMMANDS[name]
    modes = ["build", "anytime"] * (SOAK_KILLS // 2)
    kill_campaign(reference(which), tmp_path / "out", args, modes,
                  seed=1000 + sum(map(ord, name)), figures=figures, test=request.node.name)


@pytest.mark.slow
def test_soak_kill_whole_reproduction(tiny_reference, tmp_path, figures, request):
    args = ("reproduce", TINY)
    modes = [*STAGES, *["anytime"] * 6]
    kill_campaign(tiny_reference.root, tmp_path / "out", args, modes, seed=7, figures=figures,
                  test=request.node.name, remove=sorted(chain(args)))
    report = tmp_path / "out" / "report" / "latest"
    table = next(iter(targets(("table", TINY))))
    assert read_json(report / "meta.json")["key"] == table[1]


@pytest.mark.slow
def test_soak_kill_sweep_parent_only(tiny_reference, tmp_path, figures, request):
    """SIGKILL only the sweep's parent: its workers may finish and publish the point they hold
    (complete artifacts), but nothing half-written may appear; the rerun completes."""
    args = ("stage2", "-m", TINY, "trajectory=spread,ill_centered,chirp,cubic")
    remove = targets(args)
    root = copy_store(tiny_reference.root, tmp_path / "out", skip=remove)
    proc = subprocess.Popen(command(*args), env=env_for(root), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not any((root / "stage2").glob(".tmp-*")) and time.monotonic() < deadline:
            time.sleep(0.005)
        time.sleep(0.3)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        # workers finish the point they hold; give them the time of a build, then end them
        deadline = time.monotonic() + 60
        while any((root / "stage2").glob(".tmp-*")) and time.monotonic() < deadline:
            time.sleep(0.05)
        orphans_alive = wait_group_gone(proc.pid, timeout=0.5) is False
    finally:
        kill_group(proc)
    mid = audit(root, tiny_reference.root)
    final = run_cli(args, root, timeout=300)
    end = audit(root, tiny_reference.root, expect=remove)
    code, _, _ = in_process(["gc"], root)
    figures.add("kill", request.node.name, commands=1, kill_points=1, in_build=1,
                damaged=len(mid.damaged) + len(end.damaged), wrong=len(mid.wrong) + len(end.wrong),
                lost=len(end.missing) + (final.returncode != 0), compared=mid.compared + end.compared,
                orphans_alive=int(orphans_alive))
    assert mid.bad == 0 and end.bad == 0 and end.missing == [], f"{mid} {end}{source_note()}"
    assert final.returncode == 0 and code == 0 and temporaries(root) == []


# -- concurrency ---------------------------------------------------------------------------------
CONCURRENT = {
    "two-same-command": [("collect", TINY, "trajectory=cubic")] * 2,
    "four-same-command": [("evaluate", TINY, "trajectory=chirp")] * 4,
    # n_jobs=1: each sweep runs its points in turn, so the two sweeps meet on shared keys
    # without the cost of worker pools (the multirun kill test and the soak run pools)
    "overlapping-sweeps": [("collect", "-m", TINY, "n_jobs=1", "trajectory=cubic,chirp"),
                           ("train", "-m", TINY, "n_jobs=1", "trajectory=chirp,cubic")],
}
SOAK_CONCURRENT = {
    "overlapping-parallel-sweeps": [("collect", "-m", TINY, "trajectory=cubic,chirp,spread"),
                                    ("train", "-m", TINY, "trajectory=spread,chirp,cubic")],
    "four-same-sweep": [("evaluate", "-m", TINY, "trajectory=cubic,chirp")] * 4,
}


@pytest.mark.parametrize("name", list(CONCURRENT))
def test_concurrent_runs_build_each_key_once(name, tiny_reference, tmp_path, figures, request):
    commands = CONCURRENT[name]
    results = concurrency_check(tiny_reference.root, commands, tmp_path / "out", tmp_path,
                                figures, request.node.name)
    if "-m" not in commands[0]:
        states = Counter(last_line(r.stdout)["state"] for r in results)
        keys = {last_line(r.stdout)["key"] for r in results}
        assert states == {"built": 1, "cached": len(commands) - 1} and len(keys) == 1


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SOAK_CONCURRENT))
def test_soak_concurrent_sweeps(name, tiny_reference, tmp_path, figures, request):
    concurrency_check(tiny_reference.root, SOAK_CONCURRENT[name], tmp_path / "out", tmp_path,
                      figures, request.node.name)


@pytest.mark.slow
def test_soak_two_concurrent_reproductions(tiny_reference, tmp_path, figures, request):
    concurrency_check(tiny_reference.root, [("reproduce", TINY)] * 2, tmp_path / "out",
                      tmp_path, figures, request.node.name, keep=())


# -- corruption ----------------------------------------------------------------------------------
FILES = {  # payload files of each artifact of the CHEAP chain (checked against the artifacts)
    "stage1": ["aic.parquet", "psi.npz", "samples.parquet"],
    "stage2": ["trajectory.parquet"],
    "collect": ["dataset.parquet"],
    "train": ["model.npz"],
    "evaluate": ["metrics.parquet", "series.parquet"],
    "diagnose": ["along.parquet", "diagnostics.parquet"],
    "table": ["REPORT.md", "diagnostics.csv", "diagnostics_correlations.csv",
              "metrics_all.parquet", "pairs.csv", "per_joint.csv", "per_joint.md", "table1.csv",
              "table1.md", "table1.tex", "tables.md", "variance.csv", "verdicts.md"],
}
CONSUMER = {"stage1": "train", "stage2": "collect", "collect": "train", "train": "evaluate",
            "evaluate": "table", "diagnose": "table", "table": "table"}
ALL_CORRUPTIONS = [(s, f, d) for s in STAGES for f in [*FILES[s], "meta.json"] for d in DAMAGES]
DEFAULT_CORRUPTIONS = [(s, [*FILES[s], "meta.json"][(i + j) % (len(FILES[s]) + 1)], d)
                       for i, s in enumerate(STAGES) for j, d in enumerate(DAMAGES)]
SOAK_CORRUPTIONS = [c for c in ALL_CORRUPTIONS if c not in DEFAULT_CORRUPTIONS]


@pytest.fixture(scope="module")
def cheap_reference(cheap_chain):
    root = cheap_chain[0]
    keys = {s: key_of(s, *CHEAP) for s in STAGES}
    for s, k in keys.items():
        assert sorted(read_json(root / s / k / "meta.json")["files"]) == sorted(FILES[s]), s
    return root, keys


def _reason_ok(warning: str, name: str, kind: str) -> bool:
    if name != "meta.json":
        want = f"{name} is missing" if kind == "delete" else f"{name} fails its sha256 checksum"
        return want in warning
    if kind == "delete":
        return "meta.json is missing" in warning
    return any(w in warning for w in ("meta.json is unreadable", "meta.json lacks",
                                      "meta.json names", "fails its sha256", "is missing"))


def corruption_check(cheap_reference, stage, name, kind, tmp_path, figures, test):
    ref, keys = cheap_reference
    consumer = CONSUMER[stage]
    skip = [(consumer, keys[consumer])] if consumer != stage else []
    root = copy_store(ref, tmp_path / "out", skip=skip)
    damage(root / stage / keys[stage] / name, kind)
    assert Store(root).status(stage, keys[stage]) not in ("ok", "missing")
    code, out, err = in_process([consumer, *CHEAP], root)
    named = [w for w in err.splitlines()
             if w.startswith("warning:") and f"{stage}/{keys[stage]}" in w]
    detected = len(named) == 1 and _reason_ok(named[0], name, kind) and "rebuilding" in named[0]
    found = audit(root, ref, expect=[(s, keys[s]) for s in STAGES])
    figures.add("corruption", test, corruptions=1, detected=int(detected),
                rebuilt_identical=int(code == 0 and found.bad == 0 and not found.missing),
                wrong=found.bad + (0 if detected else 1), lost=len(found.missing),
                compared=found.compared)
    assert code == 0 and error_lines(err) == [], err
    assert detected, err
    assert found.bad == 0 and found.missing == [], f"{found}{source_note()}"


@pytest.mark.parametrize("stage,name,kind", DEFAULT_CORRUPTIONS)
def test_corrupted_artifact_is_named_and_rebuilt(stage, name, kind, cheap_reference, tmp_path,
                                                 figures, request):
    corruption_check(cheap_reference, stage, name, kind, tmp_path, figures, request.node.name)


@pytest.mark.slow
@pytest.mark.parametrize("stage,name,kind", SOAK_CORRUPTIONS)
def test_soak_every_corruption(stage, name, kind, cheap_reference, tmp_path, figures, request):
    corruption_check(cheap_reference, stage, name, kind, tmp_path, figures, request.node.name)


def test_damaged_artifact_is_never_served(cheap_reference, tmp_path):
    """`ls` and `show` report the damage instead of the artifact; `gc` removes it."""
    ref, keys = cheap_reference
    root = copy_store(ref, tmp_path / "out")
    damage(root / "collect" / keys["collect"] / "dataset.parquet", "overwrite")
    code, out, err = in_process(["ls", "collect"], root)
    assert code == 0 and "DAMAGED" in out and "fails its sha256 checksum" in out
    code, out, err = in_process(["show", keys["collect"], "--json"], root)
    assert code == 2 and len(error_lines(err)) == 1 and keys["collect"] in err and out == ""
    code, out, err = in_process(["gc"], root)
    assert code == 0 and keys["collect"] in out
    assert store_state(root) == {k: "ok" for k in artifact_dirs(root)}
    assert ("collect", keys["collect"]) not in artifact_dirs(root)


# -- bad input -----------------------------------------------------------------------------------
def refusal(code: int, err: str, fragment: str, root: Path, before: set) -> bool:
    lines = error_lines(err)
    return (code == 2 and len(lines) == 1 and fragment.lower() in lines[0].lower()
            and "Traceback" not in err and set(artifact_dirs(root)) == before
            and temporaries(root) == [])


def bad_input_check(args, fragment, root, before, figures, request):
    code, out, err = in_process(args, root)
    ok = refusal(code, err, fragment, root, before)
    known = request.node.get_closest_marker("xfail") is not None
    figures.add("bad_input", request.node.name, tried=1, refused_cleanly=int(ok),
                known_failures=int(known and not ok),
                accepted=int(code == 0), wrote=int(set(artifact_dirs(root)) != before))
    assert code == 2, (code, err)
    assert len(error_lines(err)) == 1 and "Traceback" not in err, err
    assert fragment.lower() in error_lines(err)[0].lower(), err
    assert set(artifact_dirs(root)) == before, sorted(set(artifact_dirs(root)) - before)
    assert temporaries(root) == []


@pytest.mark.parametrize("case_id,stage,overrides,fragment", params(OVERRIDES))
def test_bad_override_is_refused(case_id, stage, overrides, fragment, tmp_path, figures,
                                 request):
    bad_input_check([stage, TINY, *overrides], fragment, tmp_path / "out", set(), figures,
                    request)


@pytest.fixture(scope="module")
def broken_robots(tmp_path_factory):
    folder = tmp_path_factory.mktemp("robots")
    robot_files(folder)
    return folder


@pytest.mark.parametrize("case_id,stage,overrides,fragment", params(ROBOT_CASES))
def test_bad_robot_file_is_refused(case_id, stage, overrides, fragment, broken_robots, tmp_path,
                                   figures, request):
    overrides = [o.format(dir=broken_robots) for o in overrides]
    bad_input_check([stage, TINY, *overrides], fragment, tmp_path / "out", set(), figures,
                    request)


@pytest.mark.parametrize("case_id,stage,overrides,name,kind,edit,consumer,consumer_overrides,"
                         "fragment", params(HAND_EDITS))
def test_hand_edited_payload_is_refused(case_id, stage, overrides, name, kind, edit, consumer,
                                        consumer_overrides, fragment, tiny_reference, tmp_path,
                                        figures, request):
    """A payload changed with its checksum rewritten passes the store; the stage reading it
    must refuse it (exit 2) and write nothing."""
    consumer_key = key_of(consumer, TINY, *consumer_overrides)
    needed = chain((consumer, TINY, *consumer_overrides)) - {(consumer, consumer_key)}
    root = copy_store(tiny_reference.root, tmp_path / "out",
                      skip=set(artifact_dirs(tiny_reference.root)) - needed)
    folder = root / stage / key_of(stage, TINY, *overrides)
    apply_edit(folder, name, kind, edit)
    before = set(artifact_dirs(root))
    bad_input_check([consumer, TINY, *consumer_overrides], fragment, root, before, figures,
                    request)


@pytest.mark.parametrize("stage,trajectory,reads_urdf", ROBOT_EDITS)
def test_editing_the_robot_file_changes_every_key_that_reads_it(stage, trajectory, reads_urdf,
                                                                tmp_path):
    """A hand edit of the URDF must give a new key to every artifact whose build reads it
    (directly or through an input), and leave the others cached."""
    edited = tmp_path / "robot.urdf"
    edited.write_text((ROBOT / "robot.urdf").read_text() + "<!-- edited -->\n")
    before = key_of(stage, TINY, f"trajectory={trajectory}")
    after = key_of(stage, TINY, f"trajectory={trajectory}", f"robot.urdf={edited}")
    assert (before != after) == reads_urdf


@pytest.mark.parametrize("args,fragment", [
    (("stage1", TINY, "stage1.c_min=5", "stage1.c_max=2"), "c_min must not exceed c_max"),
    (("collect", TINY, "robot.mjcf=/nonexistent/robot.xml"), "no such file"),
    (("stage2", TINY, "trajectory=cubic", "robot.qd_max=[0.01,0.01,0.01]"), "qd limit"),
], ids=["c-min-above-c-max", "missing-robot-file", "rate-limit-too-small"])
def test_bad_input_in_a_real_process(args, fragment, tmp_path, figures, request):
    """The same refusals from a real process: exit 2 and stderr is exactly one line."""
    root = tmp_path / "out"
    proc = run_cli(args, root, timeout=60)
    ok = (proc.returncode == 2 and proc.stderr.strip().splitlines() == error_lines(proc.stderr)
          and len(error_lines(proc.stderr)) == 1 and not artifact_dirs(root))
    figures.add("bad_input", request.node.name, tried=1, refused_cleanly=int(ok),
                accepted=int(proc.returncode == 0), wrote=int(bool(artifact_dirs(root))))
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip().splitlines() == error_lines(proc.stderr)
    assert len(error_lines(proc.stderr)) == 1 and fragment in proc.stderr
    assert artifact_dirs(root) == [] and temporaries(root) == []
