"""What every stage declares (DVC-style): the config it reads, the artifacts it consumes, its build."""

from __future__ import annotations

import functools
import json
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml
from omegaconf import DictConfig, OmegaConf

from catalyst_cli.config import CONF_DIR, PROJECT_ROOT, compose, parse, with_overrides
from catalyst_cli.errors import RuntimeFailure

if TYPE_CHECKING:
    from catalyst_cli.progress import Reporter
    from catalyst_cli.store import Built, Store


ALWAYS = object()  # an ``Unused.value`` that matches every value


@dataclass(frozen=True)
class Unused:
    """When ``section[key] == value`` (or always, ``value=ALWAYS``), the keys ``drop`` change
    nothing the build does, so they are left out of the keyed config.

    The one rule for switches that are off: a key whose option is off reads as it did before the
    option existed, so adding an option never moves an existing key.
    """

    key: str
    value: Any
    drop: tuple[str, ...]


def drop_unused(section: dict, rules: tuple[Unused, ...]) -> dict:
    """``section`` without the keys that ``rules`` say are unused; each rule reads the section
    as given (rules do not see each other's drops), a missing key as None."""
    gone = {k for r in rules if r.value is ALWAYS or section.get(r.key) == r.value
            for k in r.drop}
    return {k: v for k, v in section.items() if k not in gone}


@dataclass(frozen=True)
class Job:
    """A stage to run under a set of Hydra overrides."""

    stage: str
    overrides: tuple[str, ...] = ()

    @property
    def cfg(self) -> DictConfig:
        return compose(self.overrides)

    def upstream(self, stage: str, *extra: str) -> "Job":
        return Job(stage, with_overrides(self.overrides, *extra) if extra else self.overrides)

    def on_dataset(self, stage: str, dataset: str, *extra: str) -> tuple["Job", set[str]]:
        """The upstream job of ``stage`` on training dataset ``dataset`` (``trajectory=dataset``),
        and the ``trajectory.K`` overrides left out of it.

        A ``trajectory.K=V`` override is kept where that dataset's trajectory config has K and
        left out where it does not, so ``trajectory.w_s=2.0`` reaches the OPCETs (catalyst,
        spread, ill_centered) and not chirp or cubic, which have no w_s.
        """
        select = f"trajectory={dataset}"
        parsed = parse(self.overrides)
        own = [o for o in parsed if o.get_key_element().lstrip("+~").startswith("trajectory.")]
        if not own:
            return self.upstream(stage, select, *extra), set()
        rest = tuple(o.input_line for o in parsed if o not in own)
        fields = compose(rest + (select,)).trajectory
        kept = [o.input_line for o in own
                if o.get_key_element().lstrip("+~").split(".")[1] in fields]
        dropped = {o.input_line for o in own} - set(kept)
        return Job(stage, with_overrides(rest + tuple(kept), select, *extra)), dropped


@dataclass
class BuildContext:
    job: Job
    cfg: DictConfig
    out: Path  # the temporary folder the payload goes into
    inputs: dict[str, "Built"]
    store: "Store"
    reporter: "Reporter"
    extra_meta: dict = field(default_factory=dict)


class Stage:
    """Subclasses set ``name``, ``version``, ``reads`` and implement ``build``."""

    name: str = ""
    version: int = 1
    reads: tuple[str, ...] = ()  # top-level config sections (or keys) that enter the key
    summary_fields: tuple[str, ...] = ()  # shown by `catalyst ls`
    # BLAS threads while building: one is fastest for the many small matrices of most stages
    # (measured: a small EM ran 10x slower with two threads on a busy 2-core machine).
    blas_threads: int | None = 1
    printed: str | None = None  # a payload file the stage command prints before its last line
    # Machine factors (store.machine.FACTORS) that move this stage's payload given the same
    # inputs; they enter its key (runner.key_libs). Measured per stage: docs/machines.md.
    machine_factors: tuple[str, ...] = ()

    def config(self, cfg: DictConfig) -> dict[str, Any]:
        """The part of the resolved config this stage reads."""
        return {name: OmegaConf.to_container(cfg[name], resolve=True) if OmegaConf.is_config(
            cfg[name]) else cfg[name] for name in self.reads}

    def inputs(self, job: Job) -> dict[str, Job]:
        return {}

    def check(self, cfg: DictConfig) -> None:
        """Validation that needs the stage's own libraries (e.g. a robot file); BadInput."""

    def seed(self, cfg: DictConfig) -> int | None:
        return cfg.seed if "seed" in self.reads else None

    def build(self, ctx: BuildContext) -> dict:
        raise RuntimeFailure(f"stage {self.name} is not implemented yet")


def experiment_name(overrides) -> str:
    """The experiment a run composes: its last ``experiment=`` override, else conf's default."""
    chosen = [o.value() for o in parse(overrides) if o.get_key_element() == "experiment"]
    return str(chosen[-1]) if chosen else _default_experiment()


@functools.lru_cache(maxsize=1)
def _default_experiment() -> str:
    defaults = yaml.safe_load((CONF_DIR / "config.yaml").read_text()).get("defaults", [])
    return next((str(d["experiment"]) for d in defaults if isinstance(d, dict)
                 and "experiment" in d), "none")


@functools.lru_cache(maxsize=1)
def git_state() -> dict:
    """{"commit": HEAD or None, "dirty": whether tracked or untracked files differ from it}.

    An installed package has no checkout: it reports the commit its build recorded
    (``_build_info.json``, written by setup.py), or None for both when the build had no git.
    """
    commit = _git("rev-parse", "HEAD")
    if not commit:
        return _build_info()
    status = _git("status", "--porcelain")
    return {"commit": commit, "dirty": None if status is None else bool(status.strip())}


def _build_info() -> dict:
    try:
        info = json.loads((Path(__file__).parents[1] / "_build_info.json").read_text())
        return {"commit": info.get("commit") or None, "dirty": info.get("dirty")}
    except (OSError, ValueError, AttributeError):
        return {"commit": None, "dirty": None}


def _git(*args: str) -> str | None:
    # Only a source checkout has a commit of its own: an installed package may sit inside some
    # other repository (a venv in the user's project), whose HEAD says nothing about this code.
    if not (PROJECT_ROOT / ".git").exists() or not (PROJECT_ROOT / "catalyst_cli").is_dir():
        return None
    try:
        res = subprocess.run(["git", "-C", str(PROJECT_ROOT), *args], capture_output=True,
                             text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return res.stdout.strip() if res.returncode == 0 else None
