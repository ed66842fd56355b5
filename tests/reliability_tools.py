"""What the CLI, end-to-end and reliability tests share: running real `catalyst`
processes, copying and fingerprinting stores, damaging files, and counting what the suite tried.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.store import Store

TINY = "experiment=tiny"
STAGES = ("stage1", "stage2", "collect", "train", "evaluate", "diagnose", "table")
# A whole chain of about one-second builds: a cubic trajectory, Stage 1 at C = 2 only, and a
# table of that one dataset and case without figures, with the support diagnostics (beyond the
# paper, off by default) so that the chain has every stage.
CHEAP = (TINY, "trajectory=cubic", "stage1.c_max=2", "table.datasets=[cubic]",
         "table.cases=[case1]", "table.figures=false", "table.diagnostics=true")
LINE = re.compile(r"^(?P<stage>[a-z0-9]+) (?P<key>[0-9a-f]{16}) (?P<state>built|cached) "
                  r"(?P<seconds>\d+\.\d+)s (?P<path>\S+)$")
# Payload content that is timing, not data, and so differs between two otherwise equal runs:
# aic.parquet's fit_s column (seconds per C, by the interface) and REPORT.md's table of build
# times. (Figures are written without a PDF CreationDate, so they compare as they are.)
_WALL_ROW = re.compile(r"^(\| \w+ \| `[0-9a-f]{16}` \| [^|]* \| )[0-9.]+( \|)$", re.M)
# REPORT.md's build times by stage (render.build_times): summed seconds and wall-clock span
_WALL_SUM = re.compile(r"^\| (?:\*\*all\*\*|[a-z0-9]+) \| \d+ \| [0-9.]+ \| [0-9.]+ \|$", re.M)
# REPORT.md's machine lines count which process built each input (a pool worker runs 1 thread,
# the driver 2): provenance like the build times, not data (the factors that move numbers are in
# the keys).
_MACHINES = re.compile(r"^- Machine \(\d+ of \d+ artifacts\): .*\n", re.M)
# REPORT.md's commit line says whether the checkout was dirty when the table was built: a fact
# about that moment, not about the artifact's inputs.
_COMMIT = re.compile(r"^- Commit: .*\n", re.M)


# -- the code under test --------------------------------------------------------------------------
_PROJECT = Path(__file__).resolve().parents[1]
_SESSION_SOURCE: list[str] = []


def source_fingerprint() -> str:
    """sha256 over the package, the config tree and the robot files: artifact keys do not
    include the code, so comparisons with a reference built earlier in the session only hold
    while this stays the same."""
    h = hashlib.sha256()
    for pattern in ("catalyst_cli/**/*.py", "conf/**/*.yaml", "robots/**/*"):
        for path in sorted(_PROJECT.glob(pattern)):
            if path.is_file():
                h.update(str(path.relative_to(_PROJECT)).encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:16]


def source_note() -> str:
    """Appended to a failed comparison: whether the code changed since the session started."""
    if not _SESSION_SOURCE:
        _SESSION_SOURCE.append(os.environ.get("CATALYST_TEST_SOURCE") or source_fingerprint())
    now = source_fingerprint()
    if now != _SESSION_SOURCE[0]:
        return (f" [the source changed during this test session ({_SESSION_SOURCE[0]} -> {now}):"
                " a reference built earlier no longer applies; rerun]")
    return ""


# -- processes -----------------------------------------------------------------------------------
def env_for(root: Path, **extra: str) -> dict:
    env = {**os.environ, "CATALYST_OUTPUTS": str(root), **extra}
    env.pop("PYTEST_XDIST_WORKER", None)
    return env


def command(*args: str) -> list[str]:
    return [sys.executable, "-m", "catalyst_cli", *args]


def run_cli(args, root: Path, timeout: float = 300, **env) -> subprocess.CompletedProcess:
    """One real `catalyst` process (its own process group, so nothing it starts outlives it)."""
    proc = subprocess.Popen(command(*args), env=env_for(root, **env), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        kill_group(proc)
        out, err = proc.communicate()
        raise AssertionError(f"catalyst {' '.join(args)} did not finish in {timeout} s:\n"
                             f"{err}") from None
    finally:
        kill_group(proc)  # loky workers a finished run left behind
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def in_process(args, root: Path) -> tuple[int, str, str]:
    """`catalyst ARGS` through cli.main in this process (same code path, no process start):
    (exit status, stdout, stderr)."""
    from catalyst_cli.cli import main

    out, err = io.StringIO(), io.StringIO()
    old = os.environ.get("CATALYST_OUTPUTS")
    os.environ["CATALYST_OUTPUTS"] = str(root)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(list(args))
    finally:
        if old is None:
            os.environ.pop("CATALYST_OUTPUTS", None)
        else:
            os.environ["CATALYST_OUTPUTS"] = old
    return code, out.getvalue(), err.getvalue()


def signal_while_building(proc: subprocess.Popen, first: str, building, send,
                          wait_s: float) -> tuple[list[str], bool]:
    """Read ``proc``'s stderr until a line starts with ``first``, then wait up to ``wait_s`` for
    ``building()`` (a build folder on disk) and call ``send()`` (the signal): (the lines read,
    whether a build was under way when it was sent)."""
    lines, under_way = [], False
    for line in proc.stderr:
        lines.append(line.rstrip("\n"))
        if line.startswith(first):
            deadline = time.monotonic() + wait_s
            while not under_way and time.monotonic() < deadline:
                under_way = building()
                time.sleep(0.005)
            send()
            break
    return lines, under_way


def kill_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
        return True
    except ProcessLookupError:
        return False


def wait_group_gone(pgid: int, timeout: float = 10) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not group_alive(pgid):
            return True
        time.sleep(0.02)
    return False


def last_line(text: str) -> re.Match:
    lines = text.strip().splitlines()
    assert lines, "no output on stdout"
    match = LINE.match(lines[-1])
    assert match, f"last line {lines[-1]!r} is not '<stage> <key> built|cached <s>s <path>'"
    return match


def error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith("error:")]


# -- stores --------------------------------------------------------------------------------------
def key_of(stage: str, *overrides: str) -> str:
    return Runner(Store(Path("/nonexistent"))).key(Job(stage, overrides))


def artifact_dirs(root: Path) -> list[tuple[str, str]]:
    """(stage, key) of every folder that sits where a published artifact would."""
    return sorted((p.parent.name, p.name) for p in Path(root).glob("*/*")
                  if p.is_dir() and p.parent.name in STAGES and not p.name.startswith("."))


def temporaries(root: Path) -> list[Path]:
    """Every temporary or trash folder a build or a report copy can leave behind."""
    root = Path(root)
    return sorted([*root.glob("*/.tmp-*"), *root.glob("*/.trash-*"), *root.glob(".report-*")])


def copy_store(src: Path, dst: Path, skip=()) -> Path:
    """Copy the published artifacts of ``src`` (not locks, leftovers or report/) to ``dst``,
    leaving out the (stage, key) pairs in ``skip``."""
    dst = Path(dst)
    dst.mkdir(parents=True, exist_ok=True)
    skip = set(skip)
    for stage, key in artifact_dirs(src):
        if (stage, key) not in skip:
            shutil.copytree(Path(src) / stage / key, dst / stage / key)
    return dst


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def fingerprint(path: Path) -> str:
    """sha256 of a payload file with its timing content taken out (see above)."""
    path = Path(path)
    if path.name == "aic.parquet":
        frame = pd.read_parquet(path).drop(columns=["fit_s"])
        buf = io.BytesIO()
        frame.to_parquet(buf, index=False)
        return hashlib.sha256(buf.getvalue()).hexdigest()
    data = path.read_bytes()
    if path.name == "REPORT.md":
        data = _COMMIT.sub("", _MACHINES.sub("", _WALL_SUM.sub("", _WALL_ROW.sub(
            r"\1-\2", data.decode()))))
        data = data.encode()
    return hashlib.sha256(data).hexdigest()


def payloads(root: Path, stage: str, key: str) -> dict[str, str]:
    """name -> fingerprint of every payload file of an artifact (meta.json excluded)."""
    folder = Path(root) / stage / key
    meta = json.loads((folder / "meta.json").read_text())
    return {name: fingerprint(folder / name) for name in sorted(meta["files"])}


def store_state(root: Path) -> dict[tuple[str, str], str]:
    """(stage, key) -> Store.status for every artifact folder."""
    store = Store(Path(root))
    return {(s, k): store.status(s, k) for s, k in artifact_dirs(root)}


@dataclass
class Audit:
    """What a look at a store found against a reference: damaged folders that sit where an
    artifact would, artifacts whose payload differs from the reference, reference artifacts
    that are missing."""

    damaged: list = field(default_factory=list)
    wrong: list = field(default_factory=list)
    missing: list = field(default_factory=list)
    compared: int = 0

    @property
    def bad(self) -> int:
        return len(self.damaged) + len(self.wrong)


def audit(root: Path, reference: Path, expect=()) -> Audit:
    """Every artifact folder under ``root`` must verify and equal the reference's artifact of the
    same key; every (stage, key) in ``expect`` must be present."""
    out = Audit()
    for (stage, key), status in store_state(root).items():
        if status != "ok":
            out.damaged.append((stage, key, status))
            continue
        if (Path(reference) / stage / key).is_dir():
            out.compared += 1
            if payloads(root, stage, key) != payloads(reference, stage, key):
                out.wrong.append((stage, key))
    present = set(artifact_dirs(root))
    out.missing = [k for k in expect if tuple(k) not in present]
    return out


# -- damage --------------------------------------------------------------------------------------
DAMAGES = ("truncate", "overwrite", "delete")


def damage(path: Path, kind: str) -> None:
    """truncate: keep the first half; overwrite: flip bytes in place (same size); delete."""
    path = Path(path)
    data = path.read_bytes()
    if kind == "truncate":
        path.write_bytes(data[: len(data) // 2])
    elif kind == "overwrite":
        mid = len(data) // 2
        chunk = bytes(b ^ 0x5A for b in data[mid:mid + 64]) or b"\x00"
        path.write_bytes(data[:mid] + chunk + data[mid + len(chunk):])
    elif kind == "delete":
        path.unlink()
    else:
        raise ValueError(f"unknown damage {kind!r}")


def rewrite_checksum(folder: Path, name: str) -> None:
    """After a hand edit of a payload file: make meta.json's sha256 agree again (what a buggy
    writer or a careful hand edit leaves behind)."""
    meta_path = Path(folder) / "meta.json"
    meta = json.loads(meta_path.read_text())
    meta["files"][name] = sha256(Path(folder) / name)
    meta_path.write_text(json.dumps(meta, indent=2, sort_keys=True))


# -- figures -------------------------------------------------------------------------------------
class Figures:
    """Counts that the reliability tests add as they go; one JSON line per record, so several
    pytest-xdist workers can append to the same file."""

    def __init__(self, path: Path):
        self.path = Path(path)

    def add(self, category: str, test: str, **counts) -> None:
        record = {"category": category, "test": test, "pid": os.getpid(), "time": time.time(),
                  **counts}
        line = json.dumps(record, sort_keys=True) + "\n"
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        try:
            os.write(fd, line.encode())
        finally:
            os.close(fd)
