"""The CLI explains itself: the plan line counts what a run really builds, reuses and leaves
alone; the progress log is complete when another process builds some of the artifacts or when
Ctrl-C reaches the driver alone; every option's help reads right; config mistakes get the
project's words and the forms that work; README says what the Makefile says.

Real `catalyst` processes where timing matters (slow), `cli.main` in this process elsewhere.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
from pathlib import Path

import pytest

from reliability_tools import (CHEAP, TINY, artifact_dirs, command, copy_store, env_for,
                               error_lines, in_process, key_of, kill_group,
                               signal_while_building)

from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.store import Store

PROJECT = Path(__file__).resolve().parents[1]
PLAN = re.compile(r"^plan: (?P<total>\d+) (?P<noun>artifacts?): (?P<build>\d+) to build"
                  r"(?: \((?P<stages>[^)]*)\))?, (?P<cached>\d+) cached, (?P<pruned>\d+) not "
                  r"needed(?P<why> \(upstream of cached ones\))?; launcher=\w+ \[\d+\.\d+s\]$")
# a line per artifact: built here, or by another process while this one waited
ARTIFACT = re.compile(r"^\[(?P<done>\d+)/(?P<total>\d+)\] (?P<stage>[a-z0-9]+) "
                      r"(?P<key>[0-9a-f]{16})(?: [^:]+)?: (?P<how>built in \d+\.\d+s|built by "
                      r"another process(?: \(waited \d+\.\d+s\))?), (?P<left>\d+) left$")


def _plan_line(err: str) -> re.Match:
    lines = [line for line in err.splitlines() if line.startswith("plan:")]
    assert len(lines) == 1, err
    match = PLAN.match(lines[0])
    assert match, lines[0]
    return match


def _chain_keys(stage: str, *overrides: str) -> set[tuple[str, str]]:
    """Every artifact ``catalyst STAGE OVERRIDES`` rests on: the oracle, from the full graph."""
    from catalyst_cli.reproduce import plan

    waves = plan(Runner(Store(Path("/nonexistent"))), Job(stage, overrides))
    return {(s, k) for s, wave in waves.items() for k in wave}


# -- the plan line ----------------------------------------------------------------------------
def test_plan_line_counts_built_cached_and_not_needed(cheap_chain, tmp_path):
    """A sweep plans through the launcher's graph, which stops at a cached artifact: the line
    still counts the whole chain, saying which part is not needed."""
    chain = _chain_keys("table", *CHEAP)
    table = ("table", key_of("table", *CHEAP))
    inputs = {(s, key_of(s, *CHEAP)) for s in ("stage1", "evaluate", "diagnose")}
    assert {table} | inputs <= chain and len(chain) == 7

    root = copy_store(cheap_chain[0], tmp_path / "out", skip=[table])
    code, _, err = in_process(["table", "-m", *CHEAP], root)
    assert code == 0 and error_lines(err) == [], err
    m = _plan_line(err)
    assert int(m["total"]) == len(chain)
    assert (int(m["build"]), m["stages"], int(m["cached"])) == (1, "table 1", len(inputs))
    assert int(m["pruned"]) == len(chain) - 1 - len(inputs) and m["why"]

    code, _, err = in_process(["table", "-m", *CHEAP], root)  # now all of it is cached
    m = _plan_line(err)
    assert (int(m["total"]), int(m["build"]), int(m["cached"]), int(m["pruned"])) == \
        (len(chain), 0, 1, len(chain) - 1)


def test_plan_line_of_one_artifact_says_artifact(cheap_chain, tmp_path):
    root = copy_store(cheap_chain[0], tmp_path / "out")
    code, _, err = in_process(["stage1", "-m", *CHEAP], root)
    assert code == 0, err
    m = _plan_line(err)
    assert (m["total"], m["noun"], m["build"], m["cached"], m["pruned"], m["why"]) == \
        ("1", "artifact", "0", "1", "0", None)
    assert "sweep: 1 point on launcher=" in err, err


# -- the progress log under concurrency and Ctrl-C ----------------------------------------------
SPREAD = ("stage2", "-m", TINY, "trajectory=spread", "trajectory.w_s=0,0.1")


@pytest.mark.slow
@pytest.mark.parametrize("n_jobs", [1, 2])  # the driver's own process; a pool of workers
def test_two_runs_at_once_each_log_every_artifact(n_jobs, tmp_path):
    """Two sweeps at once into one empty store: the builds (1-3 s each) overlap, each key is
    built once, and each log still has a line per artifact of its plan, the other's marked
    "built by another process"."""
    root = tmp_path / "out"
    args = (*SPREAD, f"n_jobs={n_jobs}")
    procs = [subprocess.Popen(command(*args), env=env_for(root), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, start_new_session=True)
             for _ in range(2)]
    try:
        logs = [p.communicate(timeout=300)[1] for p in procs]
    finally:
        for p in procs:
            kill_group(p)
    assert [p.returncode for p in procs] == [0, 0], logs
    here, elsewhere = [], []
    for err in logs:
        planned = int(re.search(r"^plan: .*?(\d+) to build", err, re.M)[1])  # this run's plan
        lines = [m for m in map(ARTIFACT.match, err.splitlines()) if m]
        assert [(int(m["done"]), int(m["total"]), int(m["left"])) for m in lines] == \
            [(i, planned, planned - i) for i in range(1, planned + 1)], err
        for m in lines:
            (here if m["how"].startswith("built in") else elsewhere).append((m["stage"], m["key"]))
    assert sorted(here) == sorted(set(here)) == artifact_dirs(root)  # each built once, here
    assert elsewhere, f"the runs did not overlap: {logs}"
    assert set(elsewhere) <= set(here)


@pytest.mark.slow
def test_ctrl_c_to_the_driver_alone_counts_what_the_store_holds(tmp_path):
    """SIGINT to the driver only (not its pool workers) while one worker is building: the worker
    finishes and publishes; the message counts it, and the log announces it."""
    root = tmp_path / "out"
    args = ("stage2", "-m", TINY, "n_jobs=2", "trajectory=cubic,spread")
    proc = subprocess.Popen(command(*args), env=env_for(root), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    lines, building = [], False
    try:
        # the cubic one is in ("[1/2] "); wait for the other's build, then SIGINT the driver
        lines, building = signal_while_building(
            proc, "[1/2] ", lambda: any((root / "stage2").glob(".tmp-*")),
            lambda: os.kill(proc.pid, signal.SIGINT), 60)
        _, rest = proc.communicate(timeout=120)
    finally:
        kill_group(proc)
    lines += (rest or "").splitlines()
    assert building, lines
    assert proc.returncode == 130, lines
    kept = artifact_dirs(root)
    errors = error_lines("\n".join(lines))
    m = re.fullmatch(r"error: interrupted; (\d+) finished artifacts? (?:is|are) kept; anything "
                     r"still building was discarded", errors[-1]) if len(errors) == 1 else None
    assert m, lines
    assert int(m[1]) == len(kept) == 2, (lines, kept)
    announced = [(a["stage"], a["key"]) for a in map(ARTIFACT.match, lines) if a]
    assert sorted(announced) == kept, lines


# -- help ---------------------------------------------------------------------------------------
def _commands():
    import click
    import typer

    from catalyst_cli.cli import app

    group = typer.main.get_command(app)
    ctx = click.Context(group)
    return group, ctx, group.list_commands(ctx)


def test_every_option_and_argument_has_help_and_no_flag_shows_a_type(tmp_path):
    group, ctx, names = _commands()
    missing = [f"(root) {p.name}" for p in group.get_params(ctx) if not p.help]
    for name in names:
        sub = group.get_command(ctx, name)
        missing += [f"{name} {p.name}" for p in sub.get_params(type(ctx)(sub, parent=ctx))
                    if not getattr(p, "help", None)]
    assert missing == []
    for args in ([], *([name] for name in names)):
        code, out, err = in_process([*args, "--help"], tmp_path / "out")
        assert code == 0 and out.strip(), (args, err)
        assert "<bool>" not in out, (args, out)
        assert "--help" in out and "Show this message and exit." in out


# -- config mistakes ----------------------------------------------------------------------------
def test_a_stage2_key_names_the_trajectory_section(tmp_path):
    root = tmp_path / "out"
    code, out, err = in_process(["stage2", TINY, "stage2.w_ss=1"], root)
    assert code == 2 and out == "" and not root.exists()
    [line] = err.strip().splitlines()
    assert line.startswith("error: stage2.w_ss: no such key") and "did you mean stage1" not in line
    assert "under trajectory" in line and "trajectory.w_s?" in line, line
    code, out, _ = in_process(["config", "stage2", TINY, "trajectory.w_s=0.5"], root)
    assert code == 0 and "w_s: 0.5" in out  # the key it names is the one that works


def test_seeds_not_a_list_shows_the_forms_that_work(tmp_path):
    from catalyst_cli.reproduce import target_job

    root = tmp_path / "out"
    code, out, err = in_process(["reproduce", TINY, "seeds=abc"], root)
    assert code == 2 and out == "" and not root.exists()
    [line] = err.strip().splitlines()
    assert line.startswith("error: seeds=abc: ") and "ListConfig" not in line, line
    forms = re.findall(r"\bseeds?=(?:\[[\d,]*\]|range\([\d,]*\)|[\d,]*\d)", line)
    assert {"seeds=[0,1,2]", "seeds=0,1,2", "seeds=range(0,10)", "seed=3"} <= set(forms), line
    expect = {"seeds=[0,1,2]": [0, 1, 2], "seeds=0,1,2": [0, 1, 2],
              "seeds=range(0,10)": list(range(10)), "seed=3": [3]}
    for form in forms:
        assert list(target_job((TINY, form)).cfg.seeds) == expect[form], form


def test_a_scalar_for_another_list_key_shows_the_list_form(tmp_path):
    code, _, err = in_process(["table", TINY, "table.datasets=cubic"], tmp_path / "out")
    assert code == 2 and "ListConfig" not in err
    assert "table.datasets=[cubic]" in err, err


# -- README and Makefile ------------------------------------------------------------------------
DURATION = re.compile(r"about an? (?:minute|hour)|\b\d[\d.,]*(?: ?[–-] ?\d[\d.,]*)? ?"
                      r"(?:s|min|minutes|seconds|h)\b")


def _readme() -> str:
    return (PROJECT / "README.md").read_text()


def test_readme_fits_and_names_every_stage_command():
    """docs/interface.md's synopsis names the stage commands; README's list has a line each."""
    synopsis = re.search(r"^catalyst ((?:\w+\|)+\w+) \[OVERRIDES", (PROJECT / "docs" /
                         "interface.md").read_text(), re.M)[1].split("|")
    text = _readme()
    assert len(text.splitlines()) <= 150
    listed = set(re.findall(r"^- \*\*[^*]+\*\* \(`catalyst (\w+)", text, re.M))
    assert "models" in synopsis and set(synopsis) <= listed, listed


def test_readme_holds_no_literal_artifact_key():
    keys = [k for k in re.findall(r"\b[0-9a-f]{8,}\b", _readme())
            if re.search(r"\d", k) and re.search(r"[a-f]", k)]
    assert keys == []


def test_readme_and_make_help_give_the_tiny_run_the_same_time():
    readme = re.search(r"^- `make reproduce-tiny`.*?(?=^- |\Z)", _readme(), re.M | re.S)[0]
    makefile = re.search(r"^reproduce-tiny:.*## (.*)$", (PROJECT / "Makefile").read_text(),
                         re.M)[1]
    said = {"README": DURATION.findall(" ".join(readme.split())),
            "Makefile": DURATION.findall(makefile)}
    if shutil.which("make"):
        out = subprocess.run(["make", "-s", "help"], cwd=PROJECT, capture_output=True,
                             text=True, timeout=30).stdout
        said["make help"] = DURATION.findall(next(x for x in out.splitlines()
                                                  if "reproduce-tiny" in x))
    assert said["Makefile"], makefile
    assert all(found == said["Makefile"] for found in said.values()), said
