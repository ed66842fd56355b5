"""What every trajectory family (and the OPCET) shares: the joint limits, the time grid, the
harmonic design matrix, seed spaces and scaling a trajectory into its limits.

A trajectory is sampled on ``t = 0, dt, ..., t_fin`` (N = round(t_fin/dt) + 1 samples) and holds
q, qd, qdd, each of shape (N, dof). Every family starts and ends at rest at q = 0.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np


# Seed spaces. Each family (and each test case) draws from SeedSequence([seed, tag, *index]), so a
# test reference never shares a stream with a training trajectory built from the same global seed.
# Indices start at 1: SeedSequence([s, tag]) and SeedSequence([s, tag, 0]) are the same stream.
FAMILY_TAGS: dict[str, int] = {"chirp": 101, "cubic": 102, "case1": 201, "case2": 202}

# Scaling lands this far inside a bound so that rounding never puts a sample over it.
_SCALE_MARGIN = 1.0 - 1e-9


class Trajectory(NamedTuple):
    """A sampled trajectory; unpacks as ``t, q, qd, qdd = traj``.

    Attributes
    ----------
    t : array, shape (N,)
        s.
    q, qd, qdd : arrays, shape (N, dof)
        rad, rad/s, rad/s^2.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


class JointLimits(NamedTuple):
    """Per-joint limits: q_min < 0 < q_max, |qd| <= qd_max, |qdd| <= qdd_max. The one limits
    type of core/; build it with `as_limits`, which checks it.

    Attributes
    ----------
    q_min, q_max : arrays, shape (dof,)
        Range in rad.
    qd_max : array, shape (dof,)
        Velocity in rad/s.
    qdd_max : array, shape (dof,)
        Acceleration in rad/s^2.
    """

    q_min: np.ndarray
    q_max: np.ndarray
    qd_max: np.ndarray
    qdd_max: np.ndarray

    @property
    def dof(self) -> int:
        return int(self.q_min.shape[0])


def as_limits(limits) -> JointLimits:
    """Coerce and validate joint limits.

    Parameters
    ----------
    limits : JointLimits, sequence, mapping or object
        A (q_min, q_max, qd_max, qdd_max) sequence, a mapping with those keys, or any object
        with those four attributes; each entry of shape (dof,) (a scalar for one joint).

    Returns
    -------
    lim : JointLimits
        float arrays of shape (dof,).

    Raises
    ------
    ValueError
        Naming the first bad value: a missing entry, a shape unlike q_min's, a non-finite value,
        zero joints, q = 0 outside (q_min, q_max), or a rate limit that is not positive.
    """
    names = JointLimits._fields
    if isinstance(limits, JointLimits) or (isinstance(limits, Sequence) and len(limits) == 4):
        values = list(limits)
    elif isinstance(limits, Mapping):
        missing = [n for n in names if n not in limits]
        if missing:
            raise ValueError(f"limits lack {missing}; expected keys {list(names)}")
        values = [limits[n] for n in names]
    else:
        try:
            values = [getattr(limits, n) for n in names]
        except AttributeError as exc:
            raise ValueError(f"limits must provide {list(names)}; got {type(limits).__name__}") from exc
    arrays = [np.atleast_1d(np.asarray(v, dtype=float)) for v in values]
    dof = arrays[0].shape[0]
    for n, a in zip(names, arrays):
        if a.ndim != 1 or a.shape[0] != dof:
            raise ValueError(f"limits.{n} has shape {a.shape}; expected ({dof},) like q_min")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"limits.{n} ({a.tolist()}) must be finite")
    q_min, q_max, qd_max, qdd_max = arrays
    if dof == 0:
        raise ValueError("limits describe zero joints")
    if np.any(q_min >= 0.0) or np.any(q_max <= 0.0):
        raise ValueError(
            f"every joint must rest at q = 0 inside its range (the end conditions q(0) = "
            f"q(T_fin) = 0 need q_min < 0 < q_max); got q_min {q_min.tolist()}, "
            f"q_max {q_max.tolist()}"
        )
    if np.any(qd_max <= 0.0) or np.any(qdd_max <= 0.0):
        raise ValueError(
            f"qd_max ({qd_max.tolist()}) and qdd_max ({qdd_max.tolist()}) must be positive"
        )
    return JointLimits(q_min, q_max, qd_max, qdd_max)


