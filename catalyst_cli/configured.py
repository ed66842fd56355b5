"""Helpers the stages share: robot loading, limits, and reading upstream payloads."""

from __future__ import annotations

import contextlib
import functools
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from catalyst_cli.config import resolve_path
from catalyst_cli.config.compose import user_root
from catalyst_cli.errors import BadInput, CatalystError
from catalyst_cli.store.files import CorruptArtifact, read_parquet, sha256_file


def plain(node):
    """A config node as plain Python containers (what core/ and sim/ take)."""
    return OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node


@contextlib.contextmanager
def core_errors(section: str, error: type[BadInput] = BadInput, keys: str | None = None):
    """Report core's ValueError/TypeError on a config section's values as bad input (exit 2).

    core/ checks its arguments and raises ValueError or TypeError naming the argument
    (``"t_fin (4.0005) must be ..."``); it does not know the config. The stage wraps its core
    calls in this: a message that starts with an argument name gets the config prefix ``keys``
    (default: ``section``, if it is a plain name), so it names the key (``trajectory.t_fin``);
    any other message is prefixed with ``section``.
    """
    try:
        yield
    except CatalystError:
        raise
    except (ValueError, TypeError) as exc:
        text = str(exc)
        prefix = keys if keys is not None else (section if section.isidentifier() else None)
        if prefix and re.match(r"[a-z][a-z0-9_]* \(", text):
            raise error(f"{prefix}.{text}") from exc
        raise error(f"{section}: {text}") from exc


PAPER_ROBOT = "yaw_pitch_pitch"  # the arm the paper's numbers are for


def is_paper_arm(cfg) -> bool:
    """Whether the report is for the paper's arm, whose numbers the paper prints: the robot of
    that name with every joint free (a held joint makes another arm of it)."""
    return cfg.robot.name == PAPER_ROBOT and not cfg.robot.get("locked_joints")


def robot_section(cfg: DictConfig) -> dict:
    """The robot config plus the sha256 of its files, so editing a URDF changes every key."""
    section = OmegaConf.to_container(cfg.robot, resolve=True)
    for kind in ("urdf", "mjcf"):
        section[f"{kind}_sha256"] = sha256_file(robot_file(cfg, kind))
    check_robot_limits(cfg)
    return section


def robot_file(cfg: DictConfig, kind: str) -> Path:
    """The robot's ``urdf`` or ``mjcf`` file, resolved; BadInput if it is nowhere.

    A relative path that resolves nowhere is named where the user's own files go (beside their
    conf/): the last place looked, inside the package, is not where they would put it.
    """
    given = str(cfg.robot[kind])
    path = resolve_path(given)
    if path.is_file():
        return path
    if Path(given).expanduser().is_absolute():
        raise BadInput(f"robot file {path}: no such file (robot.{kind})")
    raise BadInput(f"robot file {user_root() / given}: no such file (robot.{kind} = {given}, "
                   "relative to the folder that holds conf/)")


def check_robot_files(cfg: DictConfig) -> None:
    """Both robot files exist, are physically valid and describe the same robot
    (``sim.agreement``); BadInput naming the first problem. Cached by the files' contents."""
    from catalyst_cli.sim.agreement import check_files_agree

    check_files_agree(robot_file(cfg, "urdf"), robot_file(cfg, "mjcf"))


def check_robot_limits(cfg: DictConfig) -> None:
    """Each robot file is valid and has the config's joints, the two agree
    (:func:`check_robot_files`), the config's range of motion lies inside their joint ranges
    and its velocity limits inside the URDF's; BadInput naming the joint, the limit and the
    file value.

    Run when a key is computed, so a command refuses before it builds anything.
    """
    models = {kind: _robot_model(cfg, kind) for kind in ("urdf", "mjcf")}  # each valid, dof
    check_robot_files(cfg)
    r, tol = cfg.robot, 1e-9
    for model in models.values():
        for j, joint in enumerate(model.joint_names):
            lo, hi = model.q_range[j]
            for key, value, side, bound, outside in (
                    ("q_min", r.q_min[j], "lower", lo, r.q_min[j] < lo - tol),
                    ("q_max", r.q_max[j], "upper", hi, r.q_max[j] > hi + tol)):
                if outside:
                    raise BadInput(f"robot.{key}[{j + 1}] = {value:g} is beyond joint "
                                   f"{joint}'s {side} limit {bound:g} in {model.path}")
    model = _robot_model(cfg, "urdf")
    for j, joint in enumerate(model.joint_names):
        velocity = _urdf_velocities(model.path).get(joint)
        if velocity and r.qd_max[j] > velocity + tol:  # a URDF velocity of 0 means "not given"
            raise BadInput(f"robot.qd_max[{j + 1}] = {r.qd_max[j]:g} exceeds joint {joint}'s "
                           f"velocity limit {velocity:g} in {model.path}")


