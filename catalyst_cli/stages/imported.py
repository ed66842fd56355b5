"""Logged hardware data as a collect artifact (`catalyst import-dataset PATH [OVERRIDES]`).

The file is CSV or Parquet, told apart by its content (Parquet begins with ``PAR1``), not its
name. Columns are named as in collect's ``dataset.parquet`` (``t``, ``q<j>``, ``qd<j>``,
``qdd<j>``, ``tau<j>``, ``tau_applied<j>``) or as `catalyst export` names them, with the unit in
brackets (``t [s]``, ``q1 [rad]``, ``tau1 [N m]``), in any usual spelling of that unit
(``Nm``, ``N·m``, ``rad/s²``, ``rad s^-1``: stages/log_units.py); a different unit (``deg``,
``mNm``) is refused, never converted. ``tau`` is the compensated torque of Eq. 6,
``tau_applied`` the torque the drives applied (then tau = tau_applied − Ĉ(q, q̇)q̇ − ĝ(q) from
the robot's URDF); either or both. A log without ``qd`` or ``qdd`` gets them from ``q`` by the
zero-phase differentiator of core/differentiate.py at ``dataset_cutoff_hz``. Other columns are
ignored. The table is checked (names, units, dtypes, NaN, a monotone ``t`` evenly spaced up to a
logger's jitter, the joint count and range of the robot), then stored as
``collect/<key>/dataset.parquet`` under the config ``dataset=<first 16 hex digits of the file's
sha256>``. Train and evaluate then take it with ``dataset=<that id>`` and the same overrides.
"""

from __future__ import annotations

import contextlib
import re
from pathlib import Path

import numpy as np
import pandas as pd

from catalyst_cli.core import differentiate
from catalyst_cli.errors import BadInput
from catalyst_cli.configured import cad_model, joint_columns, limits, robot_section
from catalyst_cli.stages.log_units import same_unit
from catalyst_cli.store import catalog
from catalyst_cli.store.files import sha256_file

BLOCKS = ("q", "qd", "qdd")
DERIVABLE = ("qd", "qdd")  # from q, when the log has none of the block's columns
TORQUES = ("tau", "tau_applied")
_JOINT_COLUMN = re.compile(r"^(q|qd|qdd|tau|tau_applied)(\d+)$")
# a column as collect names it (``q1``) or as export does (``q1 [rad]``)
_NAMED = re.compile(r"^\s*(t|(?:q|qd|qdd|tau|tau_applied)\d+)\s*(?:\[\s*(.*?)\s*\])?\s*$")
# A logger's time stamps: float32 at 1 kHz is off by up to one float32 step (3e-5 s at 256-512 s),
# and a real-time loop's clock jitters by some 10 us. Each step may differ from the median step by
# STEP_RTOL of it, and each stamp from the least-squares line of t against the row number by half
# a step (a dropped sample, a second rate or a drifting clock fails one or the other).
STEP_RTOL = 0.1
GRID_ATOL_STEPS = 0.5
_EVEN_RTOL = 1e-6  # a t this even is stored as logged; a jittery one as its uniform grid
# id -> (checked frame, file name, what was derived), offered to `build` while import-dataset
# runs the stage
_PENDING: dict[str, tuple[pd.DataFrame, str, dict]] = {}
CUTOFF_KEY = "dataset_cutoff_hz"


def dataset_id(path: Path) -> str:
    """The id `dataset=` takes: the first 16 hex digits of the file's sha256."""
    return sha256_file(path)[:16]


def config(cfg) -> dict:
    """What an imported collect artifact's key covers: the file's id, the robot (its files) and
    the cutoff a missing q̇ or q̈ is derived at."""
    return {"dataset": cfg.dataset, "robot": robot_section(cfg),
            CUTOFF_KEY: float(cfg[CUTOFF_KEY])}


