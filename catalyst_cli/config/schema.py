"""Structured-config schemas: types come from the dataclass fields, ranges from ``__post_init__``.
The values (defaults included) live only in conf/; no field has a default here.

A section is merged into its dataclass (so an unknown key or a wrong type fails), then built as an
object (so the range checks in ``__post_init__`` run). Each message names the full key and value.
"""

from __future__ import annotations

import copy
import difflib
import functools
import json
import re
from collections import Counter
from dataclasses import dataclass, field, fields
from typing import Any, Optional

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from catalyst_cli.config import groups  # schemas of the stage-owned groups (groups imports checks only)
from catalyst_cli.config.checks import per_joint, require, require_pair
from catalyst_cli.errors import BadInput


def did_you_mean(word: str, options) -> str:
    """`` (did you mean a or b?)`` with the options a misspelt ``word`` most likely meant (at
    most three, best first), or ``""`` when none is close."""
    near = difflib.get_close_matches(str(word), [str(o) for o in options], n=3, cutoff=0.6)
    return f" (did you mean {' or '.join(near)}?)" if near else ""


@dataclass
class RobotConfig:
    name: str
    urdf: str
    mjcf: str
    q_min: list[float]
    q_max: list[float]
    qd_max: list[float]
    qdd_max: list[float]
    # The evaluation's feedback gains for this arm (evaluate.kp/kd refer to them): N·m/rad and
    # N·m·s/rad, a scalar or one per joint. They are in torque units, so they depend on the
    # arm's inertia (robots/README.md, step 5).
    eval_kp: Any
    eval_kd: Any
    # Joint (1-based) -> angle (rad) it is held at; the pipeline runs on the other joints
    # (config/locking.py). null: every joint is free.
    locked_joints: Optional[dict[str, float]]  # keys "1", "3": JSON (the keys) keeps no int keys
    # Identified sigmoid friction of the real arm (Gaz et al. 2019 form), one value per joint:
    # plant=realistic takes these instead of its generic values. Optional: most arms have none.
    friction_phi1: Optional[list[float]] = None  # N·m
    friction_phi2: Optional[list[float]] = None  # s/rad
    friction_phi3: Optional[list[float]] = None  # rad/s

    def __post_init__(self):
        lists = {key: getattr(self, key) for key in ("q_min", "q_max", "qd_max", "qdd_max")}
        require(len(self.q_min) > 0, "robot.q_min", self.q_min, "must list one value per joint")
        # The number of joints is the length most lists agree on, so the odd one out is blamed.
        n = Counter(len(v) for v in lists.values()).most_common(1)[0][0]
        for key, values in lists.items():
            per_joint(values, n, f"robot.{key}", positive=key in ("qd_max", "qdd_max"))
        for j, (lo, hi) in enumerate(zip(self.q_min, self.q_max), start=1):
            require(lo < hi, f"robot.q_min[{j}]", lo, f"must be below robot.q_max[{j}]={hi}")
        phi = [getattr(self, f"friction_phi{i}") for i in (1, 2, 3)]
        require(all(v is None for v in phi) or all(v is not None for v in phi),
                "robot.friction_phi1", phi[0], "friction_phi1, 2 and 3 go together")
        for i, v in enumerate(phi, start=1):
            if v is not None:
                per_joint(v, n, f"robot.friction_phi{i}", positive=i < 3)
        for key in ("eval_kp", "eval_kd"):
            value = getattr(self, key)
            if not isinstance(value, (int, float)):
                per_joint(list(value), n, f"robot.{key}", positive=True)
            else:
                require(value > 0, f"robot.{key}", value, "gains must be > 0")


