"""Checking, flooring, reading and writing the arrays of a GMR model (the train `model.npz`).

The file holds ``weights (C,)``, ``means (C, D)``, ``covariances (C, D, D)`` and the scalar
``n_inputs``, in physical units, over ``[x, y]`` with x the first ``n_inputs`` columns, and
optionally the metadata strings ``robot`` (scalar), ``joint_names (dof,)``, ``units (D,)`` (the
unit of each column of [x, y]), ``output`` (scalar: what the prediction means), ``kind``
("pplm") and ``target`` ("paper": Eq. 6's compensated torque). Files written
before the metadata existed hold only the four arrays and still load. No pickle.

Writing: `model_arrays` gives the file's arrays; the artifact store writes them with its own
atomic, fsynced NPZ writer (core/ never writes artifacts). `write_model` is the plain writer
behind `PPLM.save` for files outside the store.
"""

from __future__ import annotations

import numbers
import warnings
from pathlib import Path

import numpy as np


MODEL_KEYS = ("weights", "means", "covariances", "n_inputs")
METADATA_KEYS = ("robot", "joint_names", "units", "output", "kind", "target")
SCALAR_KEYS = ("robot", "output", "kind", "target")
_SIMPLEX_TOL = 1e-6  # |sum(weights) - 1|; loose enough for weights written as float32 elsewhere
_SYMMETRY_TOL = 1e-10  # max |S - S^T| relative to max |S|, per component


class FlooredCovarianceWarning(UserWarning):
    """An input block Sigma_k^xx was near-singular and its eigenvalues were floored."""


def check_finite(A: np.ndarray, name: str, feature_names=None) -> None:
    """Raise ValueError naming the first column of the 2-D array A that holds NaN or infinity."""
    total = A.sum()  # NaN and inf propagate, so a finite sum is the cheap common case
    if np.isfinite(total) or A.size == 0:
        return
    bad = ~np.isfinite(A)
    if not bad.any():
        return  # the sum overflowed; every entry is finite
    j = int(np.flatnonzero(bad.any(axis=0))[0])
    i = int(np.flatnonzero(bad[:, j])[0])
    label = f"column {j}" if feature_names is None else f"column {j} ({feature_names[j]!r})"
    raise ValueError(f"{name} {label} contains NaN or infinity (first at row {i}, value {A[i, j]})")


def validate_arrays(weights, means, covariances, n_inputs, source: str):
    """Check a mixture's arrays and return them as float64 (covariances exactly symmetrised).

    weights (C,) on the simplex; means (C, D); covariances (C, D, D) symmetric positive definite;
    n_inputs an integer in [1, D - 1]. Raises ValueError starting with `source`.
    """
    arrays = {}
    for name, value in (("weights", weights), ("means", means), ("covariances", covariances)):
        a = np.asarray(value)
        if a.dtype.kind not in "fiu":
            raise ValueError(f"{source}: {name} must be a real numeric array, got dtype {a.dtype}")
        arrays[name] = a.astype(np.float64)
    w, mu, cov = arrays["weights"], arrays["means"], arrays["covariances"]
    if w.ndim != 1 or w.size == 0:
        raise ValueError(f"{source}: weights must have shape (C,) with C >= 1, got {w.shape}")
    C = w.size
    if mu.ndim != 2 or mu.shape[0] != C or mu.shape[1] < 2:
        raise ValueError(f"{source}: means must have shape (C={C}, D>=2), got {mu.shape}")
    D = mu.shape[1]
    if cov.shape != (C, D, D):
        raise ValueError(f"{source}: covariances must have shape {(C, D, D)}, got {cov.shape}")
    dx = _check_n_inputs(n_inputs, D, source)
    for name, a in (("weights", w), ("means", mu), ("covariances", cov)):
        if not np.isfinite(a).all():
            idx = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
            raise ValueError(f"{source}: {name}{list(idx)} is not finite ({a[idx]})")
    if (w < 0).any() or abs(w.sum() - 1.0) > _SIMPLEX_TOL:
        raise ValueError(f"{source}: weights must be non-negative and sum to 1 "
                       f"(min {w.min():.3g}, sum {w.sum():.12g})")
    asym = np.abs(cov - cov.transpose(0, 2, 1)).max(axis=(1, 2))
    size = np.abs(cov).max(axis=(1, 2))
    bad = np.flatnonzero(asym > _SYMMETRY_TOL * size)
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"{source}: covariances[{k}] is not symmetric "
                       f"(max |S - S^T| = {asym[k]:.3g}, max |S| = {size[k]:.3g})")
    cov = 0.5 * (cov + cov.transpose(0, 2, 1))
    for k in range(C):
        try:
            np.linalg.cholesky(cov[k])
        except np.linalg.LinAlgError:
            raise ValueError(f"{source}: covariances[{k}] is not positive definite") from None
    return w, mu, cov, dx


def _check_n_inputs(n_inputs, D: int, source: str) -> int:
    a = np.asarray(n_inputs)
    if a.ndim != 0 or a.dtype.kind not in "fiu" or not np.isfinite(a) or float(a) != int(a):
        raise ValueError(f"{source}: n_inputs must be a scalar integer, got {n_inputs!r}")
    dx = int(a)
    if not 1 <= dx <= D - 1:
        raise ValueError(f"{source}: n_inputs ({dx}) must lie in [1, D - 1] = [1, {D - 1}]")
    return dx


