"""The launcher group and the artifact graph on it: a real local Dask cluster, real builds.

The oracles: the local launcher's artifacts (byte for byte), Hydra's own composition (for the
planner's compose cache), the store's folders, and dask-jobqueue's own job script.
"""

from __future__ import annotations

import dataclasses

import os
import signal
import threading
import time
from pathlib import Path

import pytest
from omegaconf import OmegaConf
from reliability_tools import CHEAP, TINY, artifact_dirs, in_process, run_cli

from catalyst_cli.config import compose
from catalyst_cli.config.compose import CONF_DIR, conf_state
from catalyst_cli.launch import plan, run_graph
from catalyst_cli.launch.environment import fingerprint
from catalyst_cli.launch.task import UpstreamNotVisible, run_node
from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.store import Store
from catalyst_cli.store.artifacts import HOST, TMP_PREFIX

distributed = pytest.importorskip("distributed")


# -- config ------------------------------------------------------------------------------------
@pytest.mark.parametrize("stage", ["stage2", "train", "table"])
def test_config_prints_the_same_key_with_any_launcher(stage, tmp_path):
    lines = set()
    for launcher in ("local", "dask", "slurm"):
        code, out, err = in_process(["config", stage, TINY, f"launcher={launcher}"], tmp_path)
        assert code == 0, err
        lines.add(out.strip().splitlines()[-1])
    assert len(lines) == 1 and next(iter(lines)).startswith("key: ")


def test_the_compose_cache_gives_what_one_hydra_composition_gives():
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from catalyst_cli.config.axes import resolve_mismatch
    from catalyst_cli.config.schema import validate

    for overrides in [(TINY, "trajectory=cubic", "seed=4"),
                      ("trajectory=catalyst", "trajectory.w_s=0.2", "seed=1"),
                      ("evaluate=case2", "seeds=[0,1,2,3]", "stage1.c_max=30"),
                      (TINY, "launcher=slurm", "launcher.queue=short", "+table.extra=1")]:
        try:
            ours = OmegaConf.to_container(compose(overrides))
        except Exception as exc:  # the same failure either way
            ours = str(exc)
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            try:
                raw = hydra_compose("config", overrides=list(overrides))
                plain = OmegaConf.to_container(raw, resolve=True)
                # the one step after Hydra's composition: plant.mismatch_scale applied
                plain["plant"] = resolve_mismatch(plain["plant"])
                theirs = OmegaConf.to_container(validate(OmegaConf.create(plain)))
            except Exception as exc:
                theirs = str(exc)
        assert ours == theirs, overrides


def test_touching_a_conf_file_invalidates_the_compose_cache():
    before = compose((TINY, "seed=7"))
    assert compose((TINY, "seed=7")) is before  # cached
    path = CONF_DIR / "experiment" / "tiny.yaml"
    stat = path.stat()
    state = conf_state()
    try:
        os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000))
        assert conf_state() != state
        assert compose((TINY, "seed=7")) is not before
    finally:
        os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))


def test_the_slurm_job_script_renders_with_the_requested_resources():
    from catalyst_cli.launch.cluster import slurm_cluster

    launcher = compose((TINY, "launcher=slurm", "launcher.queue=short", "launcher.account=proj42",
                        "launcher.cores=3", "launcher.memory=6GB", "launcher.walltime=01:30:00",
                        "launcher.lifetime_margin=10", "launcher.lifetime_stagger=5",
                        "launcher.job_extra=['--constraint=skylake']")).launcher
    cluster = slurm_cluster(launcher)
    try:
        script = cluster.job_script()
    finally:
        cluster.close()
    for line in ("#SBATCH -p short", "#SBATCH -A proj42", "#SBATCH --cpus-per-task=3",
                 "#SBATCH --mem=6G", "#SBATCH -t 01:30:00", "#SBATCH --constraint=skylake"):
        assert line in script, script
    # 90 min of walltime, retired from 10 min before its end, staggered over 5 min
    assert "--lifetime 80m --lifetime-stagger 5m" in script
    assert "--nthreads 1" in script and "--nworkers 3" in script


# -- the store on a shared filesystem ----------------------------------------------------------
def test_gc_spares_a_build_in_progress_on_another_host_until_its_lease_expires(tmp_path):
    store = Store(tmp_path)
    folder = tmp_path / "stage2"
    other = folder / f"{TMP_PREFIX}{'a' * 16}-node-07-4242-deadbeef"
    mine_live = folder / f"{TMP_PREFIX}{'b' * 16}-{HOST}-{os.getpid()}-deadbeef"
    mine_dead = folder / f"{TMP_PREFIX}{'c' * 16}-{HOST}-999999999-deadbeef"
    for f in (other, mine_live, mine_dead):
        f.mkdir(parents=True)
    # Its lock is free here (flock is per node on many shared filesystems), yet it is live.
    assert sorted(store.leftovers()) == [mine_dead]
    old = time.time() - 3600
    os.utime(other, (old, old))
    assert sorted(store.leftovers()) == sorted([other, mine_dead])


