"""The plan cache (launch/plancache.py): keys, input jobs and configs kept on disk between commands.

The oracle is planning without the cache: real Hydra compositions of the real conf/ (or a copy
of it), the stages' own ``inputs`` and keys. A cached plan must give exactly those, be dropped
when a config file, a robot file or the cache file itself changes, and survive two writers.
"""

from __future__ import annotations

import importlib
import json
import multiprocessing
import os
import shutil

import pytest
from omegaconf import OmegaConf
from reliability_tools import TINY, in_process

from catalyst_cli.config.compose import CONF_DIR, CONFIG_DIR_ENV
from catalyst_cli.launch.plancache import ENV, PlanCache, conf_snapshot
from catalyst_cli.pipeline.base import Job
from catalyst_cli.reproduce import plan
from catalyst_cli.pipeline.runner import Runner
from catalyst_cli.store import Store

TARGET = Job("table", (TINY, "seeds=[0,1]"))


def _every_job(runner: Runner, target: Job) -> dict[Job, tuple]:
    """Every job of the graph -> (key, config key, code hash, input jobs), by walking it."""
    out, todo = {}, [target]
    while todo:
        job = todo.pop()
        if job in out:
            continue
        k = runner.keys(job)
        ins = runner.inputs(job)
        out[job] = (k.key, k.config_key, k.code, ins)
        todo.extend(ins.values())
    return out


def _no_compose(monkeypatch):
    """Any Hydra composition from here on fails the test: the cache alone must answer."""
    monkeypatch.setattr(Job, "cfg", property(lambda self: pytest.fail(
        f"composed {self.stage} {self.overrides}: not served from the plan cache")))


def test_a_cached_plan_gives_the_keys_inputs_and_config_of_a_fresh_one(tmp_path, monkeypatch):
    fresh = _every_job(Runner(Store(tmp_path)), TARGET)
    fresh_cfg = OmegaConf.to_container(TARGET.cfg)
    writer = Runner(Store(tmp_path), cache=PlanCache(tmp_path))
    assert _every_job(writer, TARGET) == fresh
    writer.cfg(TARGET)
    writer.cache.save()
    assert len(json.loads(writer.cache.path.read_text())["jobs"]) == len(fresh)

    _no_compose(monkeypatch)
    reader = Runner(Store(tmp_path), cache=PlanCache(tmp_path))  # read back from disk
    assert _every_job(reader, TARGET) == fresh
    assert OmegaConf.to_container(reader.cfg(TARGET)) == fresh_cfg
    waves = plan(reader, TARGET)  # the planner status uses, through the cache
    assert {k for w in waves.values() for k in w} == {v[0] for v in fresh.values()}


def _user_conf(tmp_path, monkeypatch):
    conf = tmp_path / "conf"
    shutil.copytree(CONF_DIR, conf)
    monkeypatch.setenv(CONFIG_DIR_ENV, str(conf))
    return conf


def test_editing_a_config_file_selects_another_cache_and_a_new_key(tmp_path, monkeypatch):
    conf = _user_conf(tmp_path, monkeypatch)
    store = tmp_path / "store"
    job = Job("stage1", (TINY,))
    first = Runner(Store(store), cache=PlanCache(store))
    key = first.key(job)
    first.cache.save()
    assert Runner(Store(store), cache=PlanCache(store)).cache.keys(job).key == key  # a hit

    path = conf / "stage1" / "default.yaml"
    text = path.read_text()
    assert "constant_rtol: 1.0e-09" in text
    path.write_text(text.replace("constant_rtol: 1.0e-09", "constant_rtol: 2.0e-09"))
    second = Runner(Store(store), cache=PlanCache(store))
    assert second.cache.path != first.cache.path and second.cache.keys(job) is None
    new = second.key(job)
    assert new != key
    assert new == Runner(Store(store)).key(job)  # what planning without the cache gives
    assert Runner(Store(store)).cfg(job).stage1.constant_rtol == 2e-9


