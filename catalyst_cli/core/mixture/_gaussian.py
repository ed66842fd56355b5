"""Gaussian-mixture densities in log space, shared by the PPLM, Stage 1 and Stage 2.

Conventions follow scikit-learn: ``prec_chol[k]`` is the upper-triangular-transposed Cholesky factor
of the precision, so that ``(x - mu) @ prec_chol[k]`` is whitened.
"""

from __future__ import annotations

import numpy as np
from scipy import linalg
from scipy.special import logsumexp

LOG_2PI = np.log(2.0 * np.pi)


def precision_cholesky(covariances: np.ndarray) -> np.ndarray:
    """Cholesky factors of the precisions.

    Parameters
    ----------
    covariances : array, shape (C, d, d)
        Symmetric positive definite.

    Returns
    -------
    prec_chol : array, shape (C, d, d)
        ``inv(Sigma_k) = prec_chol[k] @ prec_chol[k].T``.

    Raises
    ------
    ValueError
        Naming the first component that is not positive definite.
    """
    covariances = np.asarray(covariances, dtype=float)
    out = np.empty_like(covariances)
    eye = np.eye(covariances.shape[-1])
    for k, cov in enumerate(covariances):
        try:
            chol = linalg.cholesky(cov, lower=True)
        except linalg.LinAlgError as exc:
            raise ValueError(f"covariance of component {k} is not positive definite: an "
                             "ill-defined empirical covariance in EM (for instance collapsed "
                             "samples); decrease the number of components, increase reg_covar, "
                             "or scale the data") from exc
        out[k] = linalg.solve_triangular(chol, eye, lower=True).T
    return out


def log_gaussian(X: np.ndarray, means: np.ndarray, prec_chol: np.ndarray) -> np.ndarray:
    """log N(x_i | mu_k, Sigma_k) for every sample and component.

    Parameters
    ----------
    X : array, shape (n, d)
    means : array, shape (C, d)
    prec_chol : array, shape (C, d, d)
        As `precision_cholesky` returns.

    Returns
    -------
    log_density : array, shape (n, C)
    """
    X = np.asarray(X, dtype=float)
    n, d = X.shape
    C = means.shape[0]
    log_det = np.log(np.diagonal(prec_chol, axis1=1, axis2=2)).sum(axis=1)  # = -0.5 log|Sigma|
    # One GEMM for all components: (n, d) @ (d, C*d), then subtract the whitened means.
    W = prec_chol.transpose(1, 0, 2).reshape(d, C * d)
    Y = (X @ W).reshape(n, C, d)
    Y -= np.einsum("kd,kde->ke", means, prec_chol)[None]
    maha = np.einsum("nkd,nkd->nk", Y, Y)
    return -0.5 * (d * LOG_2PI + maha) + log_det[None, :]


def log_gates(X: np.ndarray, weights: np.ndarray, means: np.ndarray, prec_chol: np.ndarray):
    """Log gating weights log h_k(x) (paper Eq. 3) and the mixture log-density, via log-sum-exp.

    Parameters
    ----------
    X : array, shape (n, d)
    weights : array, shape (C,)
    means : array, shape (C, d)
    prec_chol : array, shape (C, d, d)

    Returns
    -------
    log_h : array, shape (n, C)
        Rows sum to one in probability.
    log_p : array, shape (n,)
    """
    log_joint = log_gaussian(X, means, prec_chol) + np.log(weights)[None, :]
    log_p = logsumexp(log_joint, axis=1)
    return log_joint - log_p[:, None], log_p


def quadratic_gate_coefficients(log_weights, precisions, means, half_logdet) -> np.ndarray:
    """Coefficients of the gate log-densities as a quadratic in u (Eq. 3 without its constant).

    ``log pi_k + log N(u | m_k, inv(Lam_k)) + (d/2) log 2 pi`` equals
    ``coef[k] . [1, u, u_a u_b (a <= b)]``, so the logits of all components for a batch are one
    matrix product with the features. Used by the GMR kernel and the Stage 1 objective.

    Parameters
    ----------
    log_weights : array, shape (C,)
    precisions : array, shape (C, d, d)
        Lam_k, the inverse covariances.
    means : array, shape (C, d)
    half_logdet : array, shape (C,)
        ``0.5 log |Lam_k|``.

    Returns
    -------
    coef : array, shape (C, 1 + d + d (d + 1) / 2)
    """
    d = means.shape[1]
    iu, ju = np.triu_indices(d)
    lin = np.einsum("kde,ke->kd", precisions, means)
    const = log_weights + half_logdet - 0.5 * np.einsum("kd,kd->k", means, lin)
    # off-diagonal pairs appear twice in the quadratic form
    quad = np.where(iu == ju, -0.5, -1.0)[None, :] * precisions[:, iu, ju]
    return np.hstack([const[:, None], lin, quad])
