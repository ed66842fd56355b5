"""Resolve keys through the stage graph and build what is missing, like make."""

from __future__ import annotations

import datetime as dt
import functools
import importlib
import os
import platform
import time
from dataclasses import dataclass
from importlib import metadata

from threadpoolctl import threadpool_limits

from catalyst_cli.pipeline import registry
from catalyst_cli.progress import SILENT, Reporter, describe
from catalyst_cli.pipeline.base import BuildContext, Job, Stage, git_state
from catalyst_cli.store import Built, Store, artifact_key, machine
from catalyst_cli.store.code import code_hash, library_versions

# The modules that load the native thread pools a build can use: NumPy's BLAS, SciPy's own BLAS
# and scikit-learn's OpenMP runtime (k-means). threadpoolctl limits only libraries already
# loaded, and a pool's thread count changes how k-means and GEMM round.
THREAD_RUNTIMES = ("numpy", "scipy.linalg", "sklearn.utils._openmp_helpers")

VERSIONED = ("catalyst-cli", "numpy", "scipy", "scikit-learn", "pandas", "pyarrow", "mujoco",
             "hydra-core", "omegaconf", "joblib")


@dataclass(frozen=True)
class Keys:
    """A job's key and its config key (the key without code and library versions)."""

    key: str
    config_key: str
    code: str


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS reports one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def build_threads(blas_threads: int | None, max_threads: int | None = None) -> int:
    """The thread count of a build: the stage's ``blas_threads`` (None: every available core),
    at most ``max_threads`` (a pool worker beside others: 1)."""
    threads = blas_threads if blas_threads is not None else available_cores()
    return threads if max_threads is None else min(threads, max_threads)


def pinned_threads(threads: int):
    """A context in which every thread pool a build can use runs ``threads`` threads.

    The runtimes (THREAD_RUNTIMES) are loaded first, so the limit reaches them whatever the
    process imported before: a build's numbers do not depend on import order.
    """
    for name in THREAD_RUNTIMES:
        importlib.import_module(name)
    return threadpool_limits(limits=threads)


class Runner:
    def __init__(self, store: Store, reporter: Reporter = SILENT, cache=None,
                 max_threads: int | None = None):
        self.store = store
        self.reporter = reporter
        self.cache = cache  # a launch.plancache.PlanCache, or None: every key computed here
        self.max_threads = max_threads  # a cap on every build's threads (a pool worker: 1)
        self._keys: dict[Job, Keys] = {}

    def stage(self, name: str) -> Stage:
        return registry.stages()[name]

    def keys(self, job: Job) -> Keys:
        """Key, config key and code hash of ``job``; each job and module is hashed once."""
        if job not in self._keys and self.cache is not None:
            hit = self.cache.keys(job)
            if hit is not None:
                self._keys[job] = hit
        if job not in self._keys:
            stage = self.stage(job.stage)
            config = stage.config(job.cfg)
            ups = {n: self.keys(j) for n, j in self.inputs(job).items()}
            code = stage_code(stage)
            self._keys[job] = Keys(
                key=artifact_key(stage.name, stage.version, config,
                                 {n: k.key for n, k in ups.items()}, code=code,
                                 libs=key_libs(stage)),
                config_key=artifact_key(stage.name, stage.version, config,
                                        {n: k.config_key for n, k in ups.items()}),
                code=code)
            if self.cache is not None:
                self.cache.put_keys(job, self._keys[job], job.cfg)
        return self._keys[job]

    def cfg(self, job: Job):
        """``job.cfg``, from the plan cache when it holds it (a warm rerun composes nothing)."""
        if self.cache is None:
            return job.cfg
        cfg = self.cache.config(job)
        if cfg is None:
            cfg = job.cfg
            self.cache.put_config(job, cfg)
        return cfg

    def inputs(self, job: Job) -> dict[str, Job]:
        """The upstream jobs of ``job`` (``Stage.inputs``, or the plan cache's record of it)."""
        found = self.cache.inputs(job) if self.cache is not None else None
        if found is None:
            found = self.stage(job.stage).inputs(job)
            if self.cache is not None:
                self.cache.put_inputs(job, found)
        return found

    def key(self, job: Job) -> str:
        return self.keys(job).key

    def ensure(self, job: Job, force: bool = False) -> Built:
        """The artifact of ``job``, building missing upstream artifacts first.

        ``force`` rebuilds this stage only; upstream artifacts are reused when valid.
        """
        stage = self.stage(job.stage)
        keys = self.keys(job)
        key = keys.key
        if not force:
            status = self.store.status(stage.name, key)
            if status == "ok":
                built = self.store.build(stage.name, key, _never)
                if self.reporter.expects(stage.name, key):  # planned, built by another process
                    self.reporter.found(stage.name, key, describe(job), built.seconds)
                return built
        inputs = {n: self.ensure(j) for n, j in stage.inputs(job).items()}
        return self.build(job, key, inputs, force=force, keys=keys)

    def build(self, job: Job, key: str, inputs: dict[str, Built], *, cfg=None,
              force: bool = False, keys: Keys | None = None) -> Built:
        """Build ``job``'s artifact under ``key`` from ``inputs`` already in the store (a
        launcher's worker: ``cfg`` is the config the driver composed, nothing is recomposed)."""
        stage = self.stage(job.stage)
        cfg = job.cfg if cfg is None else cfg
        keys = keys if keys is not None else self.keys(job)

        def make(tmp):
            start = time.perf_counter()
            ctx = BuildContext(job, cfg, tmp, inputs, self.store, self.reporter)
            threads = build_threads(stage.blas_threads, self.max_threads)
            with pinned_threads(threads):
                summary = stage.build(ctx)
                host = machine.record(threads)  # inside: the BLAS threads this build ran
            return {
                "inputs": {n: b.meta["key"] for n, b in inputs.items()},
                "config": stage.config(cfg),
                "created": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
                "wall_s": round(time.perf_counter() - start, 3),
                "versions": {**versions(), "machine": host},
                "git": git_state(),
                "code": keys.code,
                "libs": key_libs(stage),
                "config_key": keys.config_key,
                "seed": stage.seed(cfg),
                "summary": summary,
                **ctx.extra_meta,
            }

        built = self.store.build(stage.name, key, make, on_corrupt=self.reporter.warn, force=force)
        if built.cached:  # another process built it while this one waited for its lock
            if self.reporter.expects(stage.name, key):
                self.reporter.found(stage.name, key, describe(job), built.seconds)
        else:
            self.reporter.built(stage.name, key, describe(job), built.seconds)
        return built


def _never(tmp):  # pragma: no cover - only reached if an artifact vanished between two checks
    raise FileNotFoundError(str(tmp))


@functools.lru_cache(maxsize=1)
def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in VERSIONED:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def key_libs(stage: Stage) -> dict:
    """The library part of ``stage``'s keys: the versions of KEY_LIBRARIES, and under
    ``machine`` the machine factors the stage declares (``Stage.machine_factors``), because
    they move its payload: an artifact built under another BLAS kernel gets another key, so a
    store shared by a mixed cluster never serves one machine's result as the other's."""
    libs = dict(library_versions())
    factors = machine.key_factors(tuple(stage.machine_factors))
    if factors:
        libs["machine"] = factors
    return libs


def stage_code(stage: Stage) -> str:
    """The code hash of ``stage``: its module's import closure within the project."""
    return code_hash(type(stage).__module__)
