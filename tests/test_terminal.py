"""The CLI as a user at a terminal runs it: real `catalyst` processes inside a pseudo-terminal
(pexpect), where progress bars are drawn; and piped, where each finished artifact gets a line.

The stores are copies of the session's tiny reproduction (`tiny_reference`), with what a test
needs rebuilt left out or forced, so that only a few cheap artifacts are built here.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
from pathlib import Path

import pexpect
import pytest

from reliability_tools import (LINE, STAGES, TINY, artifact_dirs, copy_store, env_for,
                               error_lines, key_of, store_state)

BAR = "━"  # the glyph rich draws bars with
PROGRESS = re.compile(r"^\[(?P<done>\d+)/(?P<total>\d+)\] (?P<stage>[a-z0-9]+) "
                      r"(?P<key>[0-9a-f]{16})(?P<label> [^:]+)?: built in \d+\.\d+s, "
                      r"(?P<left>\d+) left$")
ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")
CHIRP = (TINY, "trajectory=chirp")


def default_sigint() -> None:
    """In the child: Ctrl-C interrupts, even when the suite itself runs where SIGINT is ignored
    (a background job of a non-interactive shell), which the child would inherit."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def in_terminal(args, root: Path, timeout: float = 600) -> tuple[int, str]:
    """`catalyst ARGS` in a pseudo-terminal (stdout and stderr both the terminal):
    (exit status, everything it wrote, escape sequences included)."""
    child = pexpect.spawn(sys.executable, ["-m", "catalyst_cli", *args],
                          env=env_for(root, TERM="xterm-256color"), encoding="utf-8",
                          timeout=timeout, dimensions=(40, 160))
    out = child.read()
    child.close()
    return child.exitstatus, out


def plain_lines(out: str) -> list[str]:
    """What a reader of the terminal's scrollback sees, line by line (bars erased)."""
    lines = []
    for raw in out.replace("\r\n", "\n").split("\n"):
        text = ANSI.sub("", raw.rsplit("\r", 1)[-1]).strip()
        if text:
            lines.append(text)
    return lines


@pytest.fixture(scope="module")
def forced_store(tiny_reference, tmp_path_factory) -> Path:
    """One copy of the tiny reproduction, shared by the stage commands run with --force."""
    return copy_store(tiny_reference.root, tmp_path_factory.mktemp("terminal") / "out")


@pytest.mark.parametrize("stage", STAGES)
def test_every_stage_command_draws_a_bar_in_a_terminal(forced_store, stage):
    args = [stage, *CHIRP, "evaluate=case1", "--force"]
    code, out = in_terminal(args, forced_store)
    assert code == 0 and error_lines("\n".join(plain_lines(out))) == [], out[-2000:]
    assert BAR in out and f"{stage}: built" in out, out[-2000:]  # the artifacts bar
    *_, last = plain_lines(out)
    line = LINE.match(last)
    assert line and line["stage"] == stage and line["state"] == "built", last
    assert line["key"] == key_of(stage, *CHIRP, "evaluate=case1")
    if stage not in ("stage2", "table"):  # a chirp and the table have no step of their own
        assert re.search(rf"{stage}: (?!built)", out), out[-2000:]


def test_reproduce_draws_bars_and_lists_what_it_builds(tiny_reference, tmp_path):
    """The chirp chain (Stage 2, collect, train, both evaluations) and the table left out of
    the store: reproduce rebuilds exactly those six in a terminal."""
    ref = tiny_reference.root
    chain = {(s, key_of(s, *CHIRP, *extra)) for s, extra in
             (("stage2", ()), ("collect", ()), ("train", ()),
              ("evaluate", ("evaluate=case1",)), ("evaluate", ("evaluate=case2",)),
              ("table", ()))}
    assert chain <= set(artifact_dirs(ref))
    root = copy_store(ref, tmp_path / "out", skip=chain)
    code, out = in_terminal(["reproduce", TINY], root)
    lines = plain_lines(out)
    assert code == 0 and error_lines("\n".join(lines)) == [], "\n".join(lines[-30:])
    assert BAR in out and "reproduce: built" in out
    progress = [m for m in map(PROGRESS.match, lines) if m]
    assert [(int(m["done"]), int(m["total"]), int(m["left"])) for m in progress] == \
        [(i, 6, 6 - i) for i in range(1, 7)]
    assert {(m["stage"], m["key"]) for m in progress} == chain
    last = LINE.match(lines[-1])
    assert last and last["state"] == "built" and (last["stage"], last["key"]) in chain
    assert set(store_state(root).values()) == {"ok"}
    assert set(artifact_dirs(root)) == set(artifact_dirs(ref))