@functools.lru_cache(maxsize=8)
def _urdf_velocities(path: str) -> dict[str, float]:
    joints = ET.parse(path).getroot().iter("joint")
    return {j.get("name"): float(j.find("limit").get("velocity", 0)) for j in joints
            if j.find("limit") is not None}


@functools.lru_cache(maxsize=8)
def _load(path: str, locked: tuple = ()):
    from catalyst_cli.sim import RobotModel

    return RobotModel.from_file(path, dict(locked))


def locked_joints(cfg: DictConfig) -> tuple[tuple[int, float], ...]:
    """robot.locked_joints as ((joint, angle), ...), 1-based joints; () when every joint is free."""
    locked = cfg.robot.get("locked_joints") or {}
    return tuple((int(j), float(a)) for j, a in locked.items())


def make_plant(cfg: DictConfig):
    """The simulated plant: the robot's MJCF with conf/plant's effects and the locked joints
    fixed, its motors limited to the URDF's effort."""
    from catalyst_cli.sim import Plant, PlantSpec

    return Plant(robot_file(cfg, "mjcf"), PlantSpec.from_dict(plain(cfg.plant)),
                 dict(locked_joints(cfg)), effort=effort_limits(str(robot_file(cfg, "urdf"))))


@functools.lru_cache(maxsize=8)
def effort_limits(urdf: str) -> dict[str, float]:
    """The URDF's effort limit per joint (inf: none given, named once on stderr per file)."""
    from catalyst_cli.sim import urdf_effort_limits

    limits = urdf_effort_limits(urdf)
    free = sorted(name for name, v in limits.items() if not np.isfinite(v))
    if free:
        print(f"warning: {urdf}: joint(s) {', '.join(free)} state no effort limit; their "
              "motors are unlimited", file=sys.stderr)
    return limits


def run_outcome(runs: list[dict], joint_names: list[str], names: list[str] | None = None
                ) -> dict:
    """The summary fields of a stage's control runs (``run_*`` outputs): ``status``
    (``diverged`` if any run diverged, else ``saturated`` if any step was clipped, else ``ok``)
    and ``saturation``, per joint the fraction of control steps clipped at the effort limit.

    ``diverged_at_s`` and ``diverged_joint`` say where a run diverged: scalars (None when it
    did not) for one unnamed run (collect), lists beside ``diverged_references`` (empty when
    none did) when the runs are named (evaluate).
    """
    dof = len(joint_names)
    steps = sum(len(r["clipped"]) for r in runs)
    clipped = sum((r["clipped"].sum(axis=0) for r in runs), np.zeros(dof))
    out = {"status": "ok", "saturation": (clipped / max(steps, 1)).tolist()}
    if clipped.any():
        out["status"] = "saturated"
    if names is None:
        out.update(diverged_at_s=None, diverged_joint=None)
    else:
        out.update(diverged_references=[], diverged_at_s=[], diverged_joint=[])
    diverged = [(i, r["divergence"]) for i, r in enumerate(runs) if r["divergence"] is not None]
    if diverged:
        out["status"] = "diverged"
        if names is None:
            out["diverged_at_s"] = round(diverged[0][1].t, 6)
            out["diverged_joint"] = diverged[0][1].joint
        else:
            out["diverged_references"] = [names[i] for i, _ in diverged]
            out["diverged_at_s"] = [round(d.t, 6) for _, d in diverged]
            out["diverged_joint"] = [d.joint for _, d in diverged]
    return out


def cad_model(cfg: DictConfig):
    """The nominal (CAD) model, from the robot's URDF; checked against the config's joints."""
    return _robot_model(cfg, "urdf")


def _robot_model(cfg: DictConfig, kind: str):
    model = _load(str(robot_file(cfg, kind)), locked_joints(cfg))
    if model.dof != len(cfg.robot.q_min):
        raise BadInput(f"robot.{kind} has {model.dof} joints but robot.q_min lists "
                       f"{len(cfg.robot.q_min)}")
    return model


def check_plant(cfg: DictConfig) -> None:
    """The plant's files and effects are valid for this robot (BadInput otherwise)."""
    from catalyst_cli.sim import PlantSpec

    cad_model(cfg)
    PlantSpec.from_dict(plain(cfg.plant))
    _load(str(robot_file(cfg, "mjcf")), locked_joints(cfg))