def test_a_corrupt_cache_file_is_ignored_and_rebuilt(tmp_path):
    job = Job("stage2", (TINY, "trajectory=cubic"))
    runner = Runner(Store(tmp_path), cache=PlanCache(tmp_path))
    key = runner.key(job)
    runner.cache.save()
    path = runner.cache.path
    for damage in (path.read_text()[:200], "{not json", json.dumps({"format": 1}), ""):
        path.write_text(damage)
        again = Runner(Store(tmp_path), cache=PlanCache(tmp_path))
        assert again.cache.jobs == {}
        assert again.key(job) == key
        again.cache.save()
        assert PlanCache(tmp_path).keys(job).key == key  # rewritten whole


def test_a_robot_file_that_changed_drops_the_cache(tmp_path):
    job = Job("stage1", (TINY,))
    runner = Runner(Store(tmp_path), cache=PlanCache(tmp_path))
    runner.key(job)
    runner.cache.save()
    data = json.loads(runner.cache.path.read_text())
    assert any(p.endswith(".urdf") for p in data["files"])  # the robot files are recorded
    given = next(p for p in data["files"] if p.endswith(".urdf"))
    data["files"][given][1] = "0" * 64  # as if the URDF had other bytes than when planned
    runner.cache.path.write_text(json.dumps(data))
    assert PlanCache(tmp_path).jobs == {}


def test_the_cache_can_be_switched_off(tmp_path, monkeypatch):
    monkeypatch.setenv(ENV, "off")
    assert PlanCache.open(tmp_path) is None
    monkeypatch.delenv(ENV)
    assert PlanCache.open(tmp_path) is not None


def _writer(root: str, seed: int, rounds: int) -> None:
    cache = PlanCache(root)
    runner = Runner(Store(root), cache=cache)
    for r in range(rounds):
        runner.key(Job("stage2", (TINY, "trajectory=cubic", f"seed={seed * 1000 + r}")))
        cache.save()


def test_two_processes_writing_at_once_leave_a_whole_file(tmp_path):
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_writer, args=(str(tmp_path), s, 15)) for s in (1, 2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(300)
        assert p.exitcode == 0
    cache = PlanCache(tmp_path)
    assert cache.jobs, "the file was dropped as unreadable"
    assert not list(cache.path.parent.glob("*.tmp"))  # no temporary file left behind
    fresh = Runner(Store(tmp_path))
    for name, entry in cache.jobs.items():  # every surviving entry is right
        stage, *overrides = json.loads(name)
        assert entry["key"] == fresh.key(Job(stage, tuple(overrides)))


def test_status_fills_an_existing_stores_cache_and_prints_the_same_lines_from_it(
        tmp_path, monkeypatch):
    args = ["status", TINY, "seeds=[0,1]"]
    code, first, err = in_process(args, tmp_path / "none")
    assert code == 0, err
    assert not (tmp_path / "none").exists()  # a read-only command creates no store
    store = tmp_path / "store"
    store.mkdir()
    assert in_process(args, store)[:2] == (0, first)
    assert list((store / ".cache" / "plan").glob("*.json"))
    _no_compose(monkeypatch)
    assert in_process(args, store)[:2] == (0, first)  # the same lines, from the cache alone


def test_conf_snapshot_reads_the_config_folders_once_and_sees_edits_after_it(tmp_path,
                                                                             monkeypatch):
    module = importlib.import_module("catalyst_cli.config.compose")  # not the function
    conf = _user_conf(tmp_path, monkeypatch)
    original, real_walk, walks = module.conf_state, os.walk, []

    def counting_walk(*args, **kwargs):
        walks.append(args[0])
        return real_walk(*args, **kwargs)

    monkeypatch.setattr(os, "walk", counting_walk)
    with conf_snapshot():
        first = module.compose((TINY, "seed=11"))
        for s in range(5):
            module.compose((TINY, f"seed={s}"))
        n = len(walks)
        path = conf / "stage1" / "default.yaml"  # an edit inside the block is not seen in it
        path.write_text(path.read_text().replace("constant_rtol: 1.0e-09", "constant_rtol: 3e-09"))
        assert module.compose((TINY, "seed=11")) is first
    assert n == 2 and module.conf_state is original  # one walk per config folder, then restored
    assert module.compose((TINY, "seed=11")).stage1.constant_rtol == 3e-9
