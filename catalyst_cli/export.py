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
BLOCKS = ("q", "qd", "qdd")


def check_format(fmt: str) -> None:
    if fmt not in FORMATS:
        raise BadInput(f"--format {fmt!r}: expected one of {', '.join(FORMATS)}")


def export_trajectory(store, job, fmt: str, out: str | None, reporter):
    """Build or reuse the Stage 2 artifact of ``job`` (validated) and write its trajectory;
    returns (Built, path, info)."""
    from catalyst_cli.sim import column_units
    from catalyst_cli.pipeline.runner import Runner

    check_format(fmt)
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
    """The output file: ``out`` (a file, or an existing folder to put the default name in)."""
    if out is None:
        return Path(default).resolve()
    path = Path(out).expanduser()
    if path.is_dir():
        return (path / default).resolve()
    if not path.parent.is_dir():
        raise BadInput(f"--out {out}: folder {path.parent} does not exist")
    return path.resolve()


def _write_atomic(frame, path: Path, fmt: str) -> None:
    """Write next to ``path`` and rename, so a reader never sees half a file."""
    tmp = path.parent / f".{path.name}.{os.getpid()}-{uuid.uuid4().hex[:8]}.tmp"
    try:
        (write_csv if fmt == "csv" else write_parquet)(frame, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