def test_publishing_keeps_an_artifact_another_host_published_meanwhile(tmp_path):
    import shutil

    def make(tag):
        def write(tmp):
            (tmp / "x.txt").write_text(tag)
            if tag == "ours":  # the other host publishes while this build runs
                shutil.copytree(tmp_path / "other" / "s" / key, tmp_path / "shared" / "s" / key)
            return {"inputs": {}, "config": {}, "created": "now", "wall_s": 0.0, "versions": {},
                    "git": None, "seed": 0, "summary": {"tag": tag}}
        return write

    key = "d" * 16
    Store(tmp_path / "other").build("s", key, make("theirs"))
    built = Store(tmp_path / "shared").build("s", key, make("ours"))
    assert built.meta["summary"] == {"tag": "theirs"}
    assert (tmp_path / "shared" / "s" / key / "x.txt").read_text() == "theirs"
    assert not list((tmp_path / "shared" / "s").glob(f"{TMP_PREFIX}*"))


def test_a_worker_that_cannot_see_an_upstream_artifact_fails_the_task_and_builds_nothing(
        tmp_path):
    runner = Runner(Store(tmp_path))
    node = plan(runner, [Job("collect", CHEAP)]).nodes
    collect = next(n for n in node.values() if n.stage == "collect")
    with pytest.raises(UpstreamNotVisible, match="stage2/"):
        run_node(collect, str(tmp_path), fingerprint())
    assert artifact_dirs(tmp_path) == []


def test_a_worker_in_another_environment_writes_nothing(tmp_path):
    runner = Runner(Store(tmp_path))
    [stage2] = plan(runner, [Job("stage2", CHEAP)]).nodes.values()
    driver = {**fingerprint(), "numpy": "0.0.1"}
    res = run_node(stage2, str(tmp_path), driver)
    assert res.state == "failed" and "numpy" in res.error and "driver 0.0.1" in res.error
    assert artifact_dirs(tmp_path) == []


def test_a_worker_refuses_a_key_other_than_the_planned_one_and_writes_nothing(tmp_path):
    # what a robot file edited after planning looks like to the worker: its key differs
    runner = Runner(Store(tmp_path))
    [stage2] = plan(runner, [Job("stage2", CHEAP)]).nodes.values()
    stale = dataclasses.replace(stage2, key="0" * 16)
    res = run_node(stale, str(tmp_path), fingerprint())
    assert res.state == "failed" and "changed while the run was in progress" in res.error
    assert artifact_dirs(tmp_path) == []
    assert run_node(stage2, str(tmp_path), fingerprint()).state == "done"  # the planned key builds


# -- the graph on a real cluster ---------------------------------------------------------------
def test_dask_reproduction_is_byte_identical_to_local_and_a_rerun_is_all_cache_hits(
        tiny_reference, tmp_path):
    root = tmp_path / "dask"
    first = run_cli(["reproduce", TINY, "launcher=dask", "n_jobs=2"], root, timeout=900)
    assert first.returncode == 0, first.stderr
    ref_line = tiny_reference.info["stdout"].strip().splitlines()[-1].split()
    line = first.stdout.strip().splitlines()[-1].split()
    assert line[:2] == ref_line[:2]  # "table <key>"
    assert artifact_dirs(root) == artifact_dirs(tiny_reference.root)  # key for key
    for name in ("table1.csv", "table2.csv", "per_joint.csv"):
        assert (root / "report" / "latest" / name).read_bytes() == (
            tiny_reference.root / "report" / "latest" / name).read_bytes(), name
    again = run_cli(["reproduce", TINY, "launcher=dask", "n_jobs=2"], root, timeout=300)
    assert again.returncode == 0, again.stderr
    assert again.stdout.strip().splitlines()[-1].split()[:3] == [*line[:2], "cached"]
    assert artifact_dirs(root) == artifact_dirs(tiny_reference.root)


