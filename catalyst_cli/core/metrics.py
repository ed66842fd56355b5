"""Evaluation metrics of the tracking experiments (paper Sec. IV-C, Eqs. 15-16).

- nrmse: Eq. 15, per joint, normalised by the min-max range of the true series y.
- nrmse_over: Eq. 15's RMS error over a range given from outside (the fixed-range torque error).
- c_fb: Eq. 16, the feedback share of the squared torque, in percent.
- metrics_rows: the rows of ``metrics.parquet`` (reference, joint, torque_nrmse,
  tracking_nrmse, c_fb_pct), joint 0 being all joints combined.
- average_over_references: one row per joint averaged over a case's references (Tables I-II).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import warnings

import numpy as np

SERIES_KEYS = ("q_ref", "q", "tau", "tau_pred", "tau_ff", "tau_fb")
METRIC_KEYS = ("torque_nrmse", "tracking_nrmse", "c_fb_pct")


class DroppedJointWarning(UserWarning):
    """An all-joints mean left out joints whose metric is NaN (e.g. a joint that never moved)."""


def _mean(values, what: str | None = None) -> float:
    """Mean of the finite entries; NaN when there are none.

    With ``what`` given (the all-joints means), dropping entries warns: the figure then averages
    fewer joints than the robot has.
    """
    v = np.asarray(values, dtype=float)
    keep = np.isfinite(v)
    if what is not None and not keep.all():
        warnings.warn(f"{what}: joints {(np.flatnonzero(~keep) + 1).tolist()} are NaN and left out "
                      f"of the all-joints mean ({int(keep.sum())} of {v.size} joints remain)",
                      DroppedJointWarning, stacklevel=3)
    v = v[keep]
    return float(v.mean()) if v.size else float("nan")


def _as_2d(a, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] == 0:
        raise ValueError(f"{name} must have shape (n_samples,) or (n_samples, dof); got {a.shape}")
    return a


def _pair(a, b, names: tuple[str, str]) -> tuple[np.ndarray, np.ndarray]:
    a, b = _as_2d(a, names[0]), _as_2d(b, names[1])
    if a.shape != b.shape:
        raise ValueError(f"{names[0]} {a.shape} and {names[1]} {b.shape} must have the same shape")
    return a, b


def nrmse(y: np.ndarray, y_hat: np.ndarray) -> np.ndarray:
    """Eq. 15 per column: sqrt(mean((y - y_hat)^2)) / (max y - min y).

    The range comes from y alone, so on fixed data a model's error is scaled by the same figure
    whatever it predicts. In a closed-loop evaluation y is the torque measured in that model's
    own run, so a feedforward that makes the feedback fight harder widens the range and lowers
    the nRMSE; the evaluation therefore also reports the RMSE in N m.

    Parameters
    ----------
    y : array, shape (n_samples,) or (n_samples, dof)
        The true series (the measured torque for torque error, the reference angle for tracking
        error).
    y_hat : array, same shape
        The estimate.

    Returns
    -------
    nrmse : array, shape (dof,)
        NaN for a column whose y is constant (it has no range), rather than a division by zero
        or an arbitrary fallback.

    Raises
    ------
    ValueError
        If the shapes differ or an array is empty or more than 2-D.
    """
    y, y_hat = _pair(y, y_hat, ("y", "y_hat"))
    rmse = np.sqrt(np.mean((y - y_hat) ** 2, axis=0))
    span = y.max(axis=0) - y.min(axis=0)
    out = np.full(span.shape, np.nan)
    ok = span > 0.0
    out[ok] = rmse[ok] / span[ok]
    return out


def value_range(y: np.ndarray) -> np.ndarray:
    """max y − min y per column.

    Parameters
    ----------
    y : array, shape (n_samples,) or (n_samples, dof)

    Returns
    -------
    range : array, shape (dof,)
    """
    y = _as_2d(y, "y")
    return y.max(axis=0) - y.min(axis=0)


def nrmse_over(y: np.ndarray, y_hat: np.ndarray, span) -> np.ndarray:
    """sqrt(mean((y − y_hat)²)) / span per column: Eq. 15 with the range ``span`` (dof,) given
    rather than taken from y, so that every model is scaled by the same figure (the evaluation's
    fixed range: the plant's noise-free compensated torque along the reference).

    Parameters
    ----------
    y, y_hat : array, shape (n_samples,) or (n_samples, dof)
        The true series and the estimate.
    span : array, shape (dof,)
        The range each column's RMSE is divided by.

    Returns
    -------
    nrmse : array, shape (dof,)
        NaN for a column whose span is not positive (or not finite).

    Raises
    ------
    ValueError
        If the shapes differ.
    """
    y, y_hat = _pair(y, y_hat, ("y", "y_hat"))
    span = np.asarray(span, dtype=float).reshape(-1)
    if span.shape != (y.shape[1],):
        raise ValueError(f"span has {span.size} entries but y has {y.shape[1]} columns")
    rmse = np.sqrt(np.mean((y - y_hat) ** 2, axis=0))
    out = np.full(span.shape, np.nan)
    ok = np.isfinite(span) & (span > 0.0)
    out[ok] = rmse[ok] / span[ok]
    return out


def c_fb(tau_fb: np.ndarray, tau_ff: np.ndarray) -> tuple[float, np.ndarray]:
    """Eq. 16: 100 * sum ||tau_FB||^2 / (sum ||tau_FB||^2 + sum ||tau_FF||^2), in percent.

    Parameters
    ----------
    tau_fb, tau_ff : arrays, shape (n_samples, dof)
        Feedback and feedforward torques.

    Returns
    -------
    all_joints : float
        With the 2-norm over joints, as in Eq. 16.
    per_joint : array, shape (dof,)
        Both torques zero leaves the share undefined: NaN.

    Raises
    ------
    ValueError
        If the shapes differ or an array is empty or more than 2-D.
    """
    tau_fb, tau_ff = _pair(tau_fb, tau_ff, ("tau_fb", "tau_ff"))
    fb, ff = np.sum(tau_fb**2, axis=0), np.sum(tau_ff**2, axis=0)

    def share(a, b):
        a, b = np.asarray(a, float), np.asarray(b, float)
        tot = a + b
        return np.where(tot > 0.0, 100.0 * a / np.where(tot > 0.0, tot, 1.0), np.nan)

    return float(share(fb.sum(), ff.sum())), share(fb, ff)


def reference_metrics(
    reference: str,
    *,
    q_ref: np.ndarray,
    q: np.ndarray,
    tau: np.ndarray,
    tau_pred: np.ndarray,
    tau_ff: np.ndarray,
    tau_fb: np.ndarray,
) -> list[dict]:
    """Metric rows of one reference run: joint 0 (all joints) then joints 1..dof.

    torque_nrmse = nrmse(tau, tau_pred), tracking_nrmse = nrmse(q_ref, q), c_fb_pct = Eq. 16.
    Joint 0's nRMSEs are the mean over the joints whose nRMSE is finite.

    Parameters
    ----------
    reference : str
        The reference's name, copied into every row.
    q_ref, q : arrays, shape (n_samples, dof)
        Reference and measured angle.
    tau, tau_pred : arrays, shape (n_samples, dof)
        Measured (compensated) torque and the model's prediction.
    tau_ff, tau_fb : arrays, shape (n_samples, dof)
        Feedforward and feedback torques.

    Returns
    -------
    rows : list of dict
        Keys reference, joint, torque_nrmse, tracking_nrmse, c_fb_pct.

    Raises
    ------
    ValueError
        If the arrays disagree in shape or joint count.

    Warns
    -----
    DroppedJointWarning
        When joint 0's mean leaves out NaN joints.
    """
    torque = nrmse(tau, tau_pred)
    tracking = nrmse(q_ref, q)
    if torque.shape != tracking.shape:
        raise ValueError(f"torque has {torque.shape[0]} joints but q has {tracking.shape[0]}")
    cfb_all, cfb = c_fb(tau_fb, tau_ff)
    if cfb.shape != torque.shape:
        raise ValueError(f"tau_fb has {cfb.shape[0]} joints but tau has {torque.shape[0]}")
    # Choice: "all joints" nRMSE is the mean of the per-joint nRMSEs, so each joint weighs the
    # same whatever its torque or angle scale (pooling would let the joint with the largest range
    # set the figure). C_FB for all joints is Eq. 16 itself: its 2-norm pools the joints.
    rows = [{"reference": reference, "joint": 0,
             "torque_nrmse": _mean(torque, f"{reference}: torque nRMSE"),
             "tracking_nrmse": _mean(tracking, f"{reference}: tracking nRMSE"),
             "c_fb_pct": cfb_all}]
    for j in range(torque.shape[0]):
        rows.append({"reference": reference, "joint": j + 1, "torque_nrmse": float(torque[j]),
                     "tracking_nrmse": float(tracking[j]), "c_fb_pct": float(cfb[j])})
    return rows


def metrics_rows(series: Mapping[str, Mapping[str, np.ndarray]]) -> list[dict]:
    """Rows of metrics.parquet for every reference, in the mapping's order.

    Parameters
    ----------
    series : mapping
        {reference name: {"q_ref", "q", "tau", "tau_pred", "tau_ff", "tau_fb"}}, each array
        (n_samples, dof).

    Returns
    -------
    rows : list of dict
        Keys reference, joint, torque_nrmse, tracking_nrmse, c_fb_pct (`reference_metrics`).

    Raises
    ------
    ValueError
        If a reference lacks an array, or as `reference_metrics`.
    """
    rows: list[dict] = []
    for name, arrays in series.items():
        missing = [k for k in SERIES_KEYS if k not in arrays]
        if missing:
            raise ValueError(f"series of reference {name!r} lacks {missing}")
        rows.extend(reference_metrics(name, **{k: arrays[k] for k in SERIES_KEYS}))
    return rows


def fixed_range_rows(reference: str, *, tau: np.ndarray, tau_pred: np.ndarray,
                     span) -> list[dict]:
    """The fixed-range torque error of one reference run: joint 0 (all joints) then 1..dof.

    torque_nrmse_fixed = RMS(tau − tau_pred) / span per joint (`nrmse_over`), joint 0 the mean
    over the joints whose value is finite, as Eq. 15's all-joints figure. torque_range_fixed is
    ``span`` per joint, NaN for joint 0 (a mean of ratios has no single denominator).

    Parameters
    ----------
    reference : str
        The reference's name.
    tau, tau_pred : array, shape (n_samples, dof)
        The measured torque and the model's prediction along the run.
    span : array, shape (dof,)
        The reference's fixed range per joint.

    Returns
    -------
    rows : list of dict
        reference, joint, torque_nrmse_fixed, torque_range_fixed; joint 0 first.

    Warns DroppedJointWarning when joint 0's mean leaves out NaN joints.
    """
    ratio = nrmse_over(tau, tau_pred, span)
    span = np.asarray(span, dtype=float).reshape(-1)
    rows = [{"reference": reference, "joint": 0,
             "torque_nrmse_fixed": _mean(ratio, f"{reference}: fixed-range torque nRMSE"),
             "torque_range_fixed": float("nan")}]
    rows += [{"reference": reference, "joint": j + 1, "torque_nrmse_fixed": float(ratio[j]),
              "torque_range_fixed": float(span[j])} for j in range(span.size)]
    return rows


def average_over_references(rows: Sequence[Mapping]) -> list[dict]:
    """Per joint, the mean of each metric over the references (a case's line in Tables I-II).

    Parameters
    ----------
    rows : sequence of mapping
        Metric rows as `metrics_rows` returns them.

    Returns
    -------
    averages : list of dict
        One per joint (sorted): joint, n_references and the mean of each metric (NaN entries
        skipped).
    """
    by_joint: dict[int, list[Mapping]] = {}
    for r in rows:
        by_joint.setdefault(int(r["joint"]), []).append(r)
    out = []
    for joint in sorted(by_joint):
        group = by_joint[joint]
        row = {"joint": joint, "n_references": len(group)}
        for key in METRIC_KEYS:
            row[key] = _mean([g[key] for g in group])
        out.append(row)
    return out