@dataclass
class TrainConfig:
    n_components: Optional[int]  # null: C* from Stage 1
    reg_covar: float
    n_init: int
    max_iter: int
    tol: float
    em: str
    standardize: bool
    n_fits: int  # independent EM fits per dataset and seed; the table averages them
    fit: int  # which of the n_fits this train artifact is (set by the table for each fit)
    select: str  # loglik | validation: how the best of the n_init restarts is chosen
    holdout_s: float  # select=validation: the held-out contiguous block of training data, s
    model: str  # pplm (the paper's) | ls (parametric least squares) | ls_pplm | cad | oracle
    target: str  # pplm: paper (learns tau) | residual (learns tau - M_cad(q) qdd)
    rank_tol: float  # ls: relative pivot / singular-value tolerance of the base set
    n_base_states: int  # ls: random states whose regressor defines the base set
    consistent_weights: list[float]  # ls_consistent: candidate weights of the pull to CAD
    consistent_holdout: float  # ls_consistent: the held-out middle fraction that picks one
    init: str  # kmeans (the paper's EM start) | stage1 (Stage 1's partition)
    init_min_count: int  # init=stage1: the fewest training states a start component gets
    coarse_stride: int  # init=kmeans: 1, EM starts from k-means | s > 1, from a fit on every s-th row
    coarse_rows_per_parameter: float  # the fewest subsample rows per mixture parameter for s > 1

    def __post_init__(self):
        require(self.model in ("pplm", "ls", "ls_pplm", "ls_consistent", "cad", "oracle"),
                "train.model", self.model,
                "is not a known model (pplm | ls | ls_pplm | ls_consistent | cad | oracle)")
        require(self.target in ("paper", "residual"), "train.target", self.target,
                "must be paper or residual")
        require(len(self.consistent_weights) > 0 and all(w > 0 for w in self.consistent_weights),
                "train.consistent_weights", self.consistent_weights,
                "must be a non-empty list of weights > 0")
        require(0 < self.consistent_holdout < 1, "train.consistent_holdout",
                self.consistent_holdout, "must lie in (0, 1)")
        require(0 < self.rank_tol < 1, "train.rank_tol", self.rank_tol, "must lie in (0, 1)")
        require(self.n_base_states >= 1, "train.n_base_states", self.n_base_states, "must be >= 1")
        if self.n_components is not None:
            require(self.n_components >= 1, "train.n_components", self.n_components, "must be >= 1")
        require(self.reg_covar >= 0, "train.reg_covar", self.reg_covar, "must be >= 0")
        require(self.n_init >= 1, "train.n_init", self.n_init, "must be >= 1")
        require(self.max_iter >= 1, "train.max_iter", self.max_iter, "must be >= 1")
        require(self.tol > 0, "train.tol", self.tol, "must be > 0")
        # Imported here: core/mixture loads scikit-learn, which a cached planning never needs.
        from catalyst_cli.core.mixture.em import ENGINES as EM_ENGINES

        require(self.em in EM_ENGINES, "train.em", self.em,
                f"must be one of {', '.join(EM_ENGINES)}")
        require(self.n_fits >= 1, "train.n_fits", self.n_fits, "must be >= 1")
        require(self.fit >= 0, "train.fit", self.fit, "must be >= 0")
        require_pair(self.fit < self.n_fits, "train.fit", self.fit, "train.n_fits", self.n_fits,
                     "fit must be below n_fits (fits are numbered 0..n_fits-1)")
        require(self.select in ("loglik", "validation"), "train.select", self.select,
                "must be 'loglik' or 'validation'")
        require(self.holdout_s > 0, "train.holdout_s", self.holdout_s, "must be > 0")
        require(self.init in ("kmeans", "stage1"), "train.init", self.init,
                "must be 'kmeans' or 'stage1'")
        require(self.init_min_count >= 1, "train.init_min_count", self.init_min_count,
                "must be >= 1")
        require(self.coarse_stride >= 1, "train.coarse_stride", self.coarse_stride,
                "must be >= 1")
        require(self.coarse_rows_per_parameter > 0, "train.coarse_rows_per_parameter",
                self.coarse_rows_per_parameter, "must be > 0")
        if self.init == "stage1":  # one deterministic start: restarts and fits would repeat it
            require(self.n_init == 1, "train.n_init", self.n_init,
                    "must be 1 with train.init=stage1 (its start is deterministic)")
            require(self.n_fits == 1, "train.n_fits", self.n_fits,
                    "must be 1 with train.init=stage1 (every fit would be the same)")
            require(self.select == "loglik", "train.select", self.select,
                    "must be loglik with train.init=stage1 (there are no restarts to choose from)")


@dataclass
class TableConfig:
    datasets: list[str]
    cases: list[str]
    decimals: int
    figures: bool
    diagnostics: bool  # the support-diagnostics section: beyond the paper
    fig6_w_s: list[float]
    n_boot: int  # bootstrap replicates of the paired check (seeds x references)
    boot_seed: int  # its seed space: SeedSequence([boot_seed, 601])

    def __post_init__(self):
        require(len(self.datasets) > 0, "table.datasets", self.datasets, "must not be empty")
        require(len(self.cases) > 0, "table.cases", self.cases, "must not be empty")
        require(0 <= self.decimals <= 12, "table.decimals", self.decimals, "must be in 0..12")
        require(self.n_boot >= 100, "table.n_boot", self.n_boot, "must be >= 100")
        require(self.boot_seed >= 0, "table.boot_seed", self.boot_seed, "must be >= 0")


