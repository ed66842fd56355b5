"""Compose the Hydra config tree under ``conf/`` and validate it against the schemas.

Every failure (a bad override, an unknown group or key, a wrong type, an out-of-range value)
becomes one BadInput line naming the key and the value.
"""

from __future__ import annotations

import copy
import functools
import os
from pathlib import Path

from hydra import compose as hydra_compose
from hydra import initialize_config_dir
from hydra._internal.config_loader_impl import ConfigLoaderImpl
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from catalyst_cli.config.schema import validate
from catalyst_cli.errors import BadInput

PROJECT_ROOT = Path(__file__).resolve().parents[2]
CONF_DIR = PROJECT_ROOT / "conf"


def compose(overrides: tuple[str, ...] | list[str] = ()) -> DictConfig:
    """The validated, resolved config for these Hydra overrides (read-only, shared: do not copy).

    Cached by the overrides and the state of the conf/ tree (see ``conf_state``): editing,
    adding or removing a file under conf/ invalidates every entry.
    """
    return _compose(tuple(overrides), conf_state())


def conf_state() -> tuple:
    """(relative path, mtime in ns, size) of every file under conf/: the compose cache's key.

    A changed file keeps its size rarely and its mtime never (short of a deliberate reset), so
    an edit between two compositions gives a new state and a fresh composition.
    """
    out = []
    for folder, _, files in os.walk(CONF_DIR):
        for name in files:
            st = os.stat(os.path.join(folder, name))
            out.append((os.path.relpath(os.path.join(folder, name), CONF_DIR), st.st_mtime_ns,
                        st.st_size))
    return tuple(sorted(out))


@functools.lru_cache(maxsize=8192)
def _compose(overrides: tuple[str, ...], state: tuple) -> DictConfig:
    parsed = parse(overrides)  # syntax errors and sweeps first, with Hydra's own parser
    for o in parsed:
        if o.is_sweep_override():
            raise BadInput(f"{o.input_line!r} is a sweep; run it with -m/--multirun")
    groups = tuple(o.input_line for o in parsed if not _is_value_override(o))
    values = [o for o in parsed if _is_value_override(o)]
    raw = copy.deepcopy(_merged(groups, state))
    try:
        # What Hydra does after merging the defaults list, with Hydra's own function: the
        # value overrides (key=value, +key, ~key) go onto the merged tree in order.
        ConfigLoaderImpl._apply_overrides_to_config(values, raw)
        plain = OmegaConf.to_container(raw, resolve=True)
    except (HydraException, OmegaConfBaseException, ValueError) as exc:
        raise BadInput(_first_line(exc)) from exc
    return validate(plain)


@functools.lru_cache(maxsize=512)
def _merged(groups: tuple[str, ...], state: tuple) -> DictConfig:
    """Hydra's composition of the defaults list under these group overrides, before the value
    overrides: one Hydra compose per distinct group choice (the slow part, 0.3-0.5 s)."""
    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            # Compose without value overrides, then set struct as Hydra does before it applies
            # them (config_loader_impl: struct mode, then _apply_overrides_to_config).
            cfg = hydra_compose("config", overrides=list(groups))
    except (HydraException, OmegaConfBaseException, ValueError) as exc:
        raise BadInput(_first_line(exc)) from exc
    OmegaConf.set_struct(cfg, True)
    return cfg


def _is_value_override(o) -> bool:
    """Whether Hydra treats the override as a config value rather than a group choice (its rule
    is ``repo.group_exists``). Anything that may touch the defaults list counts as a group
    choice, which is always exact (it is then part of one Hydra composition)."""
    key = o.key_or_group
    return (o.package is None and not key.startswith("hydra") and not o.is_sweep_override()
            and not isinstance(o.value(), dict) and not (CONF_DIR / key).is_dir()
            and not (CONF_DIR / key.replace(".", "/")).is_dir())


def parse(overrides) -> list:
    """Parse overrides with Hydra's grammar; BadInput on a syntax error."""
    return [_parse_one(line) for line in overrides]


@functools.lru_cache(maxsize=8192)
def _parse_one(line: str):
    # Each override parses on its own (Hydra's parse_overrides loops over them the same way);
    # planning parses the same few lines hundreds of times.
    try:
        return OverridesParser.create().parse_overrides([line])[0]
    except HydraException as exc:
        raise BadInput(_first_line(exc)) from exc


def expand_sweep(overrides) -> list[list[str]]:
    """Every point of a ``-m`` sweep (``a=1,2 b=x,y`` gives four), with Hydra's basic sweeper."""
    try:
        return BasicSweeper.split_arguments(parse(overrides), None)[0]
    except HydraException as exc:
        raise BadInput(_first_line(exc)) from exc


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