def floor_input_blocks(cov: np.ndarray, n_inputs: int, eig_floor: float, source: str):
    """Raise near-zero eigenvalues of each input block Sigma_k^xx; returns (cov, floored list).

    The test is scale-free: eigenvalues of the correlation matrix R_k = D^-1/2 Sigma_k^xx D^-1/2
    below `eig_floor` are raised to 2 * eig_floor (twice, so that checking the result again, e.g.
    after save and load, changes nothing). Adding a PSD matrix to the x block keeps the joint
    covariance positive definite. Warns FlooredCovarianceWarning naming the components.
    """
    if not (isinstance(eig_floor, numbers.Real) and 0 <= eig_floor < 0.5):
        raise ValueError(f"eig_floor ({eig_floor!r}) must be a real number in [0, 0.5)")
    dx = n_inputs
    floored, smallest = [], []
    if eig_floor == 0:
        return cov, floored
    cov = cov.copy()
    for k in range(cov.shape[0]):
        S = cov[k, :dx, :dx]
        d = np.sqrt(np.diagonal(S))
        if not np.all(d > 0):
            raise ValueError(f"{source}: input block of covariances[{k}] has a zero variance")
        lam, V = np.linalg.eigh(S / np.outer(d, d))
        if lam[0] >= eig_floor:
            continue
        lam = np.maximum(lam, 2.0 * eig_floor)
        S_new = (V * lam) @ V.T * np.outer(d, d)
        cov[k, :dx, :dx] = 0.5 * (S_new + S_new.T)
        floored.append(k)
        smallest.append(lam[0])
    if floored:
        warnings.warn(f"{source}: input covariance of component(s) {floored} is near-singular "
                      f"(correlation eigenvalue below eig_floor={eig_floor:g}); eigenvalues "
                      f"raised to {2 * eig_floor:g}", FlooredCovarianceWarning, stacklevel=4)
    return cov, floored


def model_arrays(weights, means, covariances, n_inputs: int, metadata=None) -> dict:
    """The arrays of a model.npz: the mixture plus the metadata strings given (see module doc).

    metadata : mapping with any of ``robot`` (str), ``joint_names`` (list of str), ``units``
    (list of D str), ``output``, ``kind`` and ``target`` (str); ValueError for another key or a
    wrong shape.
    """
    arrays = {"weights": weights, "means": means, "covariances": covariances,
              "n_inputs": np.int64(n_inputs)}
    meta = dict(metadata or {})
    unknown = sorted(set(meta) - set(METADATA_KEYS))
    if unknown:
        raise ValueError(f"model metadata {unknown} unknown; expected some of {METADATA_KEYS}")
    for name, value in meta.items():
        arrays[name] = np.asarray(value, dtype=np.str_)
    _check_metadata(arrays, np.shape(means)[1], "model metadata", ValueError)
    return arrays


def _check_metadata(arrays, D: int, source: str, error=ValueError) -> dict:
    """The metadata entries of `arrays` as plain Python values, checked for kind and shape."""
    out = {}
    for name in METADATA_KEYS:
        if name not in arrays:
            continue
        a = np.asarray(arrays[name])
        scalar = name in SCALAR_KEYS
        if a.dtype.kind != "U" or a.ndim != (0 if scalar else 1):
            raise error(f"{source}: {name} must be {'a string' if scalar else 'a list of strings'}"
                        f", got dtype {a.dtype} and shape {a.shape}")
        if name == "units" and D and a.shape != (D,):  # D = 0: means invalid, named later
            raise error(f"{source}: units must give one unit per column of [x, y] ({D}), "
                        f"got {a.shape[0]}")
        out[name] = str(a) if scalar else [str(v) for v in a]
    return out


def write_model(path, arrays: dict) -> None:
    """Write the arrays of `model_arrays` as model.npz (no pickle) at exactly `path`."""
    with open(Path(path), "wb") as fh:
        np.savez(fh, **arrays)


def read_model(path):
    """Read a model.npz: (arrays, metadata, source). The four mixture arrays are required, the
    metadata optional (older files lack it); ValueError naming the file if unreadable or
    off-schema."""
    source = f"model file {path}"
    try:
        with np.load(Path(path), allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except Exception as exc:  # missing, not a zip, truncated, pickled objects ...
        raise ValueError(f"cannot read {source}: {exc}") from exc
    kind = str(arrays["kind"]) if "kind" in arrays and np.ndim(arrays["kind"]) == 0 else "pplm"
    target = str(arrays["target"]) if "target" in arrays and np.ndim(arrays["target"]) == 0 \
        else "paper"
    if kind != "pplm":
        raise ValueError(f"{source} holds a {kind} model, not a PPLM; load it with "
                         f"catalyst_cli.Feedforward.load")
    if target != "paper":  # its raw output is not the compensated torque
        raise ValueError(f"{source} holds a PPLM of target {target}, whose output is not the "
                         f"compensated torque; load it with catalyst_cli.Feedforward.load")
    missing = sorted(set(MODEL_KEYS) - set(arrays))
    extra = sorted(set(arrays) - set(MODEL_KEYS) - set(METADATA_KEYS))
    if missing or extra:
        raise ValueError(f"{source}: expected arrays {list(MODEL_KEYS)} (and optionally "
                         f"{list(METADATA_KEYS)}); missing {missing}, unexpected {extra}")
    D = np.shape(arrays["means"])[1] if np.ndim(arrays["means"]) == 2 else 0
    metadata = _check_metadata(arrays, D, source)
    return {k: arrays[k] for k in MODEL_KEYS}, metadata, source
