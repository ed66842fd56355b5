"""The readable GMR conditional mean (Eqs. 2-4): one obvious line per equation.

This is the reference path, as gmr's ``MVN.condition`` is: Stage 1 scores its fits with it, and
the tests check the fast `GMRKernel` (and the Stage 1 optimiser's own predictor) against it.
"""

from __future__ import annotations

import numpy as np
from scipy import linalg

from catalyst_cli.core.mixture._gaussian import log_gates, precision_cholesky


def conditional_mean(weights, means, covariances, x, n_inputs: int) -> np.ndarray:
    """GMR conditional mean E[y | x] of a joint mixture over [x, y] (paper Eqs. 2-4).

    Parameters
    ----------
    weights : array, shape (C,)
    means : array, shape (C, D)
    covariances : array, shape (C, D, D)
        The mixture over [x, y], x the first ``n_inputs`` columns.
    x : array, shape (n, n_inputs)
    n_inputs : int
        dx, between 1 and D - 1.

    Returns
    -------
    y_hat : array, shape (n, D - n_inputs)
        ``sum_k h_k(x) (A_k x + B_k)`` with the gates h_k of Eq. 3 in log space.

    Raises
    ------
    ValueError
        If the arrays do not describe one mixture, or n_inputs or x's width is wrong.
    """
    weights = np.asarray(weights, dtype=float)
    means = np.asarray(means, dtype=float)
    covariances = np.asarray(covariances, dtype=float)
    x = np.atleast_2d(np.asarray(x, dtype=float))
    C, d = means.shape
    if weights.shape != (C,) or covariances.shape != (C, d, d):
        raise ValueError(f"weights {weights.shape}, means {means.shape} and covariances "
                         f"{covariances.shape} do not describe one mixture")
    if not 0 < n_inputs < d:
        raise ValueError(f"n_inputs ({n_inputs}) must be between 1 and {d - 1}")
    if x.shape[1] != n_inputs:
        raise ValueError(f"x has {x.shape[1]} columns, expected n_inputs = {n_inputs}")
    S_xx = covariances[:, :n_inputs, :n_inputs]
    log_h, _ = log_gates(x, weights, means[:, :n_inputs], precision_cholesky(S_xx))
    # A_k^T = (Sigma_k^xx)^-1 Sigma_k^xy, one Cholesky solve per component.
    At = np.stack([linalg.cho_solve(linalg.cho_factor(S_xx[k]), covariances[k, :n_inputs, n_inputs:])
                   for k in range(len(weights))])
    diff = x[:, None, :] - means[None, :, :n_inputs]
    local = means[None, :, n_inputs:] + np.einsum("nkd,kdm->nkm", diff, At)
    return np.einsum("nk,nkm->nm", np.exp(log_h), local)