@dataclass
class ModelsConfig:
    """The models table of experiment=extended (stages/models_table.py)."""

    datasets: list[str]
    beyond_paper: list[str]  # datasets marked "beyond the paper" in the table
    models: list[str]  # learned rows (kind or kind@target), each trained on every dataset
    residual_fits: int  # EM fits per seed of a residual learner (pplm@residual, ls_pplm)
    pick: list[str]  # rows whose dataset is picked on the validation references (those in models)
    pick_plants: list[str]  # the plants those picks are made on (those in plants)
    fixed: list[str]  # feedforwards that need no data (train.model=cad|oracle), once per plant
    plants: list[str]
    cases: list[str]
    decimals: int
    n_boot: int
    boot_seed: int

    def __post_init__(self):
        for key in ("datasets", "models", "plants", "cases"):
            value = getattr(self, key)
            require(len(value) > 0, f"models.{key}", value, "must not be empty")
            require(len(set(value)) == len(value), f"models.{key}", value, "has duplicates")
        require(set(self.beyond_paper) <= set(self.datasets), "models.beyond_paper",
                self.beyond_paper, "must be datasets of models.datasets")
        rows = ("pplm", "pplm@residual", "ls", "ls_pplm", "ls_consistent")
        require(set(self.models) <= set(rows), "models.models", self.models,
                f"learned models are {' | '.join(rows)}")
        require(self.residual_fits >= 1, "models.residual_fits", self.residual_fits,
                "must be >= 1")
        # pick and pick_plants name rows and plants; those the table lacks are skipped, so that
        # models.models=[pplm,ls] or models.plants=[default] needs no second override.
        require(set(self.pick) <= set(rows), "models.pick", self.pick,
                f"picked rows are {' | '.join(rows)}")
        require(set(self.fixed) <= {"cad", "oracle"}, "models.fixed", self.fixed,
                "fixed feedforwards are cad | oracle")
        require(0 <= self.decimals <= 12, "models.decimals", self.decimals, "must be in 0..12")
        require(self.n_boot >= 100, "models.n_boot", self.n_boot, "must be >= 100")
        require(self.boot_seed >= 0, "models.boot_seed", self.boot_seed, "must be >= 0")


def _level(value) -> str:
    """A regime level as written in point names and ``overrides`` keys (``1.0`` -> ``1``)."""
    return f"{value:g}" if isinstance(value, float) else str(value)


# Files of the regimes artifact that an axis's <axis>.csv must not overwrite.
REGIME_FILES = ("crossover", "verdicts", "metrics_all", "regimes", "REPORT")


@dataclass
class RegimeAxisConfig:
    """One axis of the regime study: the levels of one override, around the paper point."""

    key: str  # the override it sets per level (plant.payload_mass, or a group: sensing, robot)
    levels: list[Any]  # in the order the crossover reads them (numbers: increasing)
    paper: Optional[Any]  # the level at the paper point (built with no override); null: none
    overrides: dict[str, list[str]]  # a level (as written) -> the overrides it stands for
    fixed: list[str]  # overrides of every level of this axis (e.g. sensing=encoder)
    datasets: Optional[list[str]]  # null: regimes.datasets
    side: bool  # a side axis: its CSV and figure only (no crossover, verdicts or summary)
    spacing: str  # where levels sit on the figure's x axis: value | even
    # a level (as written) -> a short name the report prints beside it (e.g. g_paper); a note
    # of a level the axis does not run is ignored, so an experiment may drop the level
    notes: dict[str, str] = field(default_factory=dict)

    def check(self, name: str) -> None:
        """The axis's own checks; ValueError naming regimes.axes.<name>.<key>."""
        at = f"regimes.axes.{name}"
        require(len(self.levels) > 0, f"{at}.levels", self.levels, "must not be empty")
        text = [_level(v) for v in self.levels]
        require(len(set(text)) == len(text), f"{at}.levels", self.levels,
                "has duplicates")
        require(all(":" not in t and "=" not in t for t in text), f"{at}.levels",
                self.levels, "a level must not hold ':' or '='")
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool)
                      for v in self.levels)
        if numeric:
            require(all(a < b for a, b in zip(self.levels, self.levels[1:])),
                    f"{at}.levels", self.levels, "numeric levels must increase")
        require(self.spacing in ("value", "even"), f"{at}.spacing", self.spacing,
                "must be value or even")
        require(numeric or self.spacing == "even", f"{at}.spacing", self.spacing,
                "levels that are not numbers need spacing=even")
        require(self.paper is None or _level(self.paper) in text, f"{at}.paper",
                self.paper, f"must be one of the levels {text}")
        require(set(self.overrides) <= set(text), f"{at}.overrides",
                sorted(self.overrides), f"must name levels of {text}")
        if self.datasets is not None:
            require(len(self.datasets) > 0, f"{at}.datasets", self.datasets,
                    "must not be empty (null: regimes.datasets)")


