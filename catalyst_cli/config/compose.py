"""Compose the Hydra config tree and validate it against the schemas.

Configs are looked up in the user's config folder first (``--config-dir DIR``, else ``./conf``),
then in the package's own ``conf/``; a user's ``conf/robot/<name>.yaml`` composes beside the
shipped groups, and a file of the same name replaces the shipped one.

Every failure (a bad override, an unknown group or key, a wrong type, an out-of-range value)
becomes one BadInput line naming the key and the value, keeping the useful part of Hydra's
message: the available options, a close match, a hint to quote a list the shell split.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import os
from pathlib import Path

from hydra import compose as hydra_compose
from hydra import version as hydra_version
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException, MissingConfigException
from hydra.initialize import get_gh_backup, restore_gh_from_backup
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from catalyst_cli.config.axes import (check_mismatch_override, register_resolvers,
                                      resolve_mismatch)
from catalyst_cli.config.locking import keep_free_joints
from catalyst_cli.config.schema import did_you_mean, validate
from catalyst_cli.errors import BadInput

PROJECT_ROOT = Path(__file__).resolve().parents[2]
_PACKAGE = Path(__file__).resolve().parents[1]
# An installed package carries conf/ and robots/ inside it (setup.py maps them there); a source
# checkout, and so an editable install, keeps them at the top of the repository.
DATA_ROOT = _PACKAGE if (_PACKAGE / "conf").is_dir() else PROJECT_ROOT
CONF_DIR = DATA_ROOT / "conf"
ROBOTS_DIR = DATA_ROOT / "robots"
CONFIG_DIR_ENV = "CATALYST_CONFIG_DIR"  # what --config-dir sets (sweep workers inherit it)
register_resolvers()  # ${per_180s:...} and the others of the trajectory configs (config/axes.py)


def config_dirs() -> tuple[Path, ...]:
    """Where configs are looked up, first match first: the user's folder, then the package's."""
    package = CONF_DIR.resolve()
    given = os.environ.get(CONFIG_DIR_ENV)
    if given:
        user = Path(given).expanduser().resolve()
        if not user.is_dir():
            raise BadInput(f"--config-dir {given}: no such directory")
    else:
        user = (Path.cwd() / "conf").resolve()
    if not user.is_dir() or user == package:
        return (package,)
    return (user, package)


def user_root() -> Path:
    """The folder a user's relative robot paths start from: the parent of their config folder
    (the working directory for ``./conf``)."""
    dirs = config_dirs()
    return dirs[0].parent if len(dirs) > 1 else Path.cwd()


def compose(overrides: tuple[str, ...] | list[str] = ()) -> DictConfig:
    """The validated, resolved config for these Hydra overrides (read-only, shared: do not copy).

    Cached by the overrides, the config folders and the state of their files (``conf_state``):
    editing, adding or removing a file under any of them invalidates every entry.
    """
    dirs = config_dirs()
    return _compose(tuple(overrides), dirs, conf_state(dirs))


def conf_state(dirs: tuple[Path, ...] | None = None) -> tuple:
    """(folder, relative path, mtime in ns, size) of every file of the config folders: the
    compose cache's key. An edit gives a new mtime, so a fresh composition."""
    out = []
    for root in dirs if dirs is not None else config_dirs():
        for folder, _, files in os.walk(root):
            for name in files:
                st = os.stat(os.path.join(folder, name))
                out.append((str(root), os.path.relpath(os.path.join(folder, name), root),
                            st.st_mtime_ns, st.st_size))
    return tuple(sorted(out))


