"""Compose the Hydra config tree under ``conf/`` and validate it against the schemas.

Every failure (a bad override, an unknown group or key, a wrong type, an out-of-range value)
becomes one BadInput line naming the key and the value.
"""

from __future__ import annotations

import functools
from pathlib import Path

from hydra import compose as hydra_compose
from hydra import initialize_config_dir
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from catalyst_cli.config.schema import validate
from catalyst_cli.errors import BadInput

PROJECT_ROOT = Path(__file__).resolve().parents[2]
CONF_DIR = PROJECT_ROOT / "conf"


def compose(overrides: tuple[str, ...] | list[str] = ()) -> DictConfig:
    """The validated, resolved config for these Hydra overrides."""
    return _compose(tuple(overrides)).copy()


@functools.lru_cache(maxsize=256)
def _compose(overrides: tuple[str, ...]) -> DictConfig:
    for o in parse(overrides):  # syntax errors and sweeps first, with Hydra's own parser
        if o.is_sweep_override():
            raise BadInput(f"{o.input_line!r} is a sweep; run it with -m/--multirun")
    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            raw = hydra_compose("config", overrides=list(overrides))
    except (HydraException, OmegaConfBaseException, ValueError) as exc:
        raise BadInput(_first_line(exc)) from exc
    raw = OmegaConf.create(OmegaConf.to_container(raw, resolve=True))
    return validate(raw)


def parse(overrides) -> list:
    """Parse overrides with Hydra's grammar; BadInput on a syntax error."""
    try:
        return OverridesParser.create().parse_overrides(list(overrides))
    except HydraException as exc:
        raise BadInput(_first_line(exc)) from exc


def expand_sweep(overrides) -> list[list[str]]:
    """Every point of a ``-m`` sweep (``a=1,2 b=x,y`` gives four), with Hydra's basic sweeper."""
    try:
        return _basic_sweeper().split_arguments(parse(overrides), None)[0]
    except HydraException as exc:
        raise BadInput(_first_line(exc)) from exc


def _basic_sweeper():
    """Hydra's BasicSweeper class, the one private Hydra import of the package.

    Hydra has no public API that expands sweep overrides into their points without launching a
    run; BasicSweeper.split_arguments does exactly that. Checked against hydra-core 1.3 (pinned
    ``hydra-core>=1.3.2,<1.4`` in pyproject.toml); if a Hydra release moves it, only this changes.
    """
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper

    return BasicSweeper


def with_overrides(overrides, *extra: str) -> tuple[str, ...]:
    """``overrides`` with ``extra`` appended, dropping earlier overrides of the same keys."""
    replaced = {o.get_key_element().lstrip("+~") for o in parse(extra)}
    kept = [o for o, p in zip(overrides, parse(overrides))
            if p.get_key_element().lstrip("+~") not in replaced]
    return tuple(kept) + tuple(extra)


def resolve_path(path: str) -> Path:
    """A robot or data path: absolute, else relative to the working directory, else the project."""
    p = Path(path).expanduser()
    if p.is_absolute() or p.exists():
        return p.resolve()
    return (PROJECT_ROOT / p).resolve()


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]
