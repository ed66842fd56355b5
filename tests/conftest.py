"""Shared fixtures: one tiny reproduction per test session (shared by pytest-xdist workers), and
the reliability figures that the suite counts as it runs.

The figures (kill points tried, concurrent runs, corruptions, bad inputs, and how many artifacts
were lost or silently wrong) are appended by the tests to one JSON-lines file; at the end of the
session the controlling process sums them into ``outputs/reliability/<profile>.json``: profile
``default`` for ``make test``, ``full`` for ``make test-full`` (or any run of all of test_cli,
test_e2e and test_reliability under those markers), ``partial-*`` for a selection.
``tests/reliability_report.py`` turns the default and full files into ``docs/reliability.md``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from filelock import FileLock

sys.path.insert(0, str(Path(__file__).parent))

from reliability_tools import (CHEAP, STAGES, TINY, Figures, env_for, in_process,  # noqa: E402
                               kill_group, source_fingerprint)

PROJECT = Path(__file__).resolve().parents[1]
FIGURES_ENV = "CATALYST_TEST_FIGURES"
FIGURES_OUT_ENV = "CATALYST_RELIABILITY_OUT"  # where the summed figures go (default outputs/)
OURS = ("test_cli.py", "test_e2e.py", "test_reliability.py")


def _is_worker(config) -> bool:
    return hasattr(config, "workerinput")


def pytest_configure(config):
    if _is_worker(config):
        return
    folder = tempfile.mkdtemp(prefix="catalyst-figures-")
    os.environ[FIGURES_ENV] = str(Path(folder) / "counts.jsonl")  # workers inherit it
    os.environ["CATALYST_TEST_SOURCE"] = source_fingerprint()
    config._catalyst_figures = {"start": time.time(), "load_start": os.getloadavg(),
                                "durations": {}, "outcomes": {}}


def pytest_runtest_logreport(report):
    state = getattr(_CONFIG, "_catalyst_figures", None) if _CONFIG else None
    if state is None:
        return
    file = report.nodeid.split("::")[0].rsplit("/", 1)[-1]
    if file not in OURS:
        return
    state["durations"][file] = state["durations"].get(file, 0.0) + report.duration
    if hasattr(report, "wasxfail"):
        state["outcomes"][report.nodeid] = "xfailed" if report.skipped else "xpassed"
    elif report.when == "call" or report.outcome != "passed":
        state["outcomes"][report.nodeid] = report.outcome if report.when == "call" else \
            f"{report.outcome} in {report.when}"


_CONFIG = None


@pytest.hookimpl(tryfirst=True)
def pytest_sessionstart(session):
    global _CONFIG
    _CONFIG = session.config


def pytest_sessionfinish(session, exitstatus):
    config = session.config
    state = getattr(config, "_catalyst_figures", None)
    if _is_worker(config) or state is None:
        return
    path = Path(os.environ.get(FIGURES_ENV, ""))
    records = []
    if path.is_file():
        records = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    if path.parent.name.startswith("catalyst-figures-"):
        shutil.rmtree(path.parent, ignore_errors=True)
    if not records:
        return
    markexpr = config.getoption("markexpr") or ""
    profile = {"not slow": "default", "": "full"}.get(markexpr.strip(), "custom")
    ran = {nodeid.split("::")[0].rsplit("/", 1)[-1] for nodeid in state["outcomes"]}
    whole = (not config.getoption("keyword") and ran == set(OURS)
             and not any("::" in str(arg) for arg in config.args))
    if not whole:  # a selection of these tests: keep its figures apart from the suite's
        profile = f"partial-{profile}"
    totals: dict[str, dict[str, float]] = {}
    for rec in records:
        cat = totals.setdefault(rec["category"], {})
        for k, v in rec.items():
            if isinstance(v, (int, float)) and not isinstance(v, bool) and k not in ("pid",
                                                                                     "time"):
                cat[k] = cat.get(k, 0) + v
    summary = {
        "profile": profile,
        "markexpr": markexpr,
        "finished": time.strftime("%Y-%m-%d %H:%M:%S", time.localtime()),
        "wall_s": round(time.time() - state["start"], 1),
        "load_start": [round(x, 2) for x in state["load_start"]],
        "load_end": [round(x, 2) for x in os.getloadavg()],
        "cpus": os.cpu_count(),
        "workers": getattr(config.option, "numprocesses", None),
        "exitstatus": int(exitstatus),
        # artifact keys leave the code out: figures are sound only if it did not change
        "source_changed_during_session":
            source_fingerprint() != os.environ.get("CATALYST_TEST_SOURCE"),
        "durations_s": {k: round(v, 1) for k, v in sorted(state["durations"].items())},
        "outcomes": state["outcomes"],
        "totals": totals,
        "records": records,
    }
    out_dir = Path(os.environ.get(FIGURES_OUT_ENV, PROJECT / "outputs" / "reliability"))
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / f"{profile}.json").write_text(json.dumps(summary, indent=2, sort_keys=True))
    except OSError:
        pass


def _shared_dir(tmp_path_factory) -> Path:
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


@pytest.fixture(scope="session")
def figures() -> Figures:
    path = os.environ.get(FIGURES_ENV) or str(Path(tempfile.mkdtemp()) / "counts.jsonl")
    return Figures(Path(path))


class Reference:
    """A store holding every artifact of ``catalyst reproduce experiment=tiny``, built once per
    session by a real process. Tests must not write into it: copy what you need."""

    def __init__(self, root: Path, info: dict):
        self.root = root
        self.info = info



def _once(tmp_path_factory, name: str, build) -> tuple[Path, dict]:
    """``build(root) -> dict`` once per session, whichever xdist worker asks first; the others
    wait for it and get the same folder and record."""
    shared = _shared_dir(tmp_path_factory)
    root, record = shared / name, shared / f"{name}.json"
    with FileLock(str(shared / f"{name}.lock")):
        if not record.exists():
            record.write_text(json.dumps(build(root)))
        return root, json.loads(record.read_text())


def _reproduce(root: Path) -> dict:
    load = os.getloadavg()
    start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "catalyst_cli", "reproduce", TINY],
                            env=env_for(root), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=600)
    finally:
        kill_group(proc)
    wall = time.perf_counter() - start
    from catalyst_cli.pipeline.base import Job
    from catalyst_cli.reproduce import plan
    from catalyst_cli.pipeline.runner import Runner
    from catalyst_cli.store import Store

    waves = plan(Runner(Store(root)), Job("table", (TINY,)))  # what the run should have built
    return {"returncode": proc.returncode, "stdout": out, "stderr": err, "wall_s": wall,
            "load_before": load, "load_after": os.getloadavg(),
            "waves": {s: sorted(jobs) for s, jobs in waves.items()}}


@pytest.fixture()
def project(tmp_path):
    """The package copied beside links to conf/ and robots/, run from there (its edits are the
    tests' own)."""
    from catalyst_cli.config import PROJECT_ROOT

    root = tmp_path / "proj"
    shutil.copytree(PROJECT_ROOT / "catalyst_cli", root / "catalyst_cli",
                    ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("conf", "robots"):
        (root / name).symlink_to(PROJECT_ROOT / name)
    return root


@pytest.fixture(scope="session")
def tiny_reference(tmp_path_factory) -> Reference:
    root, info = _once(tmp_path_factory, "tiny_reference", _reproduce)
    if info["returncode"] != 0:
        pytest.fail(f"catalyst reproduce {TINY} failed ({info['returncode']}):\n{info['stderr']}")
    return Reference(root, info)


def _chain(root: Path) -> dict:
    first = {s: in_process([s, *CHEAP], root) for s in STAGES}
    second = {s: in_process([s, *CHEAP, "--quiet"], root) for s in STAGES}
    return {"first": first, "second": second}


@pytest.fixture(scope="session")
def cheap_chain(tmp_path_factory) -> tuple[Path, dict, dict]:
    """Every stage command on the CHEAP chain run once (each builds its artifact), then again
    (each cached), in stage order, in one store: (root, first, second) with
    stage -> (exit status, stdout, stderr). Tests must not write into the store: copy it."""
    root, info = _once(tmp_path_factory, "cheap_chain", _chain)
    return root, info["first"], info["second"]