def time_grid(t_fin: float, dt: float) -> np.ndarray:
    """The sample times 0, dt, ..., t_fin: the grid of every trajectory family, the OPCET and
    the test references.

    Parameters
    ----------
    t_fin : float
        Horizon (s), a whole number (>= 2) of steps dt.
    dt : float
        Step (s).

    Returns
    -------
    t : array, shape (N,)
        N = round(t_fin / dt) + 1.

    Raises
    ------
    ValueError
        If dt or t_fin is not positive and finite, or t_fin is not a whole number (>= 2) of dt.
    """
    if not (np.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt ({dt}) must be positive")
    if not (np.isfinite(t_fin) and t_fin > 0.0):
        raise ValueError(f"t_fin ({t_fin}) must be positive")
    steps = t_fin / dt
    n_steps = round(steps)
    if n_steps < 2 or abs(steps - n_steps) > 1e-9 * max(1.0, steps):
        raise ValueError(f"t_fin ({t_fin}) must be a whole number (>= 2) of steps dt ({dt})")
    return np.linspace(0.0, t_fin, n_steps + 1)


def design_matrix(t: np.ndarray, omegas: np.ndarray, order: int) -> np.ndarray:
    """Rows mapping harmonic coefficients [a, b, c] to the order-th derivative of
    ``q(t) = sum_j a_j sin(w_j t) + b_j cos(w_j t) + c`` at times t.

    t : (n,); omegas : (n_s,) rad/s; order : 0, 1 or 2. Returns (n, 2 n_s + 1). The multi-sine of
    the OPCET and the Fourier test references are both this basis.
    """
    wt = np.multiply.outer(np.asarray(t, dtype=float), omegas)
    s, c = np.sin(wt), np.cos(wt)
    n = wt.shape[0]
    if order == 0:
        return np.hstack([s, c, np.ones((n, 1))])
    if order == 1:
        return np.hstack([c * omegas, -s * omegas, np.zeros((n, 1))])
    if order == 2:
        w2 = omegas**2
        return np.hstack([-s * w2, -c * w2, np.zeros((n, 1))])
    raise ValueError(f"order ({order}) must be 0, 1 or 2")


def family_rng(seed: int, tag: int, *index: int) -> np.random.Generator:
    """The generator of one seed space (see FAMILY_TAGS).

    Parameters
    ----------
    seed : int >= 0
    tag : int >= 0
        The family's or case's seed space.
    *index : int >= 1
        E.g. the reference number.

    Returns
    -------
    rng : numpy Generator
        PCG64 on SeedSequence([seed, tag, *index]).

    Raises
    ------
    ValueError
        On a negative part or an index below 1.
    """
    parts = [int(seed), int(tag), *(int(i) for i in index)]
    if any(p < 0 for p in parts):
        raise ValueError(f"seed, tag and indices must be non-negative; got {parts}")
    if any(i < 1 for i in parts[2:]):
        raise ValueError(f"seed-space indices start at 1; got {parts[2:]}")
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(parts)))


def fit_scale(
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    q_lo: np.ndarray,
    q_hi: np.ndarray,
    qd_max: np.ndarray,
    qdd_max: np.ndarray,
) -> tuple[np.ndarray, list[str]]:
    """Largest per-joint factor c such that c*q, c*qd, c*qdd keep every bound at every sample.

    q, qd, qdd : (N, dof); q_lo < 0 < q_hi, qd_max, qdd_max : (dof,).
    Returns c : (dof,) and, per joint, the name of the bound that sets c ("q", "qd" or "qdd").
    A family whose derivatives are linear in its amplitude uses this to scale a unit shape.
    """
    stack = limit_factors(q, qd, qdd, q_lo, q_hi, qd_max, qdd_max)
    if not np.all(np.isfinite(stack.min(axis=0))):
        raise ValueError("a joint of the trajectory shape never moves; cannot scale it")
    binding = [("q", "qd", "qdd")[i] for i in stack.argmin(axis=0)]
    return stack.min(axis=0) * _SCALE_MARGIN, binding


def limit_factors(q, qd, qdd, q_lo, q_hi, qd_max, qdd_max) -> np.ndarray:
    """Per bound kind and joint, the factor that brings q, qd, qdd (N, dof) onto
    q_lo / q_hi, qd_max, qdd_max (dof,): shape (3, dof), rows q, qd, qdd; inf where a signal is
    zero (or a bound infinite). The one copy of scaling a trajectory into its limits."""
    with np.errstate(divide="ignore"):
        c_q = np.minimum(
            np.where(q.max(axis=0) > 0, q_hi / q.max(axis=0), np.inf),
            np.where(q.min(axis=0) < 0, q_lo / q.min(axis=0), np.inf),
        )
        c_qd = qd_max / np.abs(qd).max(axis=0)
        c_qdd = qdd_max / np.abs(qdd).max(axis=0)
    return np.vstack([c_q, c_qd, c_qdd])


def describe(traj: Trajectory, limits) -> dict:
    """Headline figures of a trajectory against its limits.

    Parameters
    ----------
    traj : Trajectory
    limits : JointLimits or anything `as_limits` takes

    Returns
    -------
    figures : dict
        n_samples; coverage: (max q - min q) / (q_max - q_min); qd_ratio, qdd_ratio: peak
        |qd| / qd_max and peak |qdd| / qdd_max; q_within: all samples inside [q_min, q_max];
        end_residual: the largest |q|, |qd|, |qdd| over the first and last sample. Lists are
        per joint, 0-based.
    """
    lim = as_limits(limits)
    q, qd, qdd = traj.q, traj.qd, traj.qdd
    ends = np.concatenate([np.abs(a[[0, -1]]).ravel() for a in (q, qd, qdd)])
    return {
        "n_samples": int(traj.t.shape[0]),
        "coverage": ((q.max(axis=0) - q.min(axis=0)) / (lim.q_max - lim.q_min)).tolist(),
        "q_within": bool(np.all(q >= lim.q_min) and np.all(q <= lim.q_max)),
        "qd_ratio": (np.abs(qd).max(axis=0) / lim.qd_max).tolist(),
        "qdd_ratio": (np.abs(qdd).max(axis=0) / lim.qdd_max).tolist(),
        "end_residual": float(ends.max()),
    }