def limits(cfg: DictConfig) -> dict[str, np.ndarray]:
    r = cfg.robot
    return {k: np.asarray(r[k], dtype=float) for k in ("q_min", "q_max", "qd_max", "qdd_max")}


def rest_pose(cfg: DictConfig) -> np.ndarray:
    """Where every training trajectory and test reference starts and ends at rest: the centre
    of each joint's range, shape (dof,).

    core/'s trajectory families rest at q = 0 and need q_min < 0 < q_max. The paper's ranges
    straddle 0 symmetrically; a real arm's need not (the Panda's joint 4 lies in [-3.07, -0.07]).
    So the stages hand core the limits relative to this pose (``centred_limits``) and add it to
    the q it returns: a trajectory then rests at the centre and keeps its full margin to both
    ends (docs/choices.md). On a symmetric range the pose is 0 and nothing changes.
    """
    lim = limits(cfg)
    return (lim["q_min"] + lim["q_max"]) / 2


def centred_limits(cfg: DictConfig) -> dict[str, np.ndarray]:
    """``limits`` with the range relative to ``rest_pose`` (what core's families take)."""
    lim, rest = limits(cfg), rest_pose(cfg)
    if not np.any(rest):
        return lim
    return {**lim, "q_min": lim["q_min"] - rest, "q_max": lim["q_max"] - rest}


def joint_columns(prefix: str, dof: int) -> list[str]:
    return [f"{prefix}{j}" for j in range(1, dof + 1)]


def state_frame(t: np.ndarray, **blocks: np.ndarray) -> pd.DataFrame:
    """A frame with ``t`` then ``<name><j>`` columns for each (n, dof) block, in order."""
    cols = {"t": t}
    for name, block in blocks.items():
        for j in range(block.shape[1]):
            cols[f"{name}{j + 1}"] = block[:, j]
    return pd.DataFrame(cols)


def read_states(path: Path, dof: int, names: tuple[str, ...]) -> tuple[np.ndarray, dict]:
    """Read ``t`` and the (n, dof) blocks ``names`` from a Parquet table, checking columns."""
    columns = ["t"] + [c for n in names for c in joint_columns(n, dof)]
    frame = read_parquet(path, columns)
    text = [c for c in columns if not pd.api.types.is_numeric_dtype(frame[c])]
    if text:
        raise CorruptArtifact(f"{path}: columns {', '.join(text)} are not numeric")
    if len(frame) < 2:
        raise CorruptArtifact(f"{path}: {len(frame)} row; a time series needs at least 2")
    t = frame["t"].to_numpy(dtype=float)
    dt = np.diff(t)
    if dt.min() <= 0 or dt.max() - dt.min() > 1e-6 * dt.max():
        raise CorruptArtifact(f"{path}: column t is not evenly spaced and increasing "
                              f"(dt from {dt.min():.6g} to {dt.max():.6g} s)")
    return t, {n: frame[joint_columns(n, dof)].to_numpy(dtype=float) for n in names}


def check_within_limits(path: Path, cfg: DictConfig, blocks: dict[str, np.ndarray]) -> None:
    """A reference trajectory stays inside the robot's rate limits and, up to
    ``collect.range_margin`` (where the plant counts divergence), its range (CorruptArtifact).

    The rate tolerance (1e-6 of each limit) only absorbs round-off: every Stage 2 family meets
    those limits with a margin. The range gets the margin because an OPCET with
    ``trajectory.q_hard=false`` (the paper's soft l_r alone) may overshoot it slightly.
    """
    lim = limits(cfg)
    margin = float(cfg.collect.range_margin)
    bounds = {"q": (lim["q_min"], lim["q_max"], "q_min", "q_max", margin,
                    f" by more than collect.range_margin = {margin:g}"),
              "qd": (-lim["qd_max"], lim["qd_max"], "qd_max", "qd_max", 0.0, ""),
              "qdd": (-lim["qdd_max"], lim["qdd_max"], "qdd_max", "qdd_max", 0.0, "")}
    for name, x in blocks.items():
        lo, hi, lo_name, hi_name, slack, why = bounds[name]
        tol = slack + 1e-6 * np.maximum(np.abs(lo), np.abs(hi))
        low, high = x.min(axis=0), x.max(axis=0)
        for j in range(x.shape[1]):
            for past, value, limit, key in ((low[j] < lo[j] - tol[j], low[j], lo[j], lo_name),
                                            (high[j] > hi[j] + tol[j], high[j], hi[j], hi_name)):
                if past:
                    raise CorruptArtifact(f"{path}: {name}{j + 1} reaches {value:.6g}, beyond "
                                          f"robot.{key}[{j}] = {limit:.6g}{why}")