@functools.lru_cache(maxsize=8192)
def _compose(overrides: tuple[str, ...], dirs: tuple[Path, ...], state: tuple) -> DictConfig:
    parsed = parse(overrides)  # syntax errors and sweeps first, with Hydra's own parser
    for o in parsed:
        if o.is_sweep_override():
            raise BadInput(f"{o.input_line!r} is a sweep; run it with -m/--multirun")
    groups = tuple(o.input_line for o in parsed if not _is_value_override(o, dirs))
    values = [o for o in parsed if _is_value_override(o, dirs)]
    raw = copy.deepcopy(_merged(groups, dirs, state))
    try:
        # What Hydra does after merging the defaults list, with Hydra's own function: the
        # value overrides (key=value, +key, ~key) go onto the merged tree in order.
        from hydra._internal.config_loader_impl import ConfigLoaderImpl  # private: hydra 1.3

        check_mismatch_override(values, raw.get("plant") or {}, lambda: _chosen(groups, "plant"))
        ConfigLoaderImpl._apply_overrides_to_config(values, raw)
        keep_free_joints(raw)  # robot.locked_joints: the robot's lists of the free joints alone
        plain = OmegaConf.to_container(raw, resolve=True)
    except BadInput:
        raise
    except (HydraException, OmegaConfBaseException, ValueError) as exc:
        ours = _our_error(exc)  # a resolver's own BadInput, which OmegaConf wraps
        if ours is not None:
            raise ours from None
        raise BadInput(_explain(exc, overrides, dirs)) from exc
    if isinstance(plain.get("plant"), dict):
        plain["plant"] = resolve_mismatch(plain["plant"])
    return validate(plain)


def _chosen(groups: tuple[str, ...], group: str) -> str:
    """The config of ``group`` the group overrides choose (the last), else conf's default."""
    picked = [o.value() for o in parse(groups) if o.key_or_group == group]
    if picked:
        return str(picked[-1])
    defaults = OmegaConf.load(CONF_DIR / "config.yaml").get("defaults", [])
    return next((str(d[group]) for d in defaults if isinstance(d, dict) and group in d), "?")


def _our_error(exc: BaseException) -> BadInput | None:
    """The BadInput an exception was raised from or while handling, if any."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, BadInput):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


@functools.lru_cache(maxsize=512)
def _merged(groups: tuple[str, ...], dirs: tuple[Path, ...], state: tuple) -> DictConfig:
    """Hydra's composition of the defaults list under these group overrides, before the value
    overrides: one Hydra compose per distinct group choice (the slow part, 0.3-0.5 s)."""
    try:
        with _search_path(dirs):
            # Compose without value overrides, then set struct as Hydra does before it applies
            # them (config_loader_impl: struct mode, then _apply_overrides_to_config).
            cfg = hydra_compose("config", overrides=list(groups))
    except (HydraException, OmegaConfBaseException, ValueError) as exc:
        raise BadInput(_explain(exc, groups, dirs)) from exc
    OmegaConf.set_struct(cfg, True)
    return cfg


def _is_value_override(o, dirs: tuple[Path, ...]) -> bool:
    """Whether Hydra treats the override as a config value rather than a group choice (its rule
    is ``repo.group_exists``). Anything that may touch the defaults list counts as a group
    choice, which is always exact (it is then part of one Hydra composition)."""
    key = o.key_or_group
    return (o.package is None and not key.startswith("hydra") and not o.is_sweep_override()
            and not isinstance(o.value(), dict)
            and not any((d / key).is_dir() or (d / key.replace(".", "/")).is_dir()
                        for d in dirs))


@contextlib.contextmanager
def _search_path(dirs: tuple[Path, ...]):
    """Hydra initialised on ``dirs`` in order (``initialize_config_dir`` takes only one).

    Hydra's public initialisers take one config dir; a search path of several needs these two
    private entry points (checked against hydra-core 1.3, pinned ``>=1.3.2,<1.4``).
    """
    from hydra._internal.hydra import Hydra
    from hydra._internal.utils import create_config_search_path

    backup = get_gh_backup()
    hydra_version.setbase("1.3")
    search = create_config_search_path(str(dirs[0]))
    for d in reversed(dirs[1:]):
        search.append("catalyst", f"file://{d}", anchor="main")
    Hydra.create_main_hydra2(task_name="catalyst", config_search_path=search)
    try:
        yield
    finally:
        restore_gh_from_backup(backup)


def parse(overrides) -> list:
    """Parse overrides with Hydra's grammar; BadInput on a syntax error."""
    try:
        return [_parse_one(line) for line in overrides]
    except HydraException as exc:  # the hint needs the neighbouring arguments
        raise BadInput(_split_list_hint(list(overrides)) or _bare_word_hint(list(overrides))
                       or _hydra_lines(exc)) from exc


@functools.lru_cache(maxsize=8192)
def _parse_one(line: str):
    # Each override parses on its own (Hydra's parse_overrides loops over them the same way);
    # planning parses the same few lines hundreds of times.
    return OverridesParser.create().parse_overrides([line])[0]