@pytest.mark.parametrize("launcher", ["launcher=local", "launcher=dask"])
def test_a_failure_publishes_its_siblings_and_skips_its_dependants(launcher, tmp_path):
    # 100000 components cannot be fitted on the tiny dataset's 4001 rows: the config is valid,
    # the train build fails. Its sibling (2 components) and that one's evaluation must publish.
    args = ["evaluate", "-m", *CHEAP, launcher, "n_jobs=2", "train.n_components=2,100000"]
    res = run_cli(args, tmp_path, timeout=600)
    assert res.returncode == 1, res.stderr
    runner = Runner(Store(tmp_path))
    good, bad = (Job("evaluate", (*CHEAP, launcher, "n_jobs=2", f"train.n_components={c}"))
                 for c in (2, 100000))
    bad_train = Job("train", bad.overrides)
    assert f"failed: train-{runner.key(bad_train)}" in res.stderr
    assert "cannot carry 100000 components" in res.stderr
    assert f"skipped: evaluate-{runner.key(bad)}" in res.stderr
    assert res.stderr.strip().splitlines()[-1].startswith("error: 1 of ")
    published = set(artifact_dirs(tmp_path))
    assert ("evaluate", runner.key(good)) in published
    assert ("train", runner.key(bad_train)) not in published
    assert ("evaluate", runner.key(bad)) not in published
    # a rerun builds only what is missing: the good point is cached
    again = run_cli(["evaluate", *good.overrides], tmp_path, timeout=300)
    assert again.returncode == 0 and again.stdout.split()[2] == "cached", again.stderr


def test_a_worker_killed_mid_task_gets_its_task_retried(tmp_path):
    import subprocess
    import sys

    import psutil

    # A running scheduler and two single-thread workers under a nanny, in their own processes
    # (launcher.scheduler_file); the scheduler allows two worker deaths per task.
    env = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "2"}
    sched_file = tmp_path / "scheduler.json"
    dask_cli = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs = [subprocess.Popen([*dask_cli, "--scheduler-file", str(sched_file), "--port", "0",
                               "--dashboard-address", ":0"], env=env, start_new_session=True)]
    try:
        deadline = time.monotonic() + 120
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", "--scheduler-file",
             str(sched_file), "--nthreads", "1", "--nworkers", "2"], env=env,
            start_new_session=True))
        nanny = psutil.Process(procs[1].pid)

        def workers():  # the worker processes under the nannies
            return [p.pid for p in nanny.children(recursive=True)
                    if "spawn_main" in " ".join(p.cmdline())]

        while len(workers()) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)
        before = set(workers())
        runner = Runner(Store(tmp_path / "store"))
        job = Job("train", (*CHEAP, "launcher=dask", "launcher.retries=2",
                            f"launcher.scheduler_file={sched_file}"))
        graph = plan(runner, [job])
        killed = _kill_during_build(tmp_path / "store" / "collect", workers)
        results = run_graph(graph, str(tmp_path / "store"), job.cfg.launcher, 2, _quiet())
        assert killed and set(killed) <= before, "no collect build was seen in progress"
        assert all(r.ok for r in results.values()), results
        assert ("train", runner.key(job)) in set(artifact_dirs(tmp_path / "store"))
    finally:
        for proc in procs:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)


def _kill_during_build(folder: Path, pids) -> list:
    """SIGKILL ``pids`` (all workers) once a build's temporary folder appears in ``folder``;
    returns the list it fills."""
    killed = []

    def watch():
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            if list(folder.glob(f"{TMP_PREFIX}*")):
                for pid in pids():
                    os.kill(pid, signal.SIGKILL)
                    killed.append(pid)
                return
            time.sleep(0.01)

    threading.Thread(target=watch, daemon=True).start()
    return killed


def _quiet():
    from catalyst_cli.progress import Reporter

    return Reporter(quiet=True)


def test_a_rerun_with_everything_present_plans_no_task(tiny_reference):
    runner = Runner(Store(Path(tiny_reference.root)))
    graph = plan(runner, [Job("table", (TINY,))])
    assert graph.nodes == {} and len(graph.present) == 1  # the table: nothing upstream visited


def test_a_local_pool_worker_killed_mid_task_gets_its_task_retried(tmp_path):
    import multiprocessing

    runner = Runner(Store(tmp_path))
    job = Job("train", (*CHEAP, "launcher=local", "launcher.retries=2", "n_jobs=2"))
    graph = plan(runner, [job])
    killed = _kill_during_build(tmp_path / "collect",
                                lambda: [c.pid for c in multiprocessing.active_children()])
    results = run_graph(graph, str(tmp_path), job.cfg.launcher, 2, _quiet())
    assert killed, "no collect build was seen in progress"
    assert all(r.ok for r in results.values()), results
    assert ("train", runner.key(job)) in set(artifact_dirs(tmp_path))