@dataclass
class RegimesConfig:
    """The regime study of experiment=regimes (stages/regimes.py): one factor at a time."""

    run: list[str]  # the axes of ``axes`` that run, in report order
    axes: dict[str, RegimeAxisConfig]
    datasets: list[str]  # on every level of every axis (an axis may name its own)
    paper_datasets: list[str]  # at the paper point only
    family: list[str]  # the physics-guided datasets the verdicts ask about
    models: list[str]  # learned rows (kind or kind@target), each on every dataset
    fixed: list[str]  # cad | oracle: once per regime point, no data
    cases: list[str]
    decimals: int

    def __post_init__(self):
        for key in ("run", "datasets", "models", "cases"):
            value = getattr(self, key)
            require(len(value) > 0, f"regimes.{key}", value, "must not be empty")
            require(len(set(value)) == len(value), f"regimes.{key}", value, "has duplicates")
        missing = [a for a in self.run if a not in self.axes]
        hint = did_you_mean(missing[0], self.axes) if missing else ""
        require(not missing, "regimes.run", self.run,
                f"names axes not in regimes.axes ({', '.join(missing)}){hint}")
        rows = ("pplm", "pplm@residual", "ls", "ls_pplm", "ls_consistent")
        require(set(self.models) <= set(rows), "regimes.models", self.models,
                f"learned models are {' | '.join(rows)}")
        require(set(self.fixed) <= {"cad", "oracle"}, "regimes.fixed", self.fixed,
                "fixed feedforwards are cad | oracle")
        require("cad" in self.fixed, "regimes.fixed", self.fixed,
                "must hold cad: the crossover is read against CAD only")
        require(0 <= self.decimals <= 12, "regimes.decimals", self.decimals, "must be in 0..12")
        for name, axis in self.axes.items():
            require(name not in REGIME_FILES and re.fullmatch(r"[A-Za-z0-9_]+", name),
                    "regimes.axes", name, "an axis name is letters, digits and _, and not "
                    f"one of {', '.join(REGIME_FILES)}")
            axis.check(name)
        for name in self.run:  # the paper point is one configuration: shared, never repeated
            axis = self.axes[name]
            if not axis.side:
                require(axis.paper is not None, f"regimes.axes.{name}.paper", axis.paper,
                        "must name the paper point's level (or set side: true)")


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
    seed: int
    seeds: list[int]
    n_jobs: int
    dataset: Optional[str]  # an imported dataset's id (catalyst import-dataset)
    dataset_cutoff_hz: float  # the low-pass of q before an imported log's missing qd, qdd
    report: str  # what reproduce builds: paper (Tables I/II) | extended (models) | regimes

    def __post_init__(self):
        require(self.report in ("paper", "extended", "regimes"), "report", self.report,
                "must be paper, extended or regimes")
        require(self.seed >= 0, "seed", self.seed, "must be >= 0")
        require(len(self.seeds) > 0 and all(s >= 0 for s in self.seeds), "seeds", self.seeds,
                "must be a non-empty list of seeds >= 0")
        require(len(set(self.seeds)) == len(self.seeds), "seeds", self.seeds, "has duplicates")
        require(self.n_jobs >= 1, "n_jobs", self.n_jobs, "must be >= 1")
        require(self.dataset is None or re.fullmatch(r"[0-9a-f]{16}", self.dataset) is not None,
                "dataset", self.dataset, "must be the 16 hex digits import-dataset printed "
                "(quote it, dataset='...', if the shell or Hydra read it as a number)")
        require(self.dataset_cutoff_hz > 0, "dataset_cutoff_hz", self.dataset_cutoff_hz,
                "must be > 0 (Hz)")


SECTIONS: dict[str, type] = {"robot": RobotConfig, "train": TrainConfig, "table": TableConfig,
                             "models": ModelsConfig, "regimes": RegimesConfig,
                             "launcher": LauncherConfig}


def validate(cfg: DictConfig | dict) -> DictConfig:
    """Check every section of a resolved config (a DictConfig or its plain container) against
    its schema; returns the typed, read-only config. Raises BadInput."""
    if OmegaConf.is_config(cfg):
        cfg = OmegaConf.to_container(cfg, resolve=True)
    sections = dict(SECTIONS)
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
        known = [f.name for f in fields(schema)]
        leaf = str(key).rpartition(".")[2]
        if leaf not in known and "not in" in str(exc):  # an unknown key (added with +key=...)
            raise BadInput(f"{prefix}{key}: no such key in {name or 'the root config'}"
                           f"{did_you_mean(leaf, known)}") from exc
        msg = str(exc).splitlines()[0]
        raise BadInput(f"invalid config {prefix}{key}: {msg}") from exc
    except ValueError as exc:
        raise BadInput(f"invalid config {exc}") from exc
    out = OmegaConf.to_container(merged, resolve=True)
    # Optional keys of other variants (e.g. a cubic-only key in a Fourier case) stay out.
    given = set(value.keys())
    return {k: v for k, v in out.items() if k in given or v is not None}