def expand_sweep(overrides) -> list[list[str]]:
    """Every point of a ``-m`` sweep (``a=1,2 b=x,y`` gives four), with Hydra's basic sweeper."""
    try:
        return _basic_sweeper().split_arguments(parse(overrides), None)[0]
    except HydraException as exc:
        raise BadInput(_hydra_lines(exc)) from exc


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
    """A robot or data path: absolute as given; else relative to the user's folder (the parent
    of their config folder), the working directory, then the package's own files."""
    p = Path(path).expanduser()
    if p.is_absolute():
        return p.resolve()
    for base in (user_root(), Path.cwd()):
        if (base / p).exists():
            return (base / p).resolve()
    return (DATA_ROOT / p).resolve()


# -- messages ------------------------------------------------------------------------------------
def _explain(exc: BaseException, overrides: tuple[str, ...], dirs) -> str:
    """One line from a Hydra or OmegaConf failure, with what the user needs to fix it."""
    if isinstance(exc, MissingConfigException) and exc.missing_cfg_file and exc.options:
        group, _, name = exc.missing_cfg_file.rpartition("/")
        options = sorted(exc.options)
        return (f"{group}={name}: no such {group} config{did_you_mean(name, options)}; "
                f"{_searched(group, dirs)}; Available options: {' '.join(options)}")
    cause = exc.__cause__
    missing = getattr(cause, "full_key", None)
    if "Could not override" in str(exc) and missing and "not in struct" in str(cause):
        parent, _, leaf = str(missing).rpartition(".")
        node = getattr(cause, "parent_node", None)
        keys = [str(k) for k in node.keys()] if isinstance(node, DictConfig) else []
        where = f" in {parent}" if parent else ""
        return f"{missing}: no such key{where}{did_you_mean(leaf, keys)}"
    return _hydra_lines(exc)


def _searched(group: str, dirs) -> str:
    """Where a group's configs were looked for, and how the user's own folder is chosen: a
    config of the user's is missed when the command runs from another folder."""
    where = " and ".join(str(Path(d) / group) for d in dirs)
    return (f"searched {where} (your own configs are found in ./conf of the working "
            f"directory, or in --config-dir DIR or CATALYST_CONFIG_DIR)")


def _hydra_lines(exc: BaseException) -> str:
    """Hydra's message as one line, without its search-path listing and documentation links."""
    text = str(exc).strip() or type(exc).__name__
    kept = []
    for line in text.splitlines():
        if line.startswith("Config search path"):
            break
        if line.strip() and not line.startswith("See https://"):
            kept.append(line.strip())
    return "; ".join(kept)


def _split_list_hint(args: list[str]) -> str | None:
    """A list the shell split at its spaces (``seeds=[0, 1]`` arrives as ``seeds=[0,`` and
    ``1]``): the override as one argument to type instead, or None."""
    for i, arg in enumerate(args):
        depth = sum(arg.count(c) for c in "[{(") - sum(arg.count(c) for c in "]})")
        if "=" not in arg or depth <= 0:
            continue
        parts = [arg]
        for more in args[i + 1:]:
            parts.append(more)
            depth += sum(more.count(c) for c in "[{(") - sum(more.count(c) for c in "]})")
            if depth <= 0:
                break
        if depth > 0 or len(parts) == 1:
            return None
        typed, joined = " ".join(parts), "".join(parts)
        return (f"{typed}: the shell split this list into {len(parts)} arguments at its spaces; "
                f"quote it ('{joined}') or leave out the spaces")
    return None


def _bare_word_hint(args: list[str]) -> str | None:
    """A word without ``=`` (``tiny``): overrides are KEY=VALUE; when the word names a config
    of a group (experiment/tiny.yaml), the override that chooses it. None if every argument
    has its ``=`` (or is a ``~key`` deletion, which needs none)."""
    for arg in args:
        if "=" in arg or arg.startswith("~") or not arg.strip():
            continue
        word = arg.strip()
        groups = sorted({f.parent.name for d in config_dirs() for f in d.glob(f"*/{word}.yaml")})
        if groups:
            return (f"{arg}: overrides are KEY=VALUE; did you mean "
                    f"{' or '.join(f'{g}={word}' for g in groups)}?")
        return (f"{arg}: overrides are KEY=VALUE (e.g. experiment=tiny, stage1.c_max=30); "
                f"`catalyst config STAGE` lists the keys")
    return None
