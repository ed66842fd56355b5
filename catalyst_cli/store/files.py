"""Reading and writing payload files. Every failure becomes one clear error naming the file."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Iterable

import numpy as np
import pandas as pd

from catalyst_cli.errors import BadInput


class CorruptArtifact(BadInput):
    """An artifact file that is missing, truncated, fails its checksum or has the wrong schema."""


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_parquet(frame: pd.DataFrame, path: Path) -> None:
    frame.to_parquet(path, index=False, engine="pyarrow")
    fsync_file(path)


def write_csv(frame: pd.DataFrame, path: Path) -> None:
    frame.to_csv(path, index=False, float_format="%.17g")  # every float round-trips exactly
    fsync_file(path)


def write_figure(fig, path: Path, **savefig) -> None:
    """A Matplotlib figure as ``path`` (its format from the suffix), flushed to disk."""
    fig.savefig(path, **savefig)
    fsync_file(path)


FAILED_STATUSES = ("diverged", "not_collected")  # a row whose metrics may be NaN


def read_parquet(path: Path, columns: Iterable[str] = (), *, finite: bool = True,
                 nan_ok: Iterable[str] = (), nan_failed_only: Iterable[str] = (),
                 empty_ok: bool = False) -> pd.DataFrame:
    """Read a Parquet table, checking that `columns` are present and numeric columns are finite
    (but for the columns named by `nan_ok`, or any ending `_<name>` of them, where NaN is a
    recorded outcome; those of them in `nan_failed_only` may be NaN only in rows whose
    ``status`` is a failure, FAILED_STATUSES); `empty_ok`: a table without rows is an outcome,
    not damage."""
    try:
        frame = pd.read_parquet(path, engine="pyarrow")
    except Exception as exc:  # pyarrow raises several types for a damaged file
        raise CorruptArtifact(f"{path}: unreadable Parquet file ({type(exc).__name__})") from exc
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise CorruptArtifact(f"{path}: missing columns {', '.join(missing)}")
    if frame.empty and not empty_ok:  # reading one would fail far from here
        raise CorruptArtifact(f"{path}: the table has no rows")
    if finite:
        numeric = frame.select_dtypes("number")
        nan_ok = tuple(nan_ok)
        bad = [c for c in numeric.columns if not np.isfinite(numeric[c].to_numpy()).all()
               and not (c in nan_ok or c.endswith(tuple(f"_{n}" for n in nan_ok)))]
        bad += [c for c in numeric.columns if c in nan_ok and np.isinf(numeric[c].to_numpy()).any()]
        if "status" in frame.columns:
            ok = ~frame["status"].isin(FAILED_STATUSES).to_numpy()
            bad += [c for c in numeric.columns if c in tuple(nan_failed_only)
                    and np.isnan(numeric[c].to_numpy()[ok]).any()]
        if bad:
            raise CorruptArtifact(f"{path}: non-finite values in columns {', '.join(bad)}")
    return frame


def write_npz(path: Path, **arrays: np.ndarray) -> None:
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    fsync_file(path)


def read_npz(path: Path, names: Iterable[str] = (), *, finite: bool = True
             ) -> dict[str, np.ndarray]:
    """Read an NPZ file, checking that `names` are present and numeric arrays are finite."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except Exception as exc:
        raise CorruptArtifact(f"{path}: unreadable NPZ file ({type(exc).__name__})") from exc
    missing = [n for n in names if n not in arrays]
    if missing:
        raise CorruptArtifact(f"{path}: missing arrays {', '.join(missing)}")
    if finite:
        bad = [k for k, a in arrays.items()
               if a.dtype.kind in "fc" and not np.isfinite(a).all()]
        if bad:
            raise CorruptArtifact(f"{path}: non-finite values in arrays {', '.join(bad)}")
    return arrays


def write_json(path: Path, obj) -> None:
    """JSON with NaN and infinities written as null (JSON has no spelling for them)."""
    with open(path, "w") as fh:
        json.dump(_finite(obj), fh, indent=2, sort_keys=True, allow_nan=False,
                  default=_json_default)
        fh.write("\n")
    fsync_file(path)


def read_json(path: Path) -> dict:
    try:
        with open(path) as fh:
            return json.load(fh)
    except (OSError, ValueError) as exc:
        raise CorruptArtifact(f"{path}: unreadable JSON ({type(exc).__name__})") from exc


def _finite(obj):
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if np.isfinite(obj) else None
    return obj


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def fsync_file(path: Path) -> None:
    """Flush a written file to disk (every payload write ends with this)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
