"""Structured-config schemas: types come from the dataclass fields, ranges from ``__post_init__``.

A section is merged into its dataclass (so an unknown key or a wrong type fails), then built as an
object (so the range checks in ``__post_init__`` run). Each message names the full key and value.
"""

from __future__ import annotations

import copy
import functools
import json
from dataclasses import dataclass, field
from typing import Any, Optional

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from catalyst_cli.errors import BadInput


def require(ok: bool, key: str, value: Any, why: str) -> None:
    if not ok:
        raise ValueError(f"{key}={value!r}: {why}")


def per_joint(values, n, key, positive=False):
    require(len(values) == n, key, list(values), f"needs one value per joint ({n})")
    if positive:
        require(all(v > 0 for v in values), key, list(values), "every value must be > 0")


@dataclass
class RobotConfig:
    name: str = "robot"
    urdf: str = "???"
    mjcf: str = "???"
    q_min: list[float] = field(default_factory=list)
    q_max: list[float] = field(default_factory=list)
    qd_max: list[float] = field(default_factory=list)
    qdd_max: list[float] = field(default_factory=list)

    def __post_init__(self):
        n = len(self.q_min)
        require(n > 0, "robot.q_min", self.q_min, "must list one value per joint")
        for key in ("q_max", "qd_max", "qdd_max"):
            per_joint(getattr(self, key), n, f"robot.{key}", positive=key != "q_max")
        for j, (lo, hi) in enumerate(zip(self.q_min, self.q_max), start=1):
            require(lo < hi, f"robot.q_min[{j}]", lo, f"must be below robot.q_max[{j}]={hi}")


@dataclass
class TrainConfig:
    n_components: Optional[int] = None  # null: C* from Stage 1
    reg_covar: float = 1e-6
    n_init: int = 3
    max_iter: int = 200
    tol: float = 1e-3
    em: str = "fast"
    standardize: bool = True

    def __post_init__(self):
        if self.n_components is not None:
            require(self.n_components >= 1, "train.n_components", self.n_components, "must be >= 1")
        require(self.reg_covar >= 0, "train.reg_covar", self.reg_covar, "must be >= 0")
        require(self.n_init >= 1, "train.n_init", self.n_init, "must be >= 1")
        require(self.max_iter >= 1, "train.max_iter", self.max_iter, "must be >= 1")
        require(self.tol > 0, "train.tol", self.tol, "must be > 0")
        require(self.em in ("fast", "sklearn"), "train.em", self.em, "must be 'fast' or 'sklearn'")


@dataclass
class TableConfig:
    datasets: list[str] = field(default_factory=list)
    cases: list[str] = field(default_factory=list)
    decimals: int = 4
    figures: bool = True
    fig6_w_s: list[float] = field(default_factory=lambda: [0.0, 0.2, 2.0])

    def __post_init__(self):
        require(len(self.datasets) > 0, "table.datasets", self.datasets, "must not be empty")
        require(len(self.cases) > 0, "table.cases", self.cases, "must not be empty")
        require(0 <= self.decimals <= 12, "table.decimals", self.decimals, "must be in 0..12")


@dataclass
class LauncherConfig:
    """Where the artifact graph runs (conf/launcher). No stage reads it: no key depends on it."""

    name: str = "local"
    retries: int = 2
    address: Optional[str] = None
    scheduler_file: Optional[str] = None
    queue: Optional[str] = None
    account: Optional[str] = None
    cores: int = 1
    memory: str = "4GB"
    walltime: str = "01:00:00"
    max_jobs: int = 1
    lifetime_margin: int = 10
    lifetime_stagger: int = 5
    job_extra: list[str] = field(default_factory=list)
    local_directory: Optional[str] = None
    log_directory: Optional[str] = None

    def __post_init__(self):
        require(self.name in ("local", "dask", "slurm"), "launcher.name", self.name,
                "must be 'local', 'dask' or 'slurm'")
        require(self.retries >= 0, "launcher.retries", self.retries, "must be >= 0")
        if self.address is not None:
            require("://" in self.address, "launcher.address", self.address,
                    "must be a scheduler address such as tcp://host:8786")
        for key in ("cores", "max_jobs"):
            require(getattr(self, key) >= 1, f"launcher.{key}", getattr(self, key), "must be >= 1")
        for key in ("lifetime_margin", "lifetime_stagger"):
            require(getattr(self, key) >= 0, f"launcher.{key}", getattr(self, key),
                    "must be >= 0 (minutes)")


@dataclass
class RootConfig:
    seed: int = 0
    seeds: list[int] = field(default_factory=lambda: [0])
    n_jobs: int = 2

    def __post_init__(self):
        require(self.seed >= 0, "seed", self.seed, "must be >= 0")
        require(len(self.seeds) > 0 and all(s >= 0 for s in self.seeds), "seeds", self.seeds,
                "must be a non-empty list of seeds >= 0")
        require(len(set(self.seeds)) == len(self.seeds), "seeds", self.seeds, "has duplicates")
        require(self.n_jobs >= 1, "n_jobs", self.n_jobs, "must be >= 1")


SECTIONS: dict[str, type] = {"robot": RobotConfig, "train": TrainConfig, "table": TableConfig,
                             "launcher": LauncherConfig}


def validate(cfg: DictConfig | dict) -> DictConfig:
    """Check every section of a resolved config (a DictConfig or its plain container) against
    its schema; returns the typed, read-only config. Raises BadInput."""
    if OmegaConf.is_config(cfg):
        cfg = OmegaConf.to_container(cfg, resolve=True)
    sections = dict(SECTIONS)
    from catalyst_cli.config import groups  # the schemas of the stage-owned groups

    try:
        sections.update(groups.sections(cfg))
    except ValueError as exc:
        raise BadInput(f"invalid config {exc}") from exc
    out = {}
    for name, value in cfg.items():
        if name in sections:
            out[name] = copy.deepcopy(_check(name, sections[name], value))
        elif isinstance(value, dict):
            raise BadInput(f"unknown config section {name!r}")
    root = {k: v for k, v in cfg.items() if k not in sections}
    out.update(_check("", RootConfig, root))
    typed = OmegaConf.create(out)
    try:
        groups.check_consistency(typed)
    except ValueError as exc:
        raise BadInput(f"inconsistent config {exc}") from exc
    OmegaConf.set_readonly(typed, True)
    return typed


def _check(name: str, schema: type, value) -> dict:
    # Validation is a pure function of the section: a sweep over seeds re-checks no section.
    return _check_plain(name, schema, json.dumps(value, sort_keys=True))


@functools.lru_cache(maxsize=4096)
def _check_plain(name: str, schema: type, text: str) -> dict:
    value = OmegaConf.create(json.loads(text))
    prefix = f"{name}." if name else ""
    try:
        merged = OmegaConf.merge(OmegaConf.structured(schema), value)
        OmegaConf.to_object(merged)  # runs __post_init__
    except OmegaConfBaseException as exc:
        key = getattr(exc, "full_key", None) or "?"
        msg = str(exc).splitlines()[0]
        raise BadInput(f"invalid config {prefix}{key}: {msg}") from exc
    except ValueError as exc:
        raise BadInput(f"invalid config {exc}") from exc
    out = OmegaConf.to_container(merged, resolve=True)
    # Optional keys of other variants (e.g. a cubic-only key in a Fourier case) stay out.
    given = set(value.keys())
    return {k: v for k, v in out.items() if k in given or v is not None}
