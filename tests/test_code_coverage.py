"""A key covers every module its build runs: each stage's artifact is built in a fresh process
from upstream artifacts already in the store, and every project module the build loads must be
in that stage's import closure (store/code.py), which its code hash covers."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from reliability_tools import TINY, env_for


# (stage, overrides): every stage, and each kind of Stage 2 trajectory and model.
JOBS = [
    ("stage1", ()),
    ("stage2", ("trajectory=catalyst",)),
    ("stage2", ("trajectory=chirp",)),
    ("stage2", ("trajectory=fourier_optimal",)),
    ("collect", ("trajectory=chirp",)),
    ("train", ("trajectory=chirp",)),
    ("train", ("trajectory=chirp", "train.model=ls")),
    ("train", ("train.model=cad",)),
    ("train", ("train.model=oracle",)),
    ("evaluate", ("trajectory=chirp",)),
    ("evaluate", ("trajectory=chirp", "train.model=ls")),
    ("evaluate", ("train.model=oracle",)),
    ("diagnose", ("trajectory=chirp",)),
    ("table", ("table.figures=false",)),
    ("models", ("models.datasets=[chirp]", "models.plants=[default]", "models.cases=[case1]",
                "models.beyond_paper=[]",
                )),
]
COMMON = (TINY, "n_jobs=1", "launcher=local")

UPSTREAM = """
import sys
from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.store import Store
runner = Runner(Store(sys.argv[1]))
for line in sys.argv[2:]:
    stage, *overrides = line.split(" ")
    job = Job(stage, tuple(overrides))
    for upstream in runner.stage(stage).inputs(job).values():
        runner.ensure(upstream)
"""

# One process per store: the engine and the stage registry load once, then each job builds in a
# forked child, whose new modules are the build's own (the parent loads no build's modules).
BUILD = """
import json, os, sys
from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.store import Store
from catalyst_cli.store.code import closure
runner = Runner(Store(sys.argv[1]), max_threads=1)
out = {}
for line in json.loads(sys.argv[2]):
    stage, *overrides = line.split(" ")
    job = Job(stage, tuple(overrides))
    spec = runner.stage(stage)
    inputs = {n: runner.ensure(j) for n, j in spec.inputs(job).items()}  # cached: no build
    key = runner.key(job)
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read)
        before = set(sys.modules)
        runner.build(job, key, inputs, force=True)
        loaded = sorted(m for m in set(sys.modules) - before if m.split(".")[0] == "catalyst_cli")
        os.write(write, json.dumps(loaded).encode())
        os._exit(0)
    os.close(write)
    data = b""
    while chunk := os.read(read, 65536):
        data += chunk
    _, status = os.waitpid(pid, 0)
    assert status == 0, (line, status)
    out[line] = {"loaded": json.loads(data), "closure": list(closure(type(spec).__module__))}
print(json.dumps(out))
"""


def _lines(jobs) -> list[str]:
    return [" ".join((stage, *COMMON, *ov)) for stage, ov in jobs]


def _prepare(root: Path, jobs, cwd: Path | None = None, **env: str) -> None:
    """Build every job's upstream in its own process, so the builds checked load their own."""
    proc = subprocess.run([sys.executable, "-c", UPSTREAM, str(root), *_lines(jobs)],
                          env=env_for(root, **env), capture_output=True, text=True, timeout=900,
                          cwd=cwd)
    assert proc.returncode == 0, proc.stderr


def _loaded(root: Path, jobs, cwd: Path | None = None, **env: str) -> dict:
    """{job line: {"loaded": project modules its build loaded, "closure": its stage's closure}}."""
    proc = subprocess.run([sys.executable, "-c", BUILD, str(root), json.dumps(_lines(jobs))],
                          env=env_for(root, **env), capture_output=True, text=True, timeout=900,
                          cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _uncovered(record: dict) -> list[str]:
    from catalyst_cli.store.code import NOT_CODE

    return sorted(set(record["loaded"]) - set(record["closure"]) - NOT_CODE)


@pytest.fixture(scope="module")
def builds(tiny_reference, tmp_path_factory) -> dict:
    """Every job built in a copy of the tiny reproduction's store (hard links: the store
    replaces, never edits, a file)."""
    root = tmp_path_factory.mktemp("coverage") / "store"
    shutil.copytree(tiny_reference.root, root, copy_function=os.link)
    _prepare(root, JOBS)
    return _loaded(root, JOBS)


@pytest.mark.parametrize("line", _lines(JOBS))
def test_a_build_loads_only_modules_in_its_key(builds, line):
    assert not _uncovered(builds[line]), f"{line}: loads modules its key does not cover"


def test_the_check_finds_an_engine_loaded_by_name(project):
    """The defect this test exists for: EM engines loaded with importlib are in no key."""
    root = project
    em = root / "catalyst_cli/core/mixture/em.py"
    static = "        from catalyst_cli.core.mixture import _em_fast, _em_onepass\n"
    assert static in em.read_text()
    em.write_text(em.read_text().replace(static, (
        "        import importlib\n"
        "        _em_fast = importlib.import_module('catalyst_cli.core.mixture._em_fast')\n"
        "        _em_onepass = importlib.import_module('catalyst_cli.core.mixture._em_onepass')\n")))
    jobs = [("train", ("trajectory=chirp",))]
    _prepare(root / "out", jobs, cwd=root, PYTHONPATH=str(root))
    record = _loaded(root / "out", jobs, cwd=root, PYTHONPATH=str(root))[_lines(jobs)[0]]
    assert record["loaded"]
    assert "catalyst_cli.core.mixture._em_onepass" in _uncovered(record)


def test_stage2_key_holds_no_training_or_prediction_module():
    from catalyst_cli.store.code import closure

    modules = closure("catalyst_cli.stages.stage2")
    # Stage 1's key is part of every OPCET's, so its closure must be as clean
    banned = [m for m in set(modules) | set(closure("catalyst_cli.stages.stage1"))
              if m.startswith(("catalyst_cli.models", "catalyst_cli.stages.train"))
              or m.split(".")[-1].startswith(("gmr", "_gmr"))]
    assert not banned, banned
    # it keeps what it runs: the EM of the alignment check, fourier_optimal's regressor
    assert {"catalyst_cli.core.mixture.em", "catalyst_cli.core.mixture._em_onepass",
            "catalyst_cli.sim.regressor", "catalyst_cli.base_set"} <= set(modules)
