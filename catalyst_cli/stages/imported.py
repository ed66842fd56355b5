"""Logged hardware data as a collect artifact (`catalyst import-dataset PATH [--robot NAME]`).

The file is a Parquet table with the column names of collect's ``dataset.parquet``: ``t``,
``q<j>``, ``qd<j>``, ``qdd<j>`` and ``tau<j>`` (the compensated torque of Eq. 6) or
``tau_applied<j>`` (the torque the drives applied; then tau = tau_applied − Ĉ(q, q̇)q̇ − ĝ(q)
from the robot's URDF), or both; other columns are ignored. It is checked (names, dtypes, NaN,
a monotone, evenly spaced ``t``, the joint count and range of the robot), then stored as
``collect/<key>/dataset.parquet`` under the config ``dataset=<first 16 hex digits of the file's
sha256>``. Train and evaluate then take it with ``dataset=<that id>`` (and the same ``robot=``).
"""

from __future__ import annotations

import contextlib
import re
from pathlib import Path

import numpy as np
import pandas as pd

from catalyst_cli.errors import BadInput
from catalyst_cli.configured import cad_model, joint_columns, limits, robot_section
from catalyst_cli.store import catalog
from catalyst_cli.store.files import sha256_file

BLOCKS = ("q", "qd", "qdd")
TORQUES = ("tau", "tau_applied")
_JOINT_COLUMN = re.compile(r"^(q|qd|qdd|tau|tau_applied)(\d+)$")
_TIME_RTOL = 1e-6  # spread of dt allowed, relative to dt (the same test as the stages' reader)
# id -> (checked frame, file name), offered to `build` while import-dataset runs the stage
_PENDING: dict[str, tuple[pd.DataFrame, str]] = {}


def dataset_id(path: Path) -> str:
    """The id `dataset=` takes: the first 16 hex digits of the file's sha256."""
    return sha256_file(path)[:16]


def config(cfg) -> dict:
    """What an imported collect artifact's key covers: the file's id and the robot (its files)."""
    return {"dataset": cfg.dataset, "robot": robot_section(cfg)}


def check_dataset(path: Path, cfg) -> pd.DataFrame:
    """The checked table as collect's dataset.parquet (t, q, qd, qdd, tau, tau_applied); BadInput
    naming the file and the first problem."""
    try:
        frame = pd.read_parquet(path, engine="pyarrow")
    except Exception as exc:  # pyarrow raises several types for a missing or damaged file
        raise BadInput(f"{path}: not a readable Parquet file ({type(exc).__name__})") from exc
    robot, dof = cfg.robot.name, len(cfg.robot.q_min)
    beyond = sorted({c for c in map(str, frame.columns) if (m := _JOINT_COLUMN.match(c))
                     and not 1 <= int(m.group(2)) <= dof})
    if beyond:
        raise BadInput(f"{path}: columns {', '.join(beyond)} name joints that robot {robot} "
                       f"(joints 1..{dof}) does not have; pass --robot for another arm")
    torques = [n for n in TORQUES if any(c in frame.columns for c in joint_columns(n, dof))]
    needed = ["t"] + [c for n in (*BLOCKS, *(torques or ["tau"])) for c in joint_columns(n, dof)]
    missing = [c for c in needed if c not in frame.columns]
    if missing:
        raise BadInput(f"{path}: missing columns {', '.join(missing)} (robot {robot} has {dof} "
                       f"joints; give tau<j> or tau_applied<j>)")
    text = [c for c in needed if frame[c].dtype.kind not in "fiu"]
    if text:
        raise BadInput(f"{path}: columns {', '.join(text)} must be numeric, got "
                       f"{', '.join(str(frame[c].dtype) for c in text)}")
    values = frame[needed].to_numpy(dtype=float)
    bad = ~np.isfinite(values)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise BadInput(f"{path}: column {needed[j]} holds NaN or infinity (first at row {i})")
    if len(frame) < 2:
        raise BadInput(f"{path}: {len(frame)} row; a time series needs at least 2")
    t = values[:, 0]
    dt = np.diff(t)
    if dt.min() <= 0:
        k = int(np.argmax(dt <= 0))
        raise BadInput(f"{path}: column t must increase, but row {k + 1} ({t[k + 1]:.6g} s) "
                       f"does not follow row {k} ({t[k]:.6g} s)")
    if dt.max() - dt.min() > _TIME_RTOL * dt.max():
        raise BadInput(f"{path}: column t is not evenly spaced (dt from {dt.min():.6g} to "
                       f"{dt.max():.6g} s); resample the log to one rate first")
    data = {n: frame[joint_columns(n, dof)].to_numpy(dtype=float) for n in (*BLOCKS, *torques)}
    _check_range(path, cfg, data["q"])
    nominal = cad_model(cfg)
    if "tau" not in data or "tau_applied" not in data:
        bias = nominal.bias(data["q"], data["qd"])  # Ĉ(q, q̇)q̇ + ĝ(q) of the CAD model
        if "tau" in data:
            data["tau_applied"] = data["tau"] + bias
        else:
            data["tau"] = data["tau_applied"] - bias
    columns = {"t": t}
    for name in (*BLOCKS, *TORQUES):
        for j, column in enumerate(joint_columns(name, dof)):
            columns[column] = data[name][:, j]
    return pd.DataFrame(columns)


def _check_range(path: Path, cfg, q: np.ndarray) -> None:
    """q inside the robot's range up to collect.range_margin (a log in degrees fails here)."""
    lim, margin = limits(cfg), float(cfg.collect.range_margin)
    low, high = q.min(axis=0), q.max(axis=0)
    for j in range(q.shape[1]):
        for value, limit, past in ((low[j], lim["q_min"][j], low[j] < lim["q_min"][j] - margin),
                                   (high[j], lim["q_max"][j], high[j] > lim["q_max"][j] + margin)):
            if past:
                raise BadInput(f"{path}: q{j + 1} reaches {value:.6g}, beyond robot "
                               f"{cfg.robot.name}'s range limit {limit:.6g} rad by more than "
                               f"collect.range_margin = {margin:g} (angles must be in rad)")


@contextlib.contextmanager
def offered(ident: str, frame: pd.DataFrame, name: str):
    """Offer a checked frame to collect's ``build`` while import-dataset runs the stage."""
    _PENDING[ident] = (frame, name)
    try:
        yield
    finally:
        _PENDING.pop(ident, None)


def build(ctx) -> dict:
    """Collect's build for ``dataset=<id>``: write the frame that import-dataset checked."""
    ident = ctx.cfg.dataset
    pending = _PENDING.get(ident)
    if pending is None:
        raise BadInput(f"dataset={ident} is not in this store for robot {ctx.cfg.robot.name}; "
                       f"register the file first with `catalyst import-dataset PATH --robot "
                       f"{ctx.cfg.robot.name}`")
    frame, source = pending
    catalog.save(ctx.out, "collect.dataset", frame)
    dof = len(ctx.cfg.robot.q_min)
    tau = frame[joint_columns("tau", dof)].to_numpy()
    t = frame["t"].to_numpy()
    return {
        "imported": True,
        "dataset": ident,
        "source": source,
        "rows": int(len(frame)),
        "rate_hz": float(1.0 / (t[1] - t[0])),
        "duration_s": float(t[-1] - t[0]),
        "tau_min": tau.min(axis=0).tolist(),
        "tau_max": tau.max(axis=0).tolist(),
        "tau_range": float(np.ptp(tau, axis=0).max()),
    }
