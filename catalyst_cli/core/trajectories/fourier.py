"""Fourier-series test reference (paper Sec. IV-C, Case 2).

Per joint j:  q_j(t) = c_j + sum_{k=1}^{K} a_jk sin(k w0 t) + b_jk cos(k w0 t),  w0 = 2 pi f_base,
so qd and qdd are exact (term-by-term derivatives). Rest at both ends (q = qd = qdd = 0 at t = 0
and t = T) is six linear conditions on the 2K + 1 coefficients; random coefficients are projected
onto their null space (orthogonal projection), which keeps the draw random where the conditions
leave it free. Then each joint is scaled to its amplitude bound, or less if a rate limit binds.
"""

from __future__ import annotations

import numpy as np

from catalyst_cli.core.trajectories._common import (Trajectory, as_limits, design_matrix, fit_scale,
                                                   time_grid)


def fourier_basis(t: np.ndarray, order: int, base_frequency: float) -> np.ndarray:
    """Basis of q, qd, qdd: shape (3, len(t), 2*order + 1), columns [sin k w0 t, cos k w0 t, 1]."""
    w = 2.0 * np.pi * base_frequency * np.arange(1, order + 1)
    return np.stack([design_matrix(t, w, o) for o in (0, 1, 2)])


def rest_null_space(T: float, order: int, base_frequency: float) -> np.ndarray:
    """Orthonormal basis, shape (2*order + 1, m), of coefficients at rest at t = 0 and t = T."""
    G = fourier_basis(np.array([0.0, T]), order, base_frequency).reshape(6, 2 * order + 1)
    _, sv, vt = np.linalg.svd(G)
    rank = int(np.sum(sv > 1e-10 * sv[0]))
    return vt[rank:].T


def fourier_reference(
    t_fin: float,
    dt: float,
    limits,
    rng: np.random.Generator,
    *,
    order: int,
    base_frequency: float,
    amplitude: float,
    coefficient_decay: float = 1.0,
) -> Trajectory:
    """A rest-to-rest Fourier series of the given order, peak |q_j| = amplitude (Case 2).

    Parameters
    ----------
    t_fin, dt : float
        Horizon and sampling (s); see `time_grid`.
    limits : JointLimits or anything `as_limits` takes
    rng : numpy Generator
        The coefficients.
    order : int
        Number of harmonics K (the paper uses 4 or 5).
    base_frequency : float
        f_base in Hz; harmonics at k * f_base for k = 1..K.
    amplitude : float
        Bound on |q_j| (rad), intersected with the joint range; a joint is scaled to touch it
        unless a velocity or acceleration limit binds first.
    coefficient_decay : float >= 0
        a_jk, b_jk are drawn from N(0, k^(-2 * coefficient_decay)) before the projection, so
        higher harmonics are weaker (1.0: amplitude ~ 1/k).

    Returns
    -------
    trajectory : Trajectory
        t (N,), q, qd, qdd (N, dof).

    Raises
    ------
    ValueError
        On bad limits or time grid, a setting out of its range, or an order that leaves no free
        coefficient once both ends are at rest.
    """
    lim = as_limits(limits)
    t = time_grid(t_fin, dt)
    if int(order) != order or order < 1:
        raise ValueError(f"order ({order}) must be a positive integer")
    if not (np.isfinite(base_frequency) and base_frequency > 0.0):
        raise ValueError(f"base_frequency ({base_frequency}) must be positive")
    if not amplitude > 0.0:
        raise ValueError(f"amplitude ({amplitude}) must be positive")
    if coefficient_decay < 0.0:
        raise ValueError(f"coefficient_decay ({coefficient_decay}) must be >= 0")
    order = int(order)
    null = rest_null_space(float(t[-1]), order, base_frequency)
    if null.shape[1] == 0:
        raise ValueError(f"order {order} leaves no free coefficients once both ends are at rest")

    dof = lim.dof
    sd = np.arange(1, order + 1, dtype=float) ** -coefficient_decay
    std = np.concatenate([sd, sd, [1.0]])
    coef = std[:, None] * rng.standard_normal((2 * order + 1, dof))
    coef = null @ (null.T @ coef)  # (2K + 1, dof), at rest at both ends
    basis = fourier_basis(t, order, base_frequency)
    q, qd, qdd = basis @ coef
    bound = np.minimum(amplitude, np.minimum(-lim.q_min, lim.q_max))
    scale, _ = fit_scale(q, qd, qdd, -bound, bound, lim.qd_max, lim.qdd_max)
    return Trajectory(t, q * scale, qd * scale, qdd * scale)
