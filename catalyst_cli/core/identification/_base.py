"""Least squares on base parameters: the base set by pivoted QR, the fit and its quality."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.linalg



def joint_columns(qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """Per-joint armature, viscous and Coulomb columns of the regressor.

    Row j holds q̈_j (armature), q̇_j (viscous) and sign(q̇_j) (Coulomb) in columns j, dof + j and
    2 dof + j, so τ_j gains I_a,j q̈_j + f_v,j q̇_j + f_c,j sign(q̇_j).

    Parameters
    ----------
    qd, qdd : arrays, shape (n, dof)

    Returns
    -------
    W : array, shape (n, dof, 3 dof)
    """
    n, dof = qd.shape
    out = np.zeros((n, dof, 3 * dof))
    j = np.arange(dof)
    out[:, j, j] = qdd
    out[:, j, dof + j] = qd
    out[:, j, 2 * dof + j] = np.sign(qd)
    return out


def joint_column_names(joint_names) -> list[str]:
    """Names of the :func:`joint_columns` in their column order.

    Parameters
    ----------
    joint_names : sequence of str

    Returns
    -------
    names : list of str
        e.g. ``joint1.armature``, ..., ``joint1.viscous``, ..., ``joint1.coulomb``, ...
    """
    return [f"{j}.{kind}" for kind in ("armature", "viscous", "coulomb") for j in joint_names]


class BaseMap(NamedTuple):
    """β = θ[independent] + K θ[dependent]: the base parameters of a full parameter vector θ.

    Attributes
    ----------
    independent, dependent : int arrays
        Column indices of the full regressor (pivoted-QR order).
    K : array, shape (rank, n_dependent)
    rank_tol : float
        |R_ii| > rank_tol · |R_00| counts as independent.
    """

    independent: np.ndarray
    dependent: np.ndarray
    K: np.ndarray
    rank_tol: float

    @property
    def rank(self) -> int:
        return int(self.independent.size)

    def base(self, theta: np.ndarray) -> np.ndarray:
        """The base parameters of a full parameter vector.

        Parameters
        ----------
        theta : array, shape (p,)

        Returns
        -------
        beta : array, shape (rank,)
        """
        theta = np.asarray(theta, dtype=float)
        return theta[self.independent] + self.K @ theta[self.dependent]


def base_map(W: np.ndarray, rank_tol: float) -> BaseMap:
    """The base set of a stacked regressor W (rows = samples × joints) by pivoted QR.

    Columns that are exactly zero or combinations of earlier pivots fall below
    ``rank_tol`` · |R_00| and are folded into the independent ones (Gautier 1990's base
    parameters, numerically).

    Parameters
    ----------
    W : array, shape (n_rows, p)
        Rows are samples × joints.
    rank_tol : float in (0, 1)

    Returns
    -------
    base : BaseMap

    Raises
    ------
    ValueError
        If rank_tol is outside (0, 1).
    """
    if not 0 < rank_tol < 1:
        raise ValueError(f"rank_tol ({rank_tol}) must lie in (0, 1)")
    W = np.asarray(W, dtype=float)
    _, R, piv = scipy.linalg.qr(W, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    rank = int(np.sum(d > rank_tol * d[0]))
    K = scipy.linalg.solve_triangular(R[:rank, :rank], R[:rank, rank:])
    return BaseMap(piv[:rank], piv[rank:], K, float(rank_tol))


class Identification(NamedTuple):
    """An LS fit of y = W_b β.

    Attributes
    ----------
    beta : array, shape (r,)
    rel_std : array, shape (r,)
        Relative standard deviations in percent.
    condition : float
        Condition number of W_b with unit-norm columns.
    sigma : float
        Residual standard deviation.
    """

    beta: np.ndarray
    rel_std: np.ndarray
    condition: float
    sigma: float


def identify(Wb: np.ndarray, y: np.ndarray, rank_tol: float, names=None) -> Identification:
    """Least squares of y on the base regressor Wb (rows = samples × joints).

    The quality figures follow the identification literature (e.g. Swevers et al. 1997):
    σ̂² = |y − W_b β̂|² / (N − r), cov(β̂) = σ̂² (W_bᵀ W_b)⁻¹, relative standard deviation
    100 · std/|β̂| in percent, and the condition number of W_b with unit-norm columns (so units
    do not enter it).

    Parameters
    ----------
    Wb : array, shape (n_rows, r)
    y : array, shape (n_rows,) (or anything that flattens to it)
    rank_tol : float
        Singular-value ratio below which the scaled regressor counts as rank-deficient.
    names : sequence of str, optional
        Column names for the messages.

    Returns
    -------
    fit : Identification

    Raises
    ------
    ValueError
        If a column is all zero or the scaled regressor is rank-deficient at ``rank_tol``.
    """
    Wb, y = np.asarray(Wb, dtype=float), np.asarray(y, dtype=float).reshape(-1)
    scale = np.linalg.norm(Wb, axis=0)
    names = names if names is not None else [str(i) for i in range(Wb.shape[1])]
    if np.any(scale == 0):
        dead = [names[i] for i in np.flatnonzero(scale == 0)]
        raise ValueError(f"the regressor on this dataset is rank-deficient: {dead} are not "
                       "excited (all-zero columns)")
    Ws = Wb / scale
    s = np.linalg.svd(Ws, compute_uv=False)
    if s[-1] <= rank_tol * s[0]:
        raise ValueError(f"the base regressor on this dataset is rank-deficient at "
                       f"train.rank_tol={rank_tol:g} (singular-value ratio {s[-1] / s[0]:.3g}); "
                       "the trajectory does not excite every base parameter")
    coef, *_ = np.linalg.lstsq(Ws, y, rcond=None)
    beta = coef / scale
    dof_resid = max(len(y) - Wb.shape[1], 1)
    sigma = float(np.linalg.norm(y - Wb @ beta) / np.sqrt(dof_resid))
    cov_s = np.linalg.inv(Ws.T @ Ws)
    std = sigma * np.sqrt(np.diag(cov_s)) / scale
    with np.errstate(divide="ignore"):
        rel = 100.0 * std / np.abs(beta)
    return Identification(beta, rel, float(s[0] / s[-1]), sigma)
