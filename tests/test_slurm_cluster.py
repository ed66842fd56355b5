"""launcher=slurm on a real SLURM cluster: the tiny reproduction, and jobs killed by scancel.

Needs a running cluster whose nodes have 2 CPUs and 4 GB free (``tests/slurm-localhost.sh
start`` makes one on this machine; docs/cluster.md). Every test here is slow, and is skipped,
saying why, when no SLURM controller answers. The client commands find the cluster through
SLURM_CONF, or the script's default folder when SLURM_CONF is not set.

The oracles: the same commands on launcher=local (artifact keys and payload checksums), the
store's folders, and SLURM's own queue (which jobs ran, which were cancelled).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import threading
import time
import uuid
from pathlib import Path

import pytest
from reliability_tools import TINY, artifact_dirs, fingerprint, run_cli

from catalyst_cli.store import Store
from catalyst_cli.store.artifacts import TMP_PREFIX

pytestmark = pytest.mark.slow

SCRIPT = Path(__file__).with_name("slurm-localhost.sh")
DEFAULT_CONF = Path("/tmp/catalyst-slurm/slurm.conf")  # where the script writes it by default
# One job of 2 single-thread workers fills a 2-CPU node; 4 GB is well above a tiny build's need.
RESOURCES = ("launcher=slurm", "launcher.cores=2", "launcher.memory=4GB")
# Two Stage 2 builds of about 15-30 s each that need no Stage 1: long enough to be killed
# mid-build, and two at once, so the killed job's two workers both had a task.
PAIR = ("-m", TINY, "trajectory=ill_centered", "seed=0,1")
# The scheduler's estimate of a Stage 2 build before it has timed one (its default for an
# unknown task is 0.5 s): what it knows of them later in a longer run. With it, adaptive scaling
# asks for exactly the two workers the killed job had, so only knowing that the job is gone
# gets a replacement submitted.
KNOWN = {"DASK_DISTRIBUTED__SCHEDULER__DEFAULT_TASK_DURATIONS__STAGE2": "30s"}
RUN_TIMEOUT = 600


def _slurm_env() -> dict:
    if "SLURM_CONF" not in os.environ and DEFAULT_CONF.is_file():
        return {"SLURM_CONF": str(DEFAULT_CONF)}
    return {}


def _slurm(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(list(args), env={**os.environ, **_slurm_env()}, capture_output=True,
                          text=True, timeout=60)


@pytest.fixture(scope="module")
def slurm() -> dict:
    """The environment that reaches the cluster; skips when there is none."""
    pytest.importorskip("dask_jobqueue", reason="launcher=slurm needs the cluster extra")
    start = f"start one with `{SCRIPT.relative_to(Path(__file__).parents[1])} start`"
    if shutil.which("sinfo") is None or shutil.which("sbatch") is None:
        pytest.skip(f"no SLURM cluster: sinfo and sbatch are not on PATH ({start} --install)")
    try:
        res = _slurm("sinfo", "-h", "-o", "%t")
    except subprocess.TimeoutExpired:
        pytest.skip(f"no SLURM cluster: sinfo did not answer in 60 s ({start})")
    if res.returncode != 0:
        why = (res.stderr.strip().splitlines() or ["no output"])[-1]
        pytest.skip(f"no SLURM cluster reachable: sinfo says {why!r} ({start})")
    states = {s.rstrip("*~#$@^-!%") for s in res.stdout.split()}
    if not states & {"idle", "mix", "alloc"}:
        pytest.skip(f"the SLURM cluster has no usable node (node states: "
                    f"{', '.join(sorted(states)) or 'none'})")
    return _slurm_env()


def _submitted(log_dir: Path) -> set[str]:
    """Job ids of every job this run submitted (dask-jobqueue names its logs by job id)."""
    return {m.group(1) for p in log_dir.glob("*.err")
            if (m := re.fullmatch(r"dask-worker-(\d+)\.err", p.name))}


def _timing_free(path: Path, scratch: Path) -> str:
    """sha256 of a payload with what differs between two equal runs by design taken out:
    aic.parquet's fit_s and REPORT.md's build times (reliability_tools.fingerprint). REPORT.md's
    Overrides line must match as it is: the launcher's overrides enter no key and stay out of
    it."""
    return fingerprint(path)


# Payloads that differ between two equal runs by design (see _timing_free), by stage.
TIMED = {("stage1", "aic.parquet"), ("table", "REPORT.md")}


def test_the_tiny_reproduction_on_slurm_has_the_keys_and_checksums_of_launcher_local(
        slurm, tmp_path, record_property):
    local, cluster, logs = tmp_path / "local", tmp_path / "slurm", tmp_path / "logs"
    start = time.perf_counter()
    ref = run_cli(["reproduce", TINY, "launcher=local"], local, timeout=900, **slurm)
    local_s = time.perf_counter() - start
    assert ref.returncode == 0, ref.stderr
    start = time.perf_counter()
    res = run_cli(["reproduce", TINY, *RESOURCES, f"launcher.log_directory={logs}"], cluster,
                  timeout=1200, **slurm)
    slurm_s = time.perf_counter() - start
    assert res.returncode == 0, res.stderr
    record_property("wall_s", {"local": round(local_s, 1), "slurm": round(slurm_s, 1)})
    print(f"tiny reproduction: launcher=local {local_s:.1f} s, launcher=slurm {slurm_s:.1f} s "
          f"({len(_submitted(logs))} SLURM jobs)")
    assert _submitted(logs), "no SLURM job ran the graph"
    assert "failed:" not in res.stderr and "died" not in res.stderr, res.stderr
    assert res.stdout.strip().splitlines()[-1].split()[:2] == \
        ref.stdout.strip().splitlines()[-1].split()[:2]  # "table <key>"
    assert artifact_dirs(cluster) == artifact_dirs(local)  # key for key
    differing = set()
    for stage, key in artifact_dirs(local):
        theirs = json.loads((local / stage / key / "meta.json").read_text())["files"]
        ours = json.loads((cluster / stage / key / "meta.json").read_text())["files"]
        assert sorted(ours) == sorted(theirs), (stage, key)
        for name in theirs:
            if ours[name] == theirs[name]:
                continue
            differing.add((stage, name))
            assert (stage, name) in TIMED, f"{stage}/{key}/{name} differs from launcher=local"
            assert _timing_free(cluster / stage / key / name, tmp_path / "a") == \
                _timing_free(local / stage / key / name, tmp_path / "b"), f"{stage}/{key}/{name}"
    # a rerun on the cluster plans nothing and submits nothing
    again = run_cli(["reproduce", TINY, *RESOURCES, f"launcher.log_directory={logs}"], cluster,
                    timeout=300, **slurm)
    assert again.returncode == 0, again.stderr
    assert again.stdout.strip().splitlines()[-1].split()[2] == "cached"
    print(f"payloads that differ only in timing or the command line: {sorted(differing)}")


def _scancel_when_building(store: Path, tag: str, builds: int, env: dict) -> list[str]:
    """scancel every job of this run (its SLURM comment is ``tag``) once ``builds`` builds are
    in progress in ``store``/stage2, once; returns the list of cancelled job ids it fills."""
    cancelled: list[str] = []

    def watch():
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline:
            if len(list((store / "stage2").glob(f"{TMP_PREFIX}*"))) >= builds:
                queue = _slurm("squeue", "-h", "-t", "R", "-o", "%i %k").stdout.split("\n")
                ids = [line.split()[0] for line in queue if line.split()[1:] == [tag]]
                if ids:
                    _slurm("scancel", *ids)
                    cancelled.extend(ids)
                    return
            time.sleep(0.05)

    threading.Thread(target=watch, daemon=True).start()
    return cancelled


def _run_pair(tmp_path: Path, slurm: dict, retries: int) -> tuple:
    store, logs, tag = tmp_path / "store", tmp_path / "logs", f"catalyst-{uuid.uuid4().hex[:12]}"
    cancelled = _scancel_when_building(store, tag, 2, slurm)
    res = run_cli(["stage2", *PAIR, *RESOURCES, f"launcher.retries={retries}",
                   f"launcher.log_directory={logs}", f"launcher.job_extra=['--comment={tag}']"],
                  store, timeout=RUN_TIMEOUT, **slurm, **KNOWN)
    assert cancelled, f"no job of this run was seen building two artifacts:\n{res.stderr}"
    for job in cancelled:  # SLURM's own word that the job was killed, not retired by Dask
        assert "CANCELLED" in (logs / f"dask-worker-{job}.err").read_text()
    return res, store, logs, cancelled


def test_a_job_killed_by_scancel_mid_build_has_its_tasks_rerun_in_a_new_job(slurm, tmp_path):
    res, store, logs, cancelled = _run_pair(tmp_path, slurm, retries=2)
    assert res.returncode == 0, res.stderr
    assert len(_submitted(logs) - set(cancelled)) >= 1, "no job replaced the cancelled one"
    built = {k for s, k in artifact_dirs(store)}
    assert len(built) == 2 and {s for s, _ in artifact_dirs(store)} == {"stage2"}
    # The killed builds' temporary folders stay (a killed process cleans up nothing), and gc
    # knows them for leftovers: their processes are gone.
    assert sorted(Store(store).leftovers()) == sorted((store / "stage2").glob(f"{TMP_PREFIX}*"))
    # what the retries published is what a local build publishes
    local = tmp_path / "local"
    ref = run_cli(["stage2", *PAIR, "launcher=local"], local, timeout=900)
    assert ref.returncode == 0, ref.stderr
    assert artifact_dirs(local) == artifact_dirs(store)
    for stage, key in artifact_dirs(store):
        assert json.loads((store / stage / key / "meta.json").read_text())["files"] == \
            json.loads((local / stage / key / "meta.json").read_text())["files"], key


def test_a_job_killed_by_scancel_with_no_retries_left_is_reported_and_a_rerun_builds_it(
        slurm, tmp_path):
    res, store, logs, cancelled = _run_pair(tmp_path, slurm, retries=0)
    assert res.returncode == 1, res.stderr
    failed = [line for line in res.stderr.splitlines() if line.startswith("failed: stage2-")]
    assert len(failed) == 2, res.stderr
    assert all(re.search(r"its worker died 1 time$", f) for f in failed), res.stderr
    assert res.stderr.strip().splitlines()[-1].startswith("error: 2 of 2 artifacts failed")
    assert artifact_dirs(store) == []
    again = run_cli(["stage2", *PAIR, *RESOURCES, f"launcher.log_directory={logs}"], store,
                    timeout=900, **slurm)
    assert again.returncode == 0, again.stderr
    assert len(artifact_dirs(store)) == 2