def read_log(path: Path) -> pd.DataFrame:
    """The log as a frame, Parquet or CSV by its first bytes; BadInput if neither reads."""
    with open(path, "rb") as f:
        head = f.read(4)
    if head == b"PAR1":
        try:
            return pd.read_parquet(path, engine="pyarrow")
        except Exception as exc:  # pyarrow raises several types for a damaged file
            raise BadInput(f"{path}: not a readable Parquet file ({type(exc).__name__})") from exc
    try:
        return pd.read_csv(path, encoding="utf-8-sig")  # a spreadsheet's byte-order mark too
    except (UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise BadInput(f"{path}: neither a Parquet file nor readable CSV "
                       f"({type(exc).__name__})") from exc


def _units(nominal) -> dict[str, str]:
    """Export's unit of every column collect names: t, then q, qd, qdd, tau, tau_applied."""
    from catalyst_cli.sim import column_units

    dof = nominal.dof
    units = column_units(nominal)  # [q, qd, qdd, tau], dof entries each
    out = {"t": "s"}
    for b, block in enumerate((*BLOCKS, "tau", "tau_applied")):
        for j, column in enumerate(joint_columns(block, dof)):
            out[column] = units[min(b, 3) * dof + j]
    return out


def _plain_names(path: Path, frame: pd.DataFrame, robot: str, dof: int, nominal) -> pd.DataFrame:
    """``frame`` with export's names (``q1 [rad]``) as collect's (``q1``), units checked; columns
    of no known name are left as they are."""
    named = {}
    for column in map(str, frame.columns):
        m = _NAMED.match(column)
        if m:
            named[column] = (m.group(1), m.group(2))
    beyond = sorted({name for name, _ in named.values() if (m := _JOINT_COLUMN.match(name))
                     and not 1 <= int(m.group(2)) <= dof})
    if beyond:
        raise BadInput(f"{path}: columns {', '.join(beyond)} name joints that robot {robot} "
                       f"(joints 1..{dof}) does not have; pass --robot for another arm")
    units = _units(nominal)
    seen: dict[str, str] = {}
    for column, (name, unit) in named.items():
        if name in seen:
            raise BadInput(f"{path}: columns '{seen[name]}' and '{column}' both give {name}")
        seen[name] = column
        if unit is not None and not same_unit(unit, units[name]):
            raise BadInput(f"{path}: column '{column}' is in {unit or 'no unit'}; import takes "
                           f"{name} in {units[name]} (as export writes it), convert it first")
    return frame.rename(columns={c: name for c, (name, _) in named.items()})


def check_dataset(path: Path, cfg) -> tuple[pd.DataFrame, dict]:
    """The checked table as collect's dataset.parquet (t, q, qd, qdd, tau, tau_applied), and
    what was derived (``derived``, ``derivative_cutoff_hz``, ``dt_spread_s``); BadInput naming
    the file and the first problem."""
    frame = read_log(path)
    robot, dof = cfg.robot.name, len(cfg.robot.q_min)
    nominal = cad_model(cfg)
    frame = _plain_names(path, frame, robot, dof, nominal)
    present = set(map(str, frame.columns))
    torques = [n for n in TORQUES if any(c in present for c in joint_columns(n, dof))]
    derived = [n for n in DERIVABLE if not any(c in present for c in joint_columns(n, dof))]
    kept = [n for n in BLOCKS if n not in derived]
    needed = ["t"] + [c for n in (*kept, *(torques or ["tau"])) for c in joint_columns(n, dof)]
    missing = [c for c in needed if c not in present]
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
    t, spread = _even_time(path, values[:, 0])
    data = {n: frame[joint_columns(n, dof)].to_numpy(dtype=float) for n in (*kept, *torques)}
    _check_range(path, cfg, data["q"])
    cutoff = float(cfg[CUTOFF_KEY])
    if derived:
        data.update(_derive(path, data["q"], t, cutoff, derived))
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
    info = {"derived": derived, "derivative_cutoff_hz": cutoff if derived else None,
            "derivative": (f"zero-phase Butterworth low-pass (order {differentiate.ORDER}, "
                           f"forwards and backwards) of q, then central differences"
                           if derived else None),
            "dt_spread_s": spread}
    return pd.DataFrame(columns), info


def _even_time(path: Path, t: np.ndarray) -> tuple[np.ndarray, float]:
    """``t`` checked as increasing and evenly spaced up to a logger's jitter (STEP_RTOL,
    GRID_ATOL_STEPS), and the spread of its steps; a jittery ``t`` is returned as the uniform
    grid fitted to its stamps, which the stages assume."""
    dt = np.diff(t)
    if dt.min() <= 0:
        k = int(np.argmax(dt <= 0))
        raise BadInput(f"{path}: column t must increase, but row {k + 1} ({t[k + 1]:.6g} s) "
                       f"does not follow row {k} ({t[k]:.6g} s)")
    spread = float(dt.max() - dt.min())
    if spread <= _EVEN_RTOL * dt.max():
        return t, spread
    median = float(np.median(dt))
    if np.abs(dt - median).max() > STEP_RTOL * median:
        raise BadInput(f"{path}: column t is not evenly spaced (dt from {dt.min():.6g} to "
                       f"{dt.max():.6g} s, beyond {STEP_RTOL:.0%} of the median "
                       f"{median:.6g} s); resample the log to one rate first")
    k = np.arange(len(t))
    step, start = np.polyfit(k, t, 1)  # the logger's rate, from every stamp, not two
    grid = start + k * step
    off = np.abs(t - grid)
    if off.max() > GRID_ATOL_STEPS * step:
        k = int(np.argmax(off))
        raise BadInput(f"{path}: column t drifts from one rate: row {k} ({t[k]:.6g} s) is "
                       f"{off[k]:.3g} s off the even grid of step {step:.6g} s (more than half "
                       f"a step); resample the log to one rate first")
    return grid, spread


def _derive(path: Path, q: np.ndarray, t: np.ndarray, cutoff: float,
            derived: list[str]) -> dict[str, np.ndarray]:
    """The blocks ``derived`` (qd and/or qdd) from q by the zero-phase differentiator."""
    dt = float(t[1] - t[0])
    try:
        differentiate.check_cutoff(cutoff, 1.0 / dt)
    except ValueError as exc:
        raise BadInput(f"{CUTOFF_KEY}={cutoff:g}: {exc}; the log's rate is "
                       f"{1.0 / dt:.6g} Hz") from exc
    if len(q) < differentiate.min_samples():
        raise BadInput(f"{path}: {len(q)} rows; deriving {' and '.join(derived)} from q "
                       f"needs at least {differentiate.min_samples()}")
    qd, qdd = differentiate.derivatives(q, dt, cutoff)
    return {name: block for name, block in (("qd", qd), ("qdd", qdd)) if name in derived}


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
def offered(ident: str, frame: pd.DataFrame, name: str, info: dict):
    """Offer a checked frame to collect's ``build`` while import-dataset runs the stage."""
    _PENDING[ident] = (frame, name, info)
    try:
        yield
    finally:
        _PENDING.pop(ident, None)


def build(ctx) -> dict:
    """Collect's build for ``dataset=<id>``: write the frame that import-dataset checked."""
    ident = ctx.cfg.dataset
    pending = _PENDING.get(ident)
    if pending is None:
        raise BadInput(f"dataset={ident} is not in this store for robot {ctx.cfg.robot.name} "
                       f"at {CUTOFF_KEY}={float(ctx.cfg[CUTOFF_KEY]):g}; register the file first "
                       f"with `catalyst import-dataset PATH --robot {ctx.cfg.robot.name}`")
    frame, source, info = pending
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
        **info,
    }
