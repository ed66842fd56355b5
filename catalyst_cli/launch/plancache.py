"""The plan cache: what planning learnt about each job, kept on disk for the next command.

Planning a reproduction computes, for every job (stage and overrides), its key, config key, code
hash and input jobs, and checks its config; it needs a Hydra composition per distinct override
set and the robot files' hashes. All of that is a function of

- the overrides,
- the config folders (which, in order) and the bytes of every file under them,
- the working directory (relative robot paths start there or at the user's folder),
- the package's source (every ``*.py``: the code hashes) and the versions of Python and of the
  libraries the artifacts record (the library part of the keys),
- the robot files the jobs' configs name (``robot.urdf``, ``robot.mjcf``: their bytes).

The first four make the cache's *fingerprint*: the file ``<store>/.cache/plan/<fingerprint>.json``
serves only that state, so any edit selects another file. The robot files are checked on load:
every robot path a cached job's config names must resolve to the same file with the same sha256,
or the whole file is ignored. An unreadable or malformed file is ignored too (and rewritten). Writing merges
with what is on disk and replaces the file with one rename, so two processes writing at once
leave one of their versions, never a torn file (entries are deterministic under one fingerprint,
so either is correct; at worst one process's new entries are lost and computed again).

``CATALYST_PLAN_CACHE=off`` disables it (the benchmark's reference).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib
import json
import os
import uuid
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from catalyst_cli.config.compose import config_dirs, resolve_path
from catalyst_cli.launch.environment import fingerprint as environment
from catalyst_cli.pipeline.base import Job
from catalyst_cli.pipeline.runner import Keys

FORMAT = 1
ENV = "CATALYST_PLAN_CACHE"
_compose = importlib.import_module("catalyst_cli.config.compose")  # the package exports a
# function of that name
_SNAPSHOT = {"depth": 0}


@contextlib.contextmanager
def conf_snapshot():
    """Read the config folders' state once for the whole block instead of once per ``compose``
    call (planning 10 seeds: 7,833 ``os.walk`` of conf/, 15 of 112 s).

    ``compose`` looks ``conf_state`` up in its module at each call; inside the block it finds a
    memoised copy. (config/compose.py itself is not edited: it is in every stage's code hash, so
    an edit there would change every key.) An edit made inside the block is seen after it, and a
    worker still checks the key it was planned under.
    """
    if _SNAPSHOT["depth"] == 0:
        _SNAPSHOT["original"] = _compose.conf_state
        _compose.conf_state = functools.lru_cache(maxsize=None)(_SNAPSHOT["original"])
    _SNAPSHOT["depth"] += 1
    try:
        yield
    finally:
        _SNAPSHOT["depth"] -= 1
        if _SNAPSHOT["depth"] == 0:
            _compose.conf_state = _SNAPSHOT.pop("original")


def _name(job: Job) -> str:
    return json.dumps([job.stage, *job.overrides])


def _file_sha256(path: str) -> str | None:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def state_fingerprint(dirs: tuple[Path, ...]) -> str:
    """sha256 over the cache format, the working directory, the config folders with the relative
    path and sha256 of each of their files, and the environment (versions, source hash)."""
    h = hashlib.sha256(f"plan cache {FORMAT}\0{Path.cwd().resolve()}\0".encode())
    for root in dirs:
        h.update(f"dir {root}\0".encode())
        for folder, subdirs, files in sorted(os.walk(root)):
            subdirs.sort()
            for name in sorted(files):
                path = os.path.join(folder, name)
                h.update(f"{os.path.relpath(path, root)}\0{_file_sha256(path)}\0".encode())
    h.update(json.dumps(environment(), sort_keys=True).encode())
    return h.hexdigest()[:32]


class PlanCache:
    """The jobs and configs planning computed under one state of config, code and robot files."""

    def __init__(self, root: Path):
        self.dirs = config_dirs()
        self.fingerprint = state_fingerprint(self.dirs)
        self.root = Path(root)
        self.path = self.root / ".cache" / "plan" / f"{self.fingerprint}.json"
        self.jobs: dict[str, dict] = {}
        self.configs: dict[str, dict] = {}
        self.files: dict[str, list] = {}  # given path -> [resolved path, sha256]
        self._robot_paths: set[str] = set()  # named by the configs of the jobs recorded here
        self._dirty = False
        disk = self._read()
        if disk is not None:
            self.jobs, self.configs, self.files = disk

    @classmethod
    def open(cls, root: Path) -> "PlanCache | None":
        """The cache of the store at ``root``, or None when ``CATALYST_PLAN_CACHE=off``."""
        if os.environ.get(ENV, "").lower() in ("0", "off", "no", "false"):
            return None
        return cls(root)

    # -- lookups ---------------------------------------------------------------------------------
    def keys(self, job: Job) -> Keys | None:
        entry = self.jobs.get(_name(job))
        if entry is None or "key" not in entry:
            return None
        return Keys(entry["key"], entry["config_key"], entry["code"])

    def inputs(self, job: Job) -> dict[str, Job] | None:
        entry = self.jobs.get(_name(job))
        if entry is None or "inputs" not in entry:
            return None
        return {n: Job(stage, tuple(ov)) for n, (stage, ov) in entry["inputs"].items()}

    def config(self, job: Job) -> DictConfig | None:
        """The job's validated config as recorded (read-only), or None."""
        plain = self.configs.get(_name(job))
        if plain is None:
            return None
        cfg = OmegaConf.create(plain)
        OmegaConf.set_readonly(cfg, True)
        return cfg

    def reads(self, job: Job) -> frozenset[str] | None:
        """The dotted paths of the job's keyed config as recorded (``catalyst status``)."""
        found = self.jobs.get(_name(job), {}).get("reads")
        return None if found is None else frozenset(found)

    def checked(self, job: Job) -> bool:
        """Whether ``job`` and every job upstream of it passed the stages' checks."""
        return bool(self.jobs.get(_name(job), {}).get("checked"))

    # -- recording -------------------------------------------------------------------------------
    def put_keys(self, job: Job, keys: Keys, cfg: DictConfig) -> None:
        """Record the keys computed from ``cfg`` (the job's config, whose robot files they
        hash)."""
        self._robot_paths.update(str(cfg.robot[kind]) for kind in ("urdf", "mjcf"))
        entry = self.jobs.setdefault(_name(job), {})
        if entry.get("key") != keys.key:
            entry.update(key=keys.key, config_key=keys.config_key, code=keys.code)
            self._dirty = True

    def put_config(self, job: Job, cfg: DictConfig) -> None:
        name = _name(job)
        if name not in self.configs:
            self.configs[name] = OmegaConf.to_container(cfg, resolve=True)
            self._robot_paths.update(str(cfg.robot[kind]) for kind in ("urdf", "mjcf"))
            self._dirty = True

    def put_inputs(self, job: Job, inputs: dict[str, Job]) -> None:
        entry = self.jobs.setdefault(_name(job), {})
        if "inputs" not in entry:
            entry["inputs"] = {n: [j.stage, list(j.overrides)] for n, j in inputs.items()}
            self._dirty = True

    def put_reads(self, job: Job, paths) -> None:
        entry = self.jobs.setdefault(_name(job), {})
        if entry.get("reads") is None:
            entry["reads"] = sorted(paths)
            self._dirty = True

    def mark_checked(self, job: Job) -> None:
        entry = self.jobs.setdefault(_name(job), {})
        if not entry.get("checked"):
            entry["checked"] = True
            self._dirty = True

    def save(self, create_store: bool = True) -> None:
        """Merge this process's entries into the file on disk (one atomic rename).

        ``create_store=False`` (the read-only commands, status and config) writes only into a
        store that exists already: they never create one."""
        if not self._dirty or (not create_store and not self.root.is_dir()):
            return
        if state_fingerprint(self.dirs) != self.fingerprint:  # edited since: entries may mix
            return
        files = {given: [str(resolve_path(given)), None] for given in self._robot_paths}
        for f in files.values():
            f[1] = _file_sha256(f[0])
        jobs, configs = {}, {}
        disk = self._read()
        if disk is not None and all(disk[2].get(g, f) == f for g, f in files.items()):
            jobs, configs, old_files = disk
            files = {**old_files, **files}
        for name, entry in self.jobs.items():
            jobs[name] = {**jobs.get(name, {}), **entry}
        configs.update(self.configs)
        payload = {"format": FORMAT, "fingerprint": self.fingerprint, "files": files,
                   "jobs": jobs, "configs": configs}
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}-{uuid.uuid4().hex}.tmp")
            tmp.write_text(json.dumps(payload, separators=(",", ":")))
            os.replace(tmp, self.path)
        except OSError:  # a read-only store still plans, only without the cache
            return
        self.jobs, self.configs, self.files, self._dirty = jobs, configs, files, False

    def _read(self) -> tuple[dict, dict, dict] | None:
        """(jobs, configs, files) from disk when the file is whole, of this fingerprint, and
        every robot file it used still resolves to the same bytes; else None."""
        try:
            data = json.loads(self.path.read_text())
            if data.get("format") != FORMAT or data.get("fingerprint") != self.fingerprint:
                return None
            jobs, configs, files = data["jobs"], data["configs"], data["files"]
            if not all(isinstance(x, dict) for x in (jobs, configs, files)):
                return None
            for given, (resolved, digest) in files.items():
                if str(resolve_path(given)) != resolved or _file_sha256(resolved) != digest:
                    return None
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            return None
        return jobs, configs, files
