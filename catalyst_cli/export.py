"""`catalyst export trajectory=NAME --format csv|parquet`: a training trajectory for a real robot.

The Stage 2 artifact (built first if missing) is written at its own sampling rate with the unit
in every column name (``t [s]``, ``q1 [rad]``, ``qd1 [rad/s]``, ``qdd1 [rad/s^2]``), so a
controller on the hardware can play it back and log what collect would have recorded.
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path

from catalyst_cli.errors import BadInput
from catalyst_cli.configured import cad_model, joint_columns, read_states
from catalyst_cli.store.files import write_csv, write_parquet

FORMATS = ("csv", "parquet")
SUFFIXES = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet"}
BLOCKS = ("q", "qd", "qdd")


def check_format(fmt: str) -> None:
    if fmt not in FORMATS:
        raise BadInput(f"--format {fmt!r}: expected one of {', '.join(FORMATS)}")


def choose_format(fmt: str | None, out: str | None) -> str:
    """The format: ``--format`` if given, else the one ``--out``'s suffix names, else csv. A
    suffix naming the other format is refused, so x.csv never holds Parquet, and so is an
    ``--out`` with no suffix that is not a folder (see `_check_named`)."""
    named = None
    if out is not None and not _is_folder(out):
        named = SUFFIXES.get(Path(out).suffix.lower())
    if fmt is not None:
        check_format(fmt)
        if named is not None and named != fmt:
            raise BadInput(f"--out {out}: its suffix {Path(out).suffix} says {named}, but "
                           f"--format is {fmt}; name the file .{fmt} or drop --format")
    chosen = fmt or named or "csv"
    _check_named(out, chosen)
    return chosen


def _check_named(out: str | None, fmt: str) -> None:
    """``--out newdir`` (no suffix, no such folder) is refused: the user most likely meant a
    folder, and a file named ``newdir`` holding CSV would go unnoticed as one."""
    if out is None or _is_folder(out) or Path(out).suffix:
        return
    raise BadInput(f"--out {out}: not a folder and no file suffix; write {out}/ for a folder "
                   f"or {out}.{fmt} for a file")


def _is_folder(out: str) -> bool:
    """``--out DIR/`` (a trailing separator) or an existing folder: write into it."""
    return out.endswith(("/", os.sep)) or Path(out).expanduser().is_dir()


def export_trajectory(store, job, fmt: str | None, out: str | None, reporter):
    """Build or reuse the Stage 2 artifact of ``job`` (validated) and write its trajectory;
    returns (Built, path, info)."""
    from catalyst_cli.sim import column_units
    from catalyst_cli.pipeline.runner import Runner

    fmt = choose_format(fmt, out)
    cfg = job.cfg
    name = cfg.trajectory.name
    runner = Runner(store, reporter)
    path = _target(out, f"trajectory-{name}-{runner.key(job)}.{fmt}")
    built = runner.ensure(job)
    nominal = cad_model(cfg)
    t, blocks = read_states(built.path / "trajectory.parquet", nominal.dof, BLOCKS)
    units = column_units(nominal)  # [q, qd, qdd, tau] units, dof entries each
    columns = {"t [s]": t}
    for b, block in enumerate(BLOCKS):
        for j, column in enumerate(joint_columns(block, nominal.dof)):
            columns[f"{column} [{units[b * nominal.dof + j]}]"] = blocks[block][:, j]
    import pandas as pd

    _write_atomic(pd.DataFrame(columns), path, fmt)
    dt = float(t[1] - t[0])
    return built, path, {"name": name, "rows": len(t), "rate_hz": 1.0 / dt,
                         "duration_s": float(t[-1] - t[0])}


def _target(out: str | None, default: str) -> Path:
    """The output file: ``out`` (a file, or a folder to put the default name in: one that
    exists, or ``DIR/`` whose parent exists; it is made when the file is written)."""
    if out is None:
        return Path(default).resolve()
    path = Path(out).expanduser()
    if _is_folder(out):
        if not path.is_dir() and not path.parent.is_dir():
            raise BadInput(f"--out {out}: folder {path.parent} does not exist")
        if path.exists() and not path.is_dir():
            raise BadInput(f"--out {out}: {path} is a file, not a folder")
        return (path / default).resolve()
    if not path.parent.is_dir():
        raise BadInput(f"--out {out}: folder {path.parent} does not exist")
    return path.resolve()


def _write_atomic(frame, path: Path, fmt: str) -> None:
    """Write next to ``path`` and rename, so a reader never sees half a file."""
    path.parent.mkdir(exist_ok=True)  # --out DIR/ names a folder that may not exist yet
    tmp = path.parent / f".{path.name}.{os.getpid()}-{uuid.uuid4().hex[:8]}.tmp"
    try:
        (write_csv if fmt == "csv" else write_parquet)(frame, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