def test_a_piped_run_prints_one_line_per_artifact(tiny_reference):
    """The session's reference reproduction ran with stdout and stderr piped."""
    info, root = tiny_reference.info, tiny_reference.root
    progress = [m for m in map(PROGRESS.match, info["stderr"].splitlines()) if m]
    built = set(artifact_dirs(root))  # the oracle: what the store holds, read from disk
    assert {(m["stage"], m["key"]) for m in progress} == built
    assert [int(m["done"]) for m in progress] == list(range(1, len(built) + 1))
    assert all(int(m["total"]) == len(built) for m in progress)
    assert [int(m["left"]) for m in progress] == list(range(len(built) - 1, -1, -1))
    labelled = [m for m in progress if m["stage"] == "evaluate"]
    assert labelled and all(re.fullmatch(r" trajectory=\w+( w_s=[\d.]+)? evaluate=case[12] "
                                         r"seed=\d+", m["label"]) for m in labelled)
    # Fig. 6's w_s sweep: several OPCETs of one name, told apart by w_s
    opcets = [m["label"] for m in progress if m["stage"] == "stage2" and "w_s=" in m["label"]]
    assert len(opcets) == len(set(opcets)) >= 3
    assert BAR not in info["stderr"] and "\x1b[" not in info["stderr"]


def test_quiet_prints_no_progress(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "catalyst_cli", "stage2", TINY,
                           "trajectory=cubic", "--quiet"], env=env_for(tmp_path / "out"),
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0 and LINE.match(proc.stdout.strip().splitlines()[-1])
    assert not any(map(PROGRESS.match, proc.stderr.splitlines())), proc.stderr


def test_ctrl_c_keeps_the_finished_artifacts_and_says_so(tmp_path):
    """Ctrl-C typed at the terminal (SIGINT to the whole foreground group) while the Stage 2
    wave runs in worker processes. The message must count what the
    store holds afterwards, and everything it holds must be whole."""
    root = tmp_path / "out"
    child = pexpect.spawn(sys.executable, ["-m", "catalyst_cli", "reproduce", TINY],
                          env=env_for(root, TERM="xterm-256color"), encoding="utf-8",
                          timeout=600, dimensions=(40, 160), preexec_fn=default_sigint)
    # Once the wave's workers have started (they ignore Ctrl-C while they wait for work, and
    # stop only their build): the first Stage 2 artifact is in.
    child.expect(r"\[2/\d+\] stage2 [0-9a-f]{16} ")
    child.sendintr()
    out = child.before + child.after + child.read()
    child.close()
    lines = plain_lines(out)
    assert child.exitstatus == 130, lines[-10:]
    errors = error_lines("\n".join(lines))
    assert len(errors) == 1 and lines[-1] == errors[0], lines[-10:]
    kept = artifact_dirs(root)  # the oracle: what is on disk
    m = re.fullmatch(r"error: interrupted; (\d+) finished artifacts? (?:is|are) kept; anything "
                     r"still building was discarded", errors[0])
    assert m, errors[0]
    # A pool worker may publish the artifact it was finishing as Ctrl-C arrives, before the
    # driver hears of it: the message can count up to n_jobs (2) fewer than the disk holds.
    assert int(m[1]) <= len(kept) <= int(m[1]) + 2, (errors[0], kept)
    assert ("stage1", key_of("stage1", TINY)) in kept
    assert set(store_state(root).values()) == {"ok"}
    seen = {(m["stage"], m["key"]) for m in map(PROGRESS.match, lines) if m}
    assert seen <= set(kept) and len(seen) == int(m[1])  # each counted one was announced
