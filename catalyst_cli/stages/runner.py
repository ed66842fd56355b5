"""Resolve keys through the stage graph and build what is missing, like make."""

from __future__ import annotations

import datetime as dt
import functools
import platform
import subprocess
import time
from importlib import metadata

from threadpoolctl import threadpool_limits

from catalyst_cli.config import PROJECT_ROOT
from catalyst_cli.progress import SILENT, Reporter
from catalyst_cli.stages.base import BuildContext, Job, Stage
from catalyst_cli.store import Built, Store, artifact_key

VERSIONED = ("catalyst-cli", "numpy", "scipy", "scikit-learn", "pandas", "pyarrow", "mujoco",
             "hydra-core", "omegaconf", "joblib")


class Runner:
    def __init__(self, store: Store, reporter: Reporter = SILENT):
        self.store = store
        self.reporter = reporter
        self._keys: dict[Job, str] = {}

    def stage(self, name: str) -> Stage:
        from catalyst_cli.stages import STAGES

        return STAGES[name]

    def key(self, job: Job) -> str:
        if job not in self._keys:
            stage = self.stage(job.stage)
            cfg = job.cfg
            inputs = {n: self.key(j) for n, j in stage.inputs(job).items()}
            self._keys[job] = artifact_key(stage.name, stage.version, stage.config(cfg), inputs)
        return self._keys[job]

    def ensure(self, job: Job, force: bool = False) -> Built:
        """The artifact of ``job``, building missing upstream artifacts first.

        ``force`` rebuilds this stage only; upstream artifacts are reused when valid.
        """
        stage = self.stage(job.stage)
        key = self.key(job)
        if not force:
            status = self.store.status(stage.name, key)
            if status == "ok":
                return self.store.build(stage.name, key, _never)
        inputs = {n: self.ensure(j) for n, j in stage.inputs(job).items()}
        return self.build(job, key, inputs, force=force)

    def build(self, job: Job, key: str, inputs: dict[str, Built], *, cfg=None,
              force: bool = False) -> Built:
        """Build ``job``'s artifact under ``key`` from ``inputs`` already in the store (a
        launcher's worker: ``cfg`` is the config the driver composed, nothing is recomposed)."""
        stage = self.stage(job.stage)
        cfg = job.cfg if cfg is None else cfg

        def make(tmp):
            start = time.perf_counter()
            ctx = BuildContext(job, cfg, tmp, inputs, self.store, self.reporter)
            with threadpool_limits(limits=stage.blas_threads):
                summary = stage.build(ctx)
            return {
                "inputs": {n: b.meta["key"] for n, b in inputs.items()},
                "config": stage.config(cfg),
                "created": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
                "wall_s": round(time.perf_counter() - start, 3),
                "versions": versions(),
                "git": git_commit(),
                "seed": stage.seed(cfg),
                "summary": summary,
                **ctx.extra_meta,
            }

        return self.store.build(stage.name, key, make, on_corrupt=self.reporter.warn, force=force)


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


@functools.lru_cache(maxsize=1)
def git_commit() -> str | None:
    try:
        res = subprocess.run(["git", "-C", str(PROJECT_ROOT), "rev-parse", "HEAD"],
                             capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return res.stdout.strip() or None if res.returncode == 0 else None
